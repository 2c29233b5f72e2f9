"""``clio-reach nightly``: the command of the nightly friction study (:mod:`clio_reach.report.nightly`
runs it: the sweep, the dated report and its comparison with the previous one)."""

from __future__ import annotations

import math
from pathlib import Path

import click

from ..errors import InputError
from ..report.nightly import (MIN_TIMED_TARGETS, SWEEP_MODES, NightlyResult, format_value, is_study, run_nightly,
                              run_nightly_study, summary_markdown, timing_judged)


@click.command("nightly")
@click.option("--out", "--results", "results", type=click.Path(path_type=Path), default=Path("results/friction-study"),
              show_default=True, help="Dataset folder the study sweeps into (--out, as every command that writes "
                                      "a dataset; --results, its old name, still works).")
@click.option("--reports", type=click.Path(path_type=Path), default=Path("results/nightly"),
              show_default=True, help="Folder of the dated report folders.")
@click.option("--config", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Run (or resume) this config's sweep into --results first (make nightly: "
                   "configs/friction-study.toml); without it, only report on the stored dataset.")
@click.option("--sweep", "sweep_mode", type=click.Choice(SWEEP_MODES), default="daily", show_default=True,
              help="With --config: daily = start over on the first run of a date, resume later runs "
                   "of that date; resume; fresh.")
@click.option("--jobs", type=int, default=0, show_default=True, help="Worker processes (0: sweep.jobs / all cores).")
@click.option("--date", default=None, help="Report date YYYY-MM-DD (default: today).")
@click.option("--max-lost", type=int, default=0, show_default=True,
              help="Exit 1 when more targets than this became unreachable since the previous report.")
@click.option("--max-slowdown-pct", type=float, default=25.0, show_default=True,
              help="Exit 1 when the median solve time went up by more than this many percent; "
                   "a negative value disables the check.")
@click.option("--min-timed-targets", type=int, default=MIN_TIMED_TARGETS, show_default=True,
              help="Judge the solve time only when at least this many targets were solved in both reports.")
@click.option("--figures/--no-figures", default=True, show_default=True, help="Draw friction.png and map.png.")
@click.option("--stamp", type=click.Path(path_type=Path), default=None,
              help="File to touch once the sweep has finished (the Makefile's .done file).")
@click.option("--max-listed", type=int, default=100, show_default=True,
              help="Changed targets listed per mu and kind in report.md (all are in changes.csv).")
@click.option("--progress/--no-progress", default=False, show_default=True, help="Progress bars of the sweep.")
@click.pass_context
def nightly(ctx, results, reports, config, sweep_mode, jobs, date, max_lost, max_slowdown_pct, min_timed_targets,
            figures, stamp, max_listed, progress):
    """Run the friction study, write a dated report and compare it with the previous one;
    exit 1 on a regression beyond the thresholds (for a scheduler to alert)."""
    try:
        from ..config import check_jobs

        check_jobs(jobs, "--jobs", allow_zero=True)
        if math.isnan(max_slowdown_pct):
            raise InputError("--max-slowdown-pct", max_slowdown_pct,
                             "a number of percent (a negative one disables the check)")
        kw = dict(date=date, config=config, jobs=jobs, sweep=sweep_mode, max_lost=max_lost,
                  max_slowdown_pct=None if max_slowdown_pct < 0 else max_slowdown_pct,
                  min_timed_targets=min_timed_targets, figures=figures, stamp=stamp, max_listed=max_listed,
                  progress=progress, echo=click.echo)
        if is_study(results, config):  # one report per study value, each with its own history
            results_of = run_nightly_study(results, reports, **kw)
        else:
            results_of = [(None, run_nightly(results, reports, **kw))]
    except InputError as exc:
        click.echo(f"clio-reach: error: {exc}", err=True)
        ctx.exit(2)
    except OSError as exc:  # an unwritable --reports, a full disk: the dataset is kept
        where = getattr(exc, "filename", None) or reports
        click.echo(f"clio-reach: error: writing the report in {where} failed: {exc.strerror or exc}; "
                   f"the dataset {results} is kept", err=True)
        ctx.exit(1)
    for value, res in results_of:
        _echo_result(res, min_timed_targets, value)
    ctx.exit(max(res.exit_code for _, res in results_of))


def _echo_result(res: NightlyResult, min_timed_targets: int, value=None) -> None:
    if value is not None:
        click.echo(f"{value}:")
    click.echo(f"report {res.folder}/report.md")
    click.echo(summary_markdown(res.summary).split("\n\n")[0])
    c = res.comparison
    if c is None:
        click.echo("no previous report: nothing to compare")
    else:
        click.echo(f"since {c.previous}: {c.lost} lost, {c.gained} gained, {c.count('new')} new, "
                   f"{c.count('missing')} missing; median solve time {format_value(c.median_solve_time_before_s, '.4g')} s -> "
                   f"{format_value(c.median_solve_time_after_s, '.4g')} s ({format_value(c.solve_time_change_pct, '+.1f')} %)"
                   + ("" if timing_judged(c, min_timed_targets) else
                      f", over {c.common_solved} targets: too few to judge (--min-timed-targets {min_timed_targets})"))
    for p in res.problems:
        click.echo(f"REGRESSION: {p}", err=True)


if __name__ == "__main__":  # pragma: no cover
    nightly(prog_name="python -m clio_reach.cli.nightly")
