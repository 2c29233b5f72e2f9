"""``python -m clio_reach.cli``: the ``clio-reach`` command."""

from . import main

main(prog_name="clio-reach")
