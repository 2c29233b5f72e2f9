"""The Python API behind ``import clio_reach`` (see the package docstring and the README's
"Python" section): the same engine as the command line, for notebooks and scripts."""

from __future__ import annotations

from pathlib import Path


def _config(config):
    from .config import Config, load_config

    return config if isinstance(config, Config) else load_config(config)


def plan_jump(config, target_m, mu: float | None = None, p0_m=None, patch_m: float | None = None,
              foot_tol_m: float | None = None, results=None):
    """Plan, replay and verify one jump as a sweep plans a target (what ``clio-reach solve`` does,
    :func:`clio_reach.jump.pipeline.plan_target`).

    ``config``: a :class:`~clio_reach.config.Config` or the path of a TOML config;
    ``target_m``: (X, Y, Z) [m]; ``mu``: friction coefficient (default: the first of
    ``sweep.mu``); ``p0_m``: lift-off point [m] (default: the config's ``jump.p0_m``);
    ``patch_m``: the side [m] of a landing patch around the target (``solve --patch-m``: the
    target on the surface plus the standoff; 0: the point; default: the config's surface grid's
    patch, if any), its foot within ``foot_tol_m`` [m] of the surface (default 0.02);
    ``results``: a dataset folder of this config's sweep (``solve --results``) to warm-start from
    its nearest reachable plan at ``mu``, as its sweep did, so the plan's verdict reproduces the
    dataset's.  The solvers are those of a sweep (a fatrop solve is bounded here too, in a child
    process: :func:`clio_reach.jump.hard_limit.bounded`).
    Returns a :class:`~clio_reach.jump.planner.Plan` (``plan.verdict``: the target's status,
    ``plan.verified``, ``plan.as_dict()``)."""
    from .config import check_lift_off, check_mu, check_target, solve_patch
    from .errors import InputError
    from .sweeps.solve import solve_target

    cfg = _config(config)
    mu = check_mu(mu) if mu is not None else cfg.sweep.mu[0]
    p0 = list(cfg.p0_m) if p0_m is None else [float(c) for c in p0_m]
    check_lift_off(p0, cfg.scene, cfg.robot, "p0_m", cfg.checks.landing_tol_m)
    check_target(list(target_m), cfg, "target_m")
    target = [float(c) for c in target_m]
    patch = "grid"
    if patch_m is None:
        if foot_tol_m is not None:
            raise InputError("foot_tol_m", foot_tol_m, "only with patch_m")
    else:
        patch = solve_patch(cfg, target, patch_m, foot_tol_m, ("patch_m", "foot_tol_m", "target_m"))
    return solve_target(cfg, p0, target, mu, patch, results)


def sweep(config, out=None, jobs: int = 0, fresh: bool = False, progress: bool = False,
          backend: str | None = None, scheduler: str | None = None, refine: int = 0,
          grow: bool | None = None, max_targets: int | None = None):
    """Run or resume the sweep of a config into the dataset folder ``out`` (default
    ``results/<config name>``), as ``clio-reach sweep`` does (both call
    :func:`clio_reach.sweeps.run.run`): a config with ``[sweep.study]`` is one sweep per study
    value into ``out/<column>_<value>/``; ``fresh``: start over, as the CLI does without
    ``--resume``; ``refine``: K bisections of the frontier (``--refine K``,
    :mod:`clio_reach.sweeps.refine`); ``grow``: grow the grid until the region closes
    (``--grow``; default: ``[sweep.grow]``); ``max_targets``: ``--max-targets``.
    Returns a :class:`~clio_reach.sweeps.run.RunReport` (``report.per_mu``, ``report.refine``,
    ``report.grow`` of a sweep; ``report.sweeps`` and ``report.grows``: one per study value;
    ``report.no_result``: why no target got a result, when none did); read the rows with
    :func:`clio_reach.load_results` (a study's with :func:`clio_reach.load_study`)."""
    from .sweeps.run import run

    cfg = _config(config)
    return run(cfg, out, jobs=jobs, fresh=fresh, progress=progress, backend=backend, scheduler=scheduler,
               max_targets=max_targets, refine=refine, grow=grow, fields=("jobs", "scheduler", "refine"))


def grow(config, out=None, jobs: int = 0, progress: bool = False, max_layers: int | None = None):
    """Grow the grid of a swept dataset ``out`` (default ``results/<config name>``) until its
    reachable region closes or a limit stops it, as ``clio-reach sweep --grow`` does after the
    sweep (:mod:`clio_reach.sweeps.grow`; ``sweep.grow`` of the config, ``max_layers`` overriding
    its ``max_layers``).  Returns a :class:`~clio_reach.sweeps.grow.GrowReport` (``rounds``,
    ``stopped``: the limit of each face still cut, ``extent``)."""
    import dataclasses

    from .sweeps.grow import GrowSettings, grow_sweep

    cfg = _config(config)
    out = Path("results") / cfg.name if out is None else Path(out)
    settings = cfg.sweep.grow or GrowSettings()
    if max_layers is not None:
        settings = dataclasses.replace(settings, max_layers=max_layers)
    return grow_sweep(cfg, out, jobs=jobs, progress=progress, settings=settings)


def summarise(results, mu=None):
    """The per-mu summary (:func:`clio_reach.sweeps.summary.summarise`) of a dataset folder (or of a
    DataFrame of rows): the table of ``clio-reach summary``, unrounded."""
    import pandas as pd

    from .sweeps.store import load_results
    from .sweeps.summary import NEEDED_COLUMNS, summarise as _summarise

    df = results if isinstance(results, pd.DataFrame) else load_results(results, columns=NEEDED_COLUMNS, mu=mu)
    return _summarise(df)


def graph(config, out, jobs: int = 0, progress: bool = False):
    """Build (or resume) the jump graph of a config's ``[graph]`` into the folder ``out``, as
    ``clio-reach graph`` does (:mod:`clio_reach.sweeps.graph`).  Returns a
    :class:`~clio_reach.sweeps.graph.GraphReport` (``planned``, ``solves``, ``pairs``, ``edges``)."""
    from .sweeps.graph import build_graph

    return build_graph(_config(config), Path(out), jobs=jobs, progress=progress)


def route(graph_dir, start, goal, minimize: str = "energy", max_jumps: int | None = None, mu=None):
    """The best route over the stored jump graph ``graph_dir`` from the patch ``start`` = (Y, Z)
    [m] to ``goal``, as ``clio-reach route`` finds it (:func:`clio_reach.sweeps.route.find_route`:
    exact over the verified edges; ``minimize``: "energy", "jumps" or "time"; at most
    ``max_jumps`` jumps).  Returns a :class:`~clio_reach.sweeps.route.Route` (``found``,
    ``jumps``, ``winch_energy_J``, ``closest`` when not found, ``note``: one line when the
    edges' plans minimise another objective than ``minimize`` asks (the graph's ``[graph]
    objective``), ``as_dict()``)."""
    from .sweeps.route import find_route

    return find_route(graph_dir, tuple(start), tuple(goal), minimize, max_jumps, mu,
                      fields=("start", "goal", "minimize", "max_jumps", "mu"))
