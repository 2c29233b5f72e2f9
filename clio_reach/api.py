"""The Python API behind ``import clio_reach`` (see the package docstring and the README's
"Python" section): the same engine as the command line, for notebooks and scripts."""

from __future__ import annotations

from pathlib import Path


def _config(config):
    from .config import Config, load_config

    return config if isinstance(config, Config) else load_config(config)


def plan_jump(config, target_m, mu: float | None = None, p0_m=None):
    """Plan, replay and verify one jump (what ``clio-reach solve`` does).

    ``config``: a :class:`~clio_reach.config.Config` or the path of a TOML config;
    ``target_m``: (X, Y, Z) [m]; ``mu``: friction coefficient (default: the first of
    ``sweep.mu``); ``p0_m``: lift-off point [m] (default: the config's ``jump.p0_m``).
    Returns a :class:`~clio_reach.jump.planner.Plan` (``plan.verified``, ``plan.as_dict()``)."""
    from .config import check_lift_off, check_mu, check_target, make_planner

    cfg = _config(config)
    mu = check_mu(mu) if mu is not None else cfg.sweep.mu[0]
    p0 = list(cfg.p0_m) if p0_m is None else [float(c) for c in p0_m]
    check_lift_off(p0, cfg.scene, cfg.robot, "p0_m", cfg.checks.landing_tol_m)
    check_target(list(target_m), cfg, "target_m")
    return make_planner(cfg).plan(p0, [float(c) for c in target_m], mu)


def sweep(config, out=None, jobs: int = 0, fresh: bool = False, progress: bool = False,
          backend: str | None = None, scheduler: str | None = None, refine: int = 0):
    """Run or resume the sweep of a config into the dataset folder ``out`` (default
    ``results/<config name>``), with the engine of ``clio-reach sweep`` (``fresh``: start over,
    as the CLI does without ``--resume``; ``refine``: K bisections of the frontier, ``--refine
    K``, :mod:`clio_reach.sweeps.refine`, its reports in ``report.refine``).  Returns a
    :class:`~clio_reach.sweeps.runner.SweepReport`; read the rows with :func:`clio_reach.load_results`."""
    from .sweeps.refine import check_refine, run_refine
    from .sweeps.runner import run_sweep

    refine = check_refine(refine, "refine")
    cfg = _config(config)
    out = Path("results") / cfg.name if out is None else Path(out)
    report = run_sweep(cfg, out, jobs=jobs, fresh=fresh, progress=progress, backend=backend,
                       scheduler=scheduler, echo=lambda *a, **k: None)
    if refine:
        report.refine = run_refine(cfg, out, refine, jobs=jobs, progress=progress, backend=backend,
                                   scheduler=scheduler)
    return report


def summarise(results, mu=None):
    """The per-mu summary (:func:`clio_reach.sweeps.summary.summarise`) of a dataset folder (or of a
    DataFrame of rows): the table of ``clio-reach summary``, unrounded."""
    import pandas as pd

    from .sweeps.store import load_results
    from .sweeps.summary import NEEDED_COLUMNS, summarise as _summarise

    df = results if isinstance(results, pd.DataFrame) else load_results(results, columns=NEEDED_COLUMNS, mu=mu)
    return _summarise(df)
