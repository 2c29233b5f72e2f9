"""``clio-reach graph`` (the jump graph of a wall: every verified jump between the landing patches
of a config's ``[graph]``, :mod:`clio_reach.sweeps.graph`) and ``clio-reach route`` (the best
sequence of jumps over a stored graph, :mod:`clio_reach.sweeps.route`)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from ..errors import InputError
from . import _progress, _signal_name, _stop_on_sigterm, mu_option, parse_values


@click.command()
@click.option("--config", "config_path", required=True, type=click.Path(dir_okay=False),
              help="TOML config with a [graph] table (the landing patches).")
@click.option("--out", type=click.Path(), required=True, help="The graph folder written (resumed when it exists).")
@click.option("--jobs", type=int, default=None, help="Worker processes (default: sweep.jobs, else all cores).")
@mu_option(False, "Friction coefficient(s), overriding sweep.mu.", param="mu_list")
@click.option("--backend", type=click.Choice(["loky", "dask"]), default=None, help="Parallel backend.")
@click.option("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786.")
@click.option("--progress/--no-progress", default=None, help="Progress bars (default: when stderr is a terminal).")
@click.option("--quiet", "-q", is_flag=True, help="Print only the last line.")
def graph(config_path, out, jobs, mu_list, backend, scheduler, progress, quiet):
    """Build (or resume) the jump graph of the config's [graph] lattice into OUT: for each lift-off
    node the jumps to the other nodes, grown outward until the reachable region closes, one row
    per edge tried (a sweep dataset per lift-off node, readable by pandas.read_parquet(OUT))."""
    import dataclasses

    from ..config import check_jobs, load_config
    from ..sweeps.graph import build_graph, format_graph_report

    cfg = load_config(config_path)
    if cfg.graph is None:
        raise InputError("--config", str(config_path), "a config with a [graph] table (y_m, z_m: the landing patches)")
    if mu_list:
        cfg = dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, mu=mu_list))
    if jobs is not None:
        check_jobs(jobs, "--jobs")
    if scheduler and (backend or cfg.sweep.backend) != "dask":
        raise InputError("--scheduler", scheduler, "an address only with --backend dask (or sweep.backend = 'dask')")
    bars = _progress(progress, quiet)
    try:
        with _stop_on_sigterm():
            report = build_graph(cfg, Path(out), jobs=jobs or 0, progress=bool(bars), backend=backend,
                                 scheduler=scheduler, echo=None if quiet else click.echo)
    except KeyboardInterrupt as exc:
        code = getattr(exc, "code", 130)
        click.echo(f"clio-reach: interrupted{_signal_name(code)}; the edges planned are kept in {out}; "
                   "run the same command again to resume", err=True)
        sys.exit(code)
    except OSError as exc:
        click.echo(f"clio-reach: error: writing the graph in {out} failed: {exc}; the edges planned are kept; "
                   "fix the cause and run the same command again to resume", err=True)
        sys.exit(1)
    click.echo(format_graph_report(report))
