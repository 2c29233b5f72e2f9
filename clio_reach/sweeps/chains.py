"""Reachability sweep: target grid x friction coefficients, warm-started, in parallel.

Every target is planned by :func:`clio_reach.jump.pipeline.plan_target` (the planning of
``clio-reach solve`` too); what a sweep adds is the warm start a chain gives, and the rows.

For each mu (in the config's order) the grid's targets are planned in three steps:

1. **Chains** (parallel).  For every X a *spine* runs along Z outwards from p0's Z through the
   target of each (X, Z) nearest p0's Y, and from each spine target *branches* run outwards
   along Y (:func:`~clio_reach.sweeps.grid_chains.make_chains`).  The client hands a chain's targets to
   the workers a few at a time (:mod:`clio_reach.sweeps.runner`), each task with the state the
   previous one left (:class:`~clio_reach.jump.warm_start.ChainState`; a branch starts from
   the state after its spine target), so chains run in parallel.  Each target is planned
   with the real OCP (hard terminal constraint, fine transcription) in a few iterations from a
   *quick start* when it has one: its own plan at the nearest mu already done, then, if the
   chain's previous target was reachable, its plan (duals included) extrapolated along the
   chain from the plan before it (a secant predictor), or, without a plan before it on the
   chain's line, moved along the tangent of the solution path (:mod:`clio_reach.jump.sensitivity`).
   Otherwise it is *screened* by the
   miss-distance OCP (terminal constraint replaced by min |p(tf) - pf|, always feasible) on a
   coarse transcription (``screen_intervals``), warm-started from the chain's last screen, moved
   along the chain when the two screens before lie on its line (``Strategy.screen_secant``); a
   target whose screened miss is within ``retry_miss_m`` gets the miss on the fine
   transcription (its stored ``miss_distance_m``; farther targets keep the coarse estimate)
   and, when that reaches the target, is planned with the real OCP from, in order: the
   screened plan, its plan at the nearest mu, the chain's last reachable plan, the cold
   pendulum guess and the "wind in first" guesses; without a verified one, the fine
   miss-distance plan itself when it lands within ``verify_tol_m``.  Only a plan verified by
   replay makes a target *reachable*; the verdicts are those of :mod:`clio_reach.status`.
2. **Hole filling** (parallel, Jacobi rounds).  Every target that is not reachable but has a
   reachable grid neighbour is re-planned from each such neighbour's plan (the miss-distance
   OCP first, then the hard terminal constraint from its solution); rounds repeat until no
   target changes.  A round uses only the state of the previous round, so its result does not
   depend on scheduling.
3. **Mirroring**.  When the scene is symmetric about Y = 0 and p0 lies on it, the +Y half is
   swept and mirrored (Fut negated); otherwise both halves are swept.

Workers receive numbers (config text, targets, seeds) and return numbers; each worker process
builds its planners once (cache in this module, keyed by the config hash).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from .. import __version__
from ..config import Config, load_config_text, make_planner
from ..jump.pipeline import (GRAPH_HARD_COLD_BAND_M, Strategy, TargetOutcome, TargetRules, cpu_seconds,
                             fill_target, plan_target as plan_one)
from ..jump.planner import Plan
from ..jump.warm_start import ChainState
from ..status import ERROR, SOLVER_FAILED, UNREACHABLE
from ..physics import reach_bound
from ..physics.targets import SurfaceGrid

# --- worker side ---------------------------------------------------------------------------------

_PLANNERS: dict = {}


def target_planners(cfg: Config, verbose: bool = False, patch="grid"):
    """(fine planner, screening planner) of a config: its OCP, and the same on
    ``sweep.screen_intervals`` (what :func:`clio_reach.jump.pipeline.plan_target` plans with);
    ``patch``: see :func:`clio_reach.config.make_planner`."""
    fine = make_planner(cfg, verbose=verbose, patch=patch)
    screen_cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, n_intervals=cfg.sweep.screen_intervals))
    return fine, make_planner(screen_cfg, verbose=verbose, patch=patch, screening=screening_nlp(cfg))


def screening_nlp(cfg: Config) -> bool:
    """Whether a config's screening transcription is an NLP of its own (not the fine one)."""
    return cfg.sweep.screen_intervals != cfg.ocp.n_intervals


def target_rules(cfg: Config, graph_edge: bool = False) -> TargetRules:
    """The planning rules of a config's targets (its ``[sweep]`` retry band and time limit);
    ``graph_edge``: an edge of a jump graph, whose near misses are tried with the hard-terminal
    cold starts too (``Strategy.hard_cold_band_m``: a graph's route needs every edge)."""
    strategy = Strategy(hard_cold_band_m=GRAPH_HARD_COLD_BAND_M) if graph_edge else Strategy()
    return TargetRules(retry_miss_m=cfg.sweep.retry_miss_m, time_limit_s=cfg.sweep.target_time_limit_s,
                       strategy=strategy)


def _planners(cfg_text: str, cfg_name: str, ipopt_only: bool = False):
    """(config, fine planner, screening planner) of a config, built once per process;
    ``ipopt_only``: with IPOPT for every solve whatever ``[ocp] solver`` says (a task re-run
    after its worker died, :mod:`clio_reach.sweeps.dispatch`: libfatrop may have hung there)."""
    key = (cfg_text, cfg_name, bool(ipopt_only))
    if key not in _PLANNERS:
        cfg = load_config_text(cfg_text, cfg_name)
        if ipopt_only:
            cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver="ipopt"))
        fine, screen = target_planners(cfg)
        for other in [k for k in _PLANNERS if k[:2] != key[:2]]:
            del _PLANNERS[other]  # another config's: only this config's two variants are kept
        _PLANNERS[key] = (cfg, fine, screen)
    return _PLANNERS[key]


@dataclass
class TargetResult:
    """A planned target's row and what its planning found (the chain's next state comes from it)."""
    row: dict
    outcome: TargetOutcome

    @property
    def solution(self) -> tuple | None:
        """(w, lam_x, lam_g) of a reachable plan, else None."""
        return self.outcome.solution


def plan_target(cfg: Config, fine, screen, p0, pf, mu, state: ChainState | None = None,
                seed_sol=None, neighbour_label="chain", rules: TargetRules | None = None,
                clock=cpu_seconds) -> TargetResult:
    """The row of one target of a sweep, planned by :func:`clio_reach.jump.pipeline.plan_target`
    from the chain's ``state`` and ``seed_sol`` (see the module docstring); ``rules``: default
    :func:`target_rules`.  Never raises."""
    t_start = time.perf_counter()
    try:
        out = plan_one(fine, screen, p0, pf, mu, state, seed_sol, rules or target_rules(cfg),
                       neighbour_label, clock)
    except Exception as exc:  # one bad target never stops the sweep
        row = _base_row(cfg, p0, pf, mu)
        row.update(status=ERROR, reason=f"{type(exc).__name__}: {exc}"[:300],
                   solve_time_s=time.perf_counter() - t_start)
        return TargetResult(row, TargetOutcome(tuple(float(c) for c in pf), ERROR))
    return TargetResult(outcome_row(cfg, p0, pf, mu, out), out)


def outcome_row(cfg: Config, p0, pf, mu, out: TargetOutcome) -> dict:
    """The stored row of a target's outcome (p0, pf: the given points [m])."""
    row = _base_row(cfg, p0, pf, mu)
    row["status"] = out.verdict
    if out.bound_m is not None:  # beyond the envelope: unreachable, its miss the certified lower bound
        row.update(reason=reach_bound.reason(out.bound_m), miss_distance_m=out.bound_m,
                   miss_source="bound", solver_status="not solved: reach bound", warm_start="none",
                   attempts=0, iterations=0, solve_time_s=out.elapsed_s)
        return row
    best, miss, verified = out.best, out.miss_m, out.reached
    if best is not None:
        d = _copy_plan(row, best)
        row["warm_start"] = f"{out.screen_label}>{d['warm_start']}"
        row["reason"] = d["reason"]
    else:
        sol = out.screen_sol
        row["solver_status"] = "screen: " + (sol.solver_status if sol else "no solution")
        row["reason"] = "screening failed" if not np.isfinite(miss) else ""
        row["warm_start"] = out.screen_label
    if row["status"] == UNREACHABLE:
        row["reason"] = (f"out of reach: the best plan misses the target by {miss:.3g} m"
                         + (f" ({row['reason']})" if row["reason"] else ""))
    if out.stopped:
        row["reason"] = f"{out.stopped}; " + row["reason"]
    if verified:
        row["plan_source"] = out.plan_source
    # a reachable row of the miss-distance OCP keeps its plan's miss (the replay's is final_error_m)
    row["miss_distance_m"] = (best.miss_distance_m if out.plan_source == "miss" else 0.0) if verified else miss
    row["miss_source"] = None if verified or not np.isfinite(miss) else out.miss_source
    row["attempts"], row["iterations"], row["solve_time_s"] = out.attempts, out.iterations, out.elapsed_s
    if verified:
        row["sol_w"], row["sol_lam_x"], row["sol_lam_g"] = (list(map(float, a)) for a in out.solution)
    return row


PLAN_COLUMNS = ("solver_status", "tf_s", "fun_N", "fut_N", "fub_N", "push_frame", "kf_J", "winch_energy_J",
                "winch_motor_J", "winch_brake_J", "winch_effort", "winch_energy_ropes_J", "winch_motor_ropes_J",
                "winch_brake_ropes_J", "winch_effort_ropes", "final_error_m", "min_clearance_m", "fr_N",
                "fr_ropes_N", "t_controls_s", "warm_start")


def _copy_plan(row: dict, plan: Plan) -> dict:
    """Copy a plan's stored columns into a row; returns the plan's dict."""
    d = plan.as_dict()
    for k in PLAN_COLUMNS:
        row[k] = d[k]
    # where it lands (the replay's): the foot point, as the row's keys (the CoM without a foot offset)
    row["land_x_m"], row["land_y_m"], row["land_z_m"] = d["land_foot_m"]
    return d


def _base_row(cfg: Config, p0, pf, mu) -> dict:
    frame_n, frame_t = _frame_cached(cfg, tuple(p0))
    return {
        "mu": float(mu), "x_m": float(pf[0]), "y_m": float(pf[1]), "z_m": float(pf[2]),
        "status": SOLVER_FAILED, "reason": "", "impulse_model": cfg.ocp.impulse_model,
        "tth_s": cfg.robot.tth_s, "mass_kg": cfg.robot.mass_kg, "p0_m": [float(c) for c in p0],
        "normal": frame_n, "tangent": frame_t, "mirrored": False, "clio_reach_version": __version__,
        "patch_m": cfg.sweep.grid.patch_m if isinstance(cfg.sweep.grid, SurfaceGrid) else 0.0,
        "p0_x_m": float(p0[0]), "p0_y_m": float(p0[1]), "p0_z_m": float(p0[2]),
    }


_FRAMES: dict = {}


def _frame_cached(cfg, p0):
    key = (id(cfg.scene), p0)
    if key not in _FRAMES:
        from ..physics.scene import lift_off_frame

        f = lift_off_frame(cfg.scene, p0)
        _FRAMES[key] = ([float(c) for c in f.normal], [float(c) for c in f.tangent])
    return _FRAMES[key]


def run_chain(cfg_text: str, cfg_name: str, mu: float, targets, seeds,
              state: ChainState | None = None, ipopt_only: bool = False, p0_m=None) -> tuple[list, ChainState]:
    """Worker task: plan targets of a chain in order, each warm-started from the previous one.

    seeds[i] is None or (w, lam_x, lam_g) of target i at the nearest mu already done; ``state``
    is the chain's state before targets[0] (a fresh chain: None).  The sweep hands a worker a
    few targets at a time with the state the previous task left (:mod:`clio_reach.sweeps.runner`);
    planning a whole chain in one call, or one target per call, gives the same rows.
    ``ipopt_only``: see :func:`_planners`; ``p0_m``: the lift-off point [m] (None: the config's;
    the planners do not depend on it, so a jump graph's lift-off points share them).
    Returns ([(row, solution or None)] in chain order, the state after the last target).
    """
    cfg, fine, screen = _planners(cfg_text, cfg_name, ipopt_only)
    p0 = np.asarray(cfg.p0_m if p0_m is None else p0_m, float)
    state = state or ChainState()
    rules = target_rules(cfg, graph_edge=p0_m is not None)
    out = []
    for pf, seed in zip(targets, seeds):
        if seed is not None and (len(seed[0]) != fine.solver.tr.n_w
                                 or (seed[2] is not None and len(seed[2]) != fine.solver.tr.n_g)):
            seed = None  # a study value's plan of another NLP (another N or number of ropes)
        r = plan_target(cfg, fine, screen, p0, pf, mu, state, _tuple(seed), "chain", rules)
        out.append((r.row, r.solution))
        state = state.after(r.outcome)
    return out, state


def fill_holes(cfg_text: str, cfg_name: str, mu: float, holes, ipopt_only: bool = False,
               p0_m=None) -> list[tuple]:
    """Worker task: re-plan each hole from its reachable neighbours' plans (in the given order,
    :func:`clio_reach.jump.pipeline.fill_target`).

    holes: [(target, [(neighbour label, (w, lam_x, lam_g)), ...])]; ``ipopt_only``: see
    :func:`_planners`; ``p0_m``: as :func:`run_chain`'s.  Returns [(row or None, sol)]: a reachable row and its plan, a ``timeout``
    row (a clock stopped the attempts: planned again on resume) and None, or (None, None)
    (the target keeps the row it has)."""
    cfg, fine, _ = _planners(cfg_text, cfg_name, ipopt_only)
    q0 = np.asarray(cfg.p0_m if p0_m is None else p0_m, float)
    rules = target_rules(cfg)
    out = []
    for qf, neighbours in holes:
        got = fill_target(fine, q0, qf, mu, neighbours, rules)
        if got is None or not (got.reached or got.stopped):
            out.append((None, None))
            continue
        row = _base_row(cfg, q0, np.asarray(qf, float), mu)
        row.update(status=got.verdict, reason=got.stopped, attempts=got.attempts,
                   iterations=got.iterations, solve_time_s=got.elapsed_s)
        if not got.reached:
            row.update(solver_status="not solved", miss_distance_m=float("nan"))
            out.append((row, None))
            continue
        _copy_plan(row, got.best)
        row.update(reason="", plan_source=got.plan_source,
                   miss_distance_m=got.best.miss_distance_m if got.plan_source == "miss" else 0.0)
        row["sol_w"], row["sol_lam_x"], row["sol_lam_g"] = (list(map(float, a)) for a in got.solution)
        out.append((row, got.solution))
    return out


def worth_filling(status: str, miss_m: float, cfg: Config) -> bool:
    """:func:`clio_reach.status.worth_filling` with the config's ``sweep.retry_miss_m``."""
    from ..status import worth_filling as rule

    return rule(status, miss_m, cfg.sweep.retry_miss_m)


def _tuple(seed):
    if seed is None:
        return None
    return tuple(np.asarray(a, float) for a in seed)


# --- client side ----------------------------------------------------------------------------------
