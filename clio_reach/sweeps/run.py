"""The one orchestration entry of a sweep (:func:`run`): what ``clio-reach sweep`` and
:func:`clio_reach.sweep` both call.

A run is, in this order: the options checked (before anything is written); the sweep of the
config's grid for every mu (:func:`~clio_reach.sweeps.runner.run_sweep`), or with
``[sweep.study]`` one sweep per study value into ``out/<column>_<value>/``
(:func:`~clio_reach.sweeps.study.run_study`, each value seeded from the nearest value done);
with ``refine`` K > 0 the frontier of each dataset bisected K times
(:func:`~clio_reach.sweeps.refine.run_refine`); with ``grow`` (default: ``[sweep.grow]``) each
dataset's grid grown until its region closes (:func:`~clio_reach.sweeps.grow.grow_sweep`).
Every step resumes: the same call again plans only what is not stored yet (``fresh``: the
sweeps start over).

:attr:`RunReport.no_result` says when no target of the run got a result (a verdict other than
``timeout`` or ``error``): the command exits 1 then.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..config import MAX_TARGETS, Config, GrowSettings, check_jobs, check_sweep_size
from ..errors import InputError
from ..status import EXCLUDED, RETRIED_ON_RESUME


@dataclass
class RunReport:
    """What :func:`run` did: ``sweeps``: (study value or None, dataset folder,
    :class:`~clio_reach.sweeps.runner.SweepReport`) per dataset; ``grows``: (value, folder,
    :class:`~clio_reach.sweeps.grow.GrowReport`) per dataset grown; ``column``: the study's
    column (None without a study).  Without a study, ``per_mu``, ``refine``, ``wall_time_s`` and
    ``jobs`` are its one sweep's (what :func:`clio_reach.sweep` returned before studies)."""

    out: str
    sweeps: list = field(default_factory=list)
    grows: list = field(default_factory=list)
    column: str | None = None
    no_result: str | None = None  # why no target got a result, or None

    def _one(self):
        if self.column is not None or len(self.sweeps) != 1:
            raise AttributeError("a study's run has one report per value: see RunReport.sweeps")
        return self.sweeps[0][2]

    @property
    def per_mu(self) -> list:
        return self._one().per_mu

    @property
    def refine(self) -> list:
        return self._one().refine

    @property
    def wall_time_s(self) -> float:
        return sum(r.wall_time_s for _, _, r in self.sweeps)

    @property
    def jobs(self) -> int:
        return max((r.jobs for _, _, r in self.sweeps), default=0)

    @property
    def grow(self):
        """The grow report of a run without a study (None when it did not grow)."""
        if self.column is not None:
            raise AttributeError("a study's run has one grow report per value: see RunReport.grows")
        return self.grows[0][2] if self.grows else None


def check_run(cfg: Config, jobs=None, backend=None, scheduler=None, max_targets=None, refine=0,
              fields=("--jobs", "--scheduler", "--refine")) -> int:
    """The options of a run checked before anything is written (InputError naming the option,
    ``fields``: the names the caller's options have); returns the refine levels."""
    from .refine import check_refine

    refine = check_refine(refine, fields[2])
    if jobs:
        check_jobs(jobs, fields[0])
    if cfg.sweep.grid is None:
        raise InputError("sweep.grid", "(missing)", "a [sweep.grid] table with x_m, y_m, z_m")
    check_sweep_size(cfg, max_targets or MAX_TARGETS)
    if scheduler and (backend or cfg.sweep.backend) != "dask":
        raise InputError(fields[1], scheduler, "an address only with --backend dask (or sweep.backend = 'dask')")
    return refine


def datasets(cfg: Config, out: Path) -> list:
    """[(study value or None, config, dataset folder)] of a run of ``cfg`` into ``out``: one per
    study value (each with ``cfg``'s mu list, e.g. ``sweep --mu``), or ``cfg`` itself."""
    from .study import study_datasets

    return [(None, cfg, out)] if cfg.study is None else study_datasets(cfg, out)


def run(cfg: Config, out=None, jobs: int = 0, fresh: bool = False, progress: bool = False,
        backend: str | None = None, scheduler: str | None = None, max_targets: int | None = None,
        refine: int = 0, grow: bool | None = None, echo=None, grow_echo=None,
        fields=("--jobs", "--scheduler", "--refine")) -> RunReport:
    """Run (or resume) the sweep ``cfg`` describes into ``out`` (default
    ``results/<config name>``): study, refine, grow, as the module docstring says.

    ``grow``: grow the grids after the sweeps (None: ``[sweep.grow]``'s ``enabled``, no growing
    without that table); ``echo(line)``: the study's value lines; ``grow_echo(prefix, line)``:
    a line per grow round (``prefix``: the study value's, "" without a study); ``fields``:
    the names of the jobs, scheduler and refine options in errors."""
    from .grow import grow_sweep
    from .refine import run_refine
    from .runner import run_sweep
    from .study import run_study

    refine = check_run(cfg, jobs, backend, scheduler, max_targets, refine, fields)
    out = Path("results") / cfg.name if out is None else Path(out)
    kw = dict(jobs=jobs or 0, fresh=fresh, progress=progress, backend=backend, scheduler=scheduler,
              max_targets=max_targets or MAX_TARGETS)
    report = RunReport(out=str(out), column=cfg.study.column if cfg.study is not None else None)
    if cfg.study is not None:
        reps = run_study(cfg, out, echo=echo or (lambda s: None), refine=refine, **kw)
        runs = datasets(cfg, out)
        report.sweeps = [(v, o, r) for (v, _, o), (_, r) in zip(runs, reps)]
    else:
        rep = run_sweep(cfg, out, echo=lambda *a, **k: None, **kw)
        if refine:  # the frontier, bisected (clio_reach.sweeps.refine)
            rep.refine = run_refine(cfg, out, refine, **kw)
        report.sweeps = [(None, out, rep)]
        runs = datasets(cfg, out)
    if grow if grow is not None else (cfg.sweep.grow is not None and cfg.sweep.grow.enabled):
        settings = cfg.sweep.grow or GrowSettings()
        gkw = {k: v for k, v in kw.items() if k != "fresh"}
        for v, c, o in runs:
            prefix = "" if v is None else f"{cfg.study.column} = {v:g}: "
            line = None if grow_echo is None else (lambda s, p=prefix: grow_echo(p, s))
            report.grows.append((v, o, grow_sweep(c, o, settings=settings, echo=line, **gkw)))
    report.no_result = no_result(report)
    return report


def no_result(report: RunReport) -> str | None:
    """Why no target of the run got a result, or None: targets were planned (or lost) in this
    run and none of the datasets' admissible targets has a verdict other than ``timeout`` or
    ``error`` (a config whose every solve fails or runs out of time says nothing)."""
    from .store import load_results

    planned = sum(r.solved_now + r.targets_lost for _, _, rep in report.sweeps for r in rep.per_mu)
    lost = sum(r.targets_lost for _, _, rep in report.sweeps for r in rep.per_mu)
    solved = sum(r.solved_now for _, _, rep in report.sweeps for r in rep.per_mu)
    if not planned:
        return None
    if lost and not solved:
        return (f"none of the {lost} target(s) planned in this run got a result (every one was stopped or "
                "failed; see the reasons in the dataset)")
    statuses = set()
    for _, folder, _ in report.sweeps:
        try:
            statuses |= set(load_results(folder, columns=["status"])["status"].astype(str))
        except (InputError, OSError, KeyError, ValueError):  # nothing stored: no result
            continue
    if statuses - set(RETRIED_ON_RESUME) - {EXCLUDED}:
        return None
    return (f"none of the {planned} target(s) planned in this run got a result (every one is "
            + " or ".join(sorted(statuses & set(RETRIED_ON_RESUME)) or ["lost"])
            + "; see the reasons in the dataset)")
