"""One target outside a sweep, planned as the sweep plans it: ``clio-reach solve`` and
:func:`clio_reach.plan_jump`.

The planning is :func:`clio_reach.jump.pipeline.plan_target`, the sweep's; what a sweep's chain
gives a target (its warm start), ``results=DIR`` gives from a stored dataset of the same model:
the nearest reachable stored plan at the same mu, and, when that does not reach the target, the
hole filling from the target's reachable grid neighbours (:func:`~clio_reach.jump.pipeline.fill_target`,
as the sweep fills its holes).  So a map's verdict can be reproduced from the command line.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..config import Config
from ..errors import InputError
from ..jump.pipeline import Strategy, TargetOutcome, fill_target, plan_target
from ..jump.planner import Plan
from ..jump.warm_start import ChainState
from ..status import worth_filling
from .chains import target_planners, target_rules


def solve_target(cfg: Config, p0, target, mu: float, patch="grid", results=None,
                 verbose: bool = False, results_field: str = "results", model: Config | None = None,
                 planners: tuple | None = None) -> Plan:
    """Plan p0 -> target [m] at ``mu`` (see the module docstring); ``patch``: see
    :func:`clio_reach.config.make_planner`; ``results``: a dataset folder of the same model to
    warm-start from (``results_field`` names it in an error), ``model``: the config as swept, whose
    result hash the dataset carries (default ``cfg``; :func:`clio_reach.config.one_jump_config`
    may plan with another solver); ``planners``: (fine, screen) of ``cfg`` and ``patch`` to plan
    with (default: built here, :func:`~clio_reach.sweeps.chains.target_planners`).  Returns the best
    :class:`~clio_reach.jump.planner.Plan`, its ``verdict`` the target's status
    (:mod:`clio_reach.status`), ``miss_distance_m`` the best miss when it is not reachable.

    Unlike a sweep, a target that the reach bound proves out of reach is solved too (a plan to
    show; its verdict is unreachable either way)."""
    fine, screen = planners or target_planners(cfg, verbose=verbose, patch=patch)
    rules = dataclasses.replace(target_rules(cfg), strategy=Strategy(reach_bound=False))
    warm, neighbours = None, []
    if results is not None:
        warm, neighbours = stored_warm_start(model or cfg, results, mu, target, fine, results_field)
    out = plan_target(fine, screen, p0, target, mu, warm, None, rules, "results")
    if not out.reached and neighbours and worth_filling(out.verdict, out.miss_m, rules.retry_miss_m):
        filled = fill_target(fine, p0, target, mu, neighbours, rules)
        if filled is not None and (filled.reached or filled.stopped):
            filled.fallback = filled.fallback or out.fallback
            filled.attempts += out.attempts
            filled.iterations += out.iterations
            filled.elapsed_s += out.elapsed_s
            if not filled.reached:
                filled.miss_m = out.miss_m
            out = filled
    return outcome_plan(out)


def outcome_plan(out: TargetOutcome) -> Plan:
    """The plan to show of an outcome: the reachable (or best hard-terminal) plan, else the best
    miss-distance solve's, with the outcome's verdict, miss, solves and iterations."""
    if out.best is not None:
        plan = out.best
    elif out.fallback is not None:
        plan = out.fallback()
    else:   # every screen failed to converge: nothing to show but the verdict
        raise RuntimeError(f"no solve of the target converged ({out.verdict})")
    plan.verdict = out.verdict
    if not out.reached:
        plan.miss_distance_m = out.miss_m if math.isfinite(out.miss_m) else math.nan
        if out.stopped:
            plan.reason = f"{out.stopped}; {plan.reason}"
    plan.solve_time_s, plan.iterations, plan.attempts = out.elapsed_s, out.iterations, out.attempts
    if out.best is not None:
        plan.warm_start = f"{out.screen_label}>{plan.warm_start}"
    return plan


def stored_warm_start(cfg: Config, results, mu: float, target, fine, fieldname: str = "results"):
    """(the warm start, the hole-filling neighbours) that the dataset folder ``results`` gives the
    target [m] at ``mu``: a :class:`~clio_reach.jump.warm_start.ChainState` holding the nearest
    reachable stored plan (with its duals), and [(label, plan)] of the target's reachable grid
    neighbours in the sweep's order (:func:`~clio_reach.sweeps.grid_chains.grid_neighbours`).
    Only plans of the same model (result hash) and the same NLP are used; none: InputError."""
    from .frontier import grid_rows
    from .grid_chains import grid_neighbours, grid_step
    from .store import load_results, load_warm_starts, resolve_config_hash
    from .workers import _k3

    root = Path(results)
    if not root.is_dir():
        raise InputError(fieldname, str(results), "a dataset folder written by clio-reach sweep")
    n_w, n_g = fine.solver.tr.n_w, fine.solver.tr.n_g
    sols = {k: s for k, s in load_warm_starts(root, mu, resolve_config_hash(root, cfg)).items()
            if len(s[0]) == n_w and (s[2] is None or len(s[2]) == n_g)}
    if not sols:
        raise InputError(fieldname, str(results),
                         f"a dataset of this config's model with reachable plans at mu = {mu:g}")
    keys = np.array(list(sols))
    t = np.asarray(target, float)
    near = tuple(keys[int(np.argmin(np.linalg.norm(keys - t, axis=1)))])
    warm = ChainState(sol=sols[near], reached=True, sol_at=near)
    rows = grid_rows(load_results(root, columns=["status", "refine_level"], mu=mu))
    steps = tuple(grid_step(rows[c].to_numpy(float)) for c in ("x_m", "y_m", "z_m"))
    key = _k3(t)
    neighbours = [(f"fill:{n[0]:g},{n[1]:g},{n[2]:g}", sols[n]) for n in grid_neighbours(key, steps, cfg)
                  if n in sols]
    return warm, neighbours


