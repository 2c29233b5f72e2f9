"""What a reader sees: the figures of a plan and of a dataset (maps, wall maps, volumes,
friction and study plots, a route over a jump graph: the ``plot_*`` modules, :mod:`~clio_reach.report.plots`,
:mod:`~clio_reach.report.wall_maps`), the paper's figures (:mod:`~clio_reach.report.paper_figures`)
and the nightly report with its comparison (:mod:`~clio_reach.report.nightly`,
:mod:`~clio_reach.report.nightly_compare`).  Reads what :mod:`clio_reach.sweeps` stored; no
command line here (that is :mod:`clio_reach.cli`).
"""
