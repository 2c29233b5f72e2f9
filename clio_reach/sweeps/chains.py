"""Reachability sweep: target grid x friction coefficients, warm-started, in parallel.

For each mu (in the config's order) the grid's targets are planned in three steps:

1. **Chains** (parallel).  For every X a *spine* runs along Z outwards from p0's Z through the
   target of each (X, Z) nearest p0's Y, and from each spine target *branches* run outwards
   along Y (:func:`~clio_reach.sweeps.grid_chains.make_chains`).  The client hands a chain's targets to
   the workers a few at a time (:mod:`clio_reach.sweeps.runner`), each task with the state the
   previous one left (:class:`~clio_reach.sweeps.chain_state.ChainState`; a branch starts from
   the state after its spine target), so chains run in parallel.  Each target is planned
   with the real OCP (hard terminal constraint, fine transcription) in a few iterations from a
   *quick start* when it has one: its own plan at the nearest mu already done, then, if the
   chain's previous target was reachable, its plan (duals included) extrapolated along the
   chain from the plan before it (a secant predictor), or, without a plan before it on the
   chain's line, moved along the tangent of the solution path (:mod:`clio_reach.jump.sensitivity`).
   Otherwise it is *screened* by the
   miss-distance OCP (terminal constraint replaced by min |p(tf) - pf|, always feasible) on a
   coarse transcription (``screen_intervals``), warm-started from the chain's last screen, moved
   along the chain when the two screens before lie on its line (``SCREEN_SECANT``); a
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
import math
import time
from dataclasses import dataclass

import numpy as np

from .. import __version__
from ..config import Config, load_config_text, make_planner
from ..jump.ocp import SCREEN_COST_SHARE
from ..jump.solver import QUICK_MAX_ITER
from ..jump.planner import Plan, rank_plans as _rank
from ..physics import reach_bound
from ..status import ERROR, EXCLUDED, REACHABLE, SOLVER_FAILED, TIMEOUT, UNREACHABLE, verdict
from ..physics.targets import SurfaceGrid
from .chain_state import ChainState

SCREEN_STARTS = 2   # successful screening solves tried before a target is called out of reach
SCREEN_SECANT = True  # the chain's screens start from the last one moved along the chain (a secant),
#                      and from the last one itself only when that fails.  Measured (one job, chains
#                      in order, every verdict and plan source the same, misses within 9e-7 m):
#                      fatrop, paper grid at mu = 0.7: 38 826 -> 34 638 iterations (the screens
#                      16 920 -> 12 732), mu = 1.0: 44 506 -> 41 464, mu = 0.3: 44 533 -> 44 190;
#                      IPOPT (its starts carry duals): 38 160 -> 38 069
PREDICTED_MAX_ITER = 40  # cap of the quick start from the chain's extrapolated plan, and
CHAIN_MAX_ITER = 40      # from the chain's previous plan when it cannot be extrapolated (a branch's
#                          first target).  Measured on the paper grid with one rope: 62 of 75
#                          reachable targets converge within 30.  The two-rope robot needs more
#                          (configs/one-vs-two-ropes.toml's wall, 255 targets, chains in order):
#                          converged quick starts took 22 iterations (median), 95 % within 35, and
#                          with caps of 18 (the chain's plan) and 30 (extrapolated) 81 of 187
#                          failed at the cap and went through the screening (~100 more
#                          iterations each); with 40 and 40 the sweep took 7020 iterations instead
#                          of 13035 (one rope: 3670 instead of 3747), the same verdicts on every
#                          target of both (60 and 60: 7338)

# --- worker side ---------------------------------------------------------------------------------

_PLANNERS: dict = {}


def _planners(cfg_text: str, cfg_name: str, ipopt_only: bool = False):
    """(config, fine planner, screening planner) of a config, built once per process;
    ``ipopt_only``: with IPOPT for every solve whatever ``[ocp] solver`` says (a task re-run
    after its worker died, :mod:`clio_reach.sweeps.dispatch`: libfatrop may have hung there)."""
    key = (cfg_text, cfg_name, bool(ipopt_only))
    if key not in _PLANNERS:
        cfg = load_config_text(cfg_text, cfg_name)
        if ipopt_only:
            cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver="ipopt"))
        fine = make_planner(cfg)
        screen_cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, n_intervals=cfg.sweep.screen_intervals))
        screen = make_planner(screen_cfg)
        for other in [k for k in _PLANNERS if k[:2] != key[:2]]:
            del _PLANNERS[other]  # another config's: only this config's two variants are kept
        _PLANNERS[key] = (cfg, fine, screen)
    return _PLANNERS[key]


def _fatrop_steps(planner, pvec) -> bool:
    """Does fatrop solve the chain steps (a warm hard-terminal start) of the parameters pvec?"""
    s = planner.solver
    return s.fatrop_start("hard", True, PREDICTED_MAX_ITER, not s.landing_needed(pvec)) is not None


def _miss_m(planner, w, pf) -> float:
    """|p(tf) - c| [m] of the decision vector ``w`` of ``planner``'s transcription: the planned
    landing's distance from target pf (the point, or its landing patch)."""
    return planner.solver.miss_m(w, pf)


def _resample(src, dst, w) -> np.ndarray:
    """A start on the transcription of planner ``dst`` from the decision vector ``w`` of planner
    ``src``: the same tf and push, Fr sampled at the middle of each of ``dst``'s intervals, and
    the states interpolated at ``dst``'s nodes (coarse -> fine after a screen, fine -> coarse
    to screen from a neighbour's plan)."""
    u = src.solver.unpack(np.asarray(w, float))
    n_d, n_s = dst.settings.n_intervals, src.settings.n_intervals
    idx = np.minimum(((np.arange(n_d) + 0.5) * n_s / n_d).astype(int), n_s - 1)
    t, keep = np.unique(u["t_nodes_s"], return_index=True)
    x = u["x_nodes"][keep]

    def state_at(time_s):
        if time_s <= 0.0:
            return x[0]
        return np.array([np.interp(time_s, t, x[:, i]) for i in range(6)])

    out = dst.solver.pack(u["tf_s"], u["fun_N"], u["fut_N"], u["fr_N"][:, idx], state_at, fub_N=u["fub_N"])
    if dst.solver.tr.idx_patch is not None and src.solver.tr.idx_patch is not None:
        out[dst.solver.tr.idx_patch] = np.asarray(w, float)[src.solver.tr.idx_patch]  # the landing point in the patch
    return out


@dataclass
class TargetResult:
    row: dict
    solution: tuple | None      # (w, lam_x, lam_g) of a reachable plan
    screen: tuple | None        # (w, lam_x, lam_g) of the screening solve
    screen_hit: bool = False    # the screen reached the target
    reached: bool = False       # the target is reachable


def plan_target(cfg: Config, fine, screen, p0, pf, mu, state: "ChainState | None" = None,
                seed_sol=None, neighbour_label="chain", deadline=None) -> TargetResult:
    """Screen and plan one target from the chain's ``state`` (see the module docstring).
    Never raises."""
    t_start = time.perf_counter()
    deadline = deadline or (t_start + cfg.sweep.target_time_limit_s)
    try:
        return _plan_target(cfg, fine, screen, p0, pf, mu, state or ChainState(), seed_sol,
                            neighbour_label, t_start, deadline)
    except Exception as exc:  # one bad target never stops the sweep
        row = _base_row(cfg, p0, pf, mu)
        row.update(status=ERROR, reason=f"{type(exc).__name__}: {exc}"[:300],
                   solve_time_s=time.perf_counter() - t_start)
        return TargetResult(row, None, None)


REACH_BOUND = True
"""Skip the targets that the ballistic + winch envelope proves out of reach
(:mod:`clio_reach.physics.reach_bound`): they are stored as unreachable, unsolved."""


def beyond_envelope_m(cfg: Config, p0, pf) -> float | None:
    """The certified miss lower bound [m] of a target out of the envelope's reach, else None.
    A landing patch's miss is at least the bound less the patch's reach radius
    (:meth:`~clio_reach.physics.targets.Patch.reach_radius_m`, the farthest landing point of the
    patch from its centre); a patch on a curved surface is never skipped."""
    if not REACH_BOUND:
        return None
    env = reach_bound.Envelope.of(cfg.robot, cfg.ocp.impulse_model, cfg.ocp.tf_min_s, cfg.ocp.tf_max_s)
    patch = cfg.sweep.grid.patch() if isinstance(cfg.sweep.grid, SurfaceGrid) else None
    if patch is None:
        return reach_bound.out_of_reach(env, p0, pf, cfg.checks.verify_tol_m)
    radius = patch.reach_radius_m(cfg.scene, cfg.robot)  # with a foot offset: the CoM's radius
    if radius is None:
        return None
    b = reach_bound.miss_lower_bound_m(env, p0, pf) - radius
    return b if b > cfg.checks.verify_tol_m else None


def _bound_row(cfg: Config, p0, pf, mu, b_m: float, t_start: float) -> dict:
    """The row of a target beyond the envelope: unreachable, its miss the certified lower bound."""
    row = _base_row(cfg, p0, pf, mu)
    row.update(status=UNREACHABLE, reason=reach_bound.reason(b_m), miss_distance_m=b_m,
               miss_source="bound", solver_status="not solved: reach bound", warm_start="none",
               attempts=0, iterations=0, solve_time_s=time.perf_counter() - t_start)
    return row


def _plan_target(cfg, fine, screen, p0, pf, mu, state, seed_sol, neighbour_label, t_start, deadline):
    chain_sol, chain_screen = state.sol, state.screen
    # the row is keyed by the given points (foot points with a foot offset); the OCP plans the
    # centre of mass, as Planner.plan does (the same points without an offset)
    q0, qf = np.asarray(p0, float), np.asarray(pf, float)
    p0, pf = fine.centre_of_mass(q0), fine.centre_of_mass(qf)
    b = beyond_envelope_m(cfg, p0, pf)
    if b is not None:
        return TargetResult(_bound_row(cfg, q0, qf, mu, b, t_start), None, None)
    frame = fine.frame(p0)
    thr = fine.thresholds(p0, pf)
    hpv = fine.solver.parameters(p0, pf, mu, frame.normal, frame.tangent, thr, "hard")
    attempts, iters = 0, 0

    def timed_out():
        return time.perf_counter() > deadline

    # 0. quick starts, each with a tight iteration cap: this target's plan at the nearest mu
    #    already done (a plan at a neighbouring mu most often converges in a few iterations),
    #    then, when the previous target of the chain was reachable, its plan (with duals),
    #    extrapolated along the chain when the two plans before it lie on its line
    quick = []
    if seed_sol is not None:
        quick.append(("mu_seed", seed_sol, QUICK_MAX_ITER, False))
    at_edge = chain_sol is not None and state.reached and edge_dual(fine, chain_sol) > EDGE_DUAL
    if chain_sol is not None and state.reached and not at_edge:
        # the secant where the two plans before lie on the chain's line, else the tangent of
        # the solution path (the first step of a branch, after a gap), else the plan itself.
        # Measured on the default sweep (4428 targets, the same reachable set in every variant):
        # 43 708 IPOPT iterations with the secant or the plan, 43 369 with the tangent in place
        # of the plan; the tangent first converges in 10.3 iterations where it does, against
        # 17.4 from the secant on the same steps, but it fails on 7 % of them (an active set
        # changes along the step) and those go to the screening: 45 941, and 47 126 with the
        # secant tried after a failed tangent (the extra quick start at the region's edge)
        predicted = state.predict(qf)   # the chain steps between the rows' (given) targets
        # the tangent only for IPOPT, which starts from its duals too: fatrop takes the primal
        # alone and re-centres, and there the tangent's KKT solve cost more than it saved
        # (fatrop compiled, one job: 34 638 iterations with it, 34 844 from the plan itself, the
        # same verdicts, and ~0.85 s of CPU for its 114 tangents; IPOPT: 38 069 against 38 828)
        tangent = (state.tangent(fine, p0, mu, hpv)
                   if predicted is None and not _fatrop_steps(fine, hpv) else None)
        if predicted is not None:
            quick.append((neighbour_label + "+secant", predicted, PREDICTED_MAX_ITER, False))
        elif tangent is not None:
            quick.append((neighbour_label + "+tangent", tangent, PREDICTED_MAX_ITER, True))
        else:
            quick.append((neighbour_label, chain_sol, CHAIN_MAX_ITER, False))
    quick_failed = bool(quick) or at_edge  # when none returns below (a step not tried at the
    #                                        region's edge counts as failed: the same path after it)
    for label, start, cap, precise in quick:
        s = fine.solver.solve(hpv, "hard", *start, max_iter=cap, precise=precise)
        attempts += 1
        iters += max(s.iterations, 0)
        if s.success:
            plan = fine.finish(p0, pf, mu, frame, thr, s, "hard", 0.0, iters, attempts, label)
            if plan.verified:
                return _result(cfg, q0, qf, mu, plan, label, 0.0, None, attempts, iters,
                               t_start, deadline)
    # 1. screening: miss distance on the coarse transcription (always feasible, fast)
    spv = screen.solver.parameters(p0, pf, mu, frame.normal, frame.tangent, thr, "miss", SCREEN_COST_SHARE)
    screen_sol, miss, screen_label = None, math.inf, "none"
    starts = []
    if chain_screen is not None:
        ahead = state.predict_screen(qf) if SCREEN_SECANT else None
        if ahead is not None:
            starts.append(("chain+secant", lambda: ahead))
        starts.append(("chain", lambda: chain_screen))
    for label, make in screen.cold_starts(p0, pf, frame, mu):
        starts.append((label, lambda make=make: (make(), None, None)))
    n_ok = 0
    if chain_screen is not None and state.screen_hit and not quick_failed:
        # the chain's previous target was reachable on the screen: its neighbour most likely is
        # too, and a hard-terminal solve from there proves it in a few iterations (not tried
        # after a quick fine start failed: measured, it then seldom converges, and skipping it
        # saved 6-17 % of the iterations of a grid column, with the same reachable targets)
        hpv_s = screen.solver.parameters(p0, pf, mu, frame.normal, frame.tangent, thr, "hard")
        s = screen.solver.solve(hpv_s, "hard", *chain_screen, max_iter=2 * QUICK_MAX_ITER)
        attempts += 1
        iters += max(s.iterations, 0)
        if s.success:
            screen_sol, miss, screen_label = s, 0.0, "chain_hard"
            starts = []
    for label, make in starts:
        if timed_out() or n_ok >= SCREEN_STARTS:
            break
        if label == "chain" and screen_label == "chain+secant":
            continue  # the chain's start, moved along it, converged: it stands for the chain's
        w0, lx, lg = make()
        s = screen.solver.solve(spv, "miss", w0, lx, lg)
        attempts += 1
        iters += max(s.iterations, 0)
        if not s.success:
            continue
        n_ok += 1
        m = _miss_m(screen, s.w, pf)
        if m < miss:
            screen_sol, miss, screen_label = s, m, label
        if miss <= cfg.checks.miss_tol_m or miss > cfg.sweep.retry_miss_m:
            break  # reachable on the screen, or out of reach (measured on the paper grid: at the
            #        boundary all six cold starts find the miss distance of the chain's start)
    # 2. the real plan, on the fine transcription; the hard terminal constraint is only tried
    #    once a miss-distance solve says the target is within reach
    best: Plan | None = None
    fine_from = None
    miss_source = "screen"
    fine_miss = None  # the fine transcription's miss-distance solve (its plan may be accepted)
    fpv = fine.solver.parameters(p0, pf, mu, frame.normal, frame.tangent, thr, "miss")
    w_up = None
    if screen_sol is not None and miss <= fine_miss_band_m(cfg) and not timed_out():
        w_up = _resample(screen, fine, screen_sol.w)
        if miss <= cfg.checks.miss_tol_m:
            fine_from = ("screen", (w_up, None, None))
        else:  # near the edge: the fine transcription may reach what the coarse one cannot
            s = fine.solver.solve(fpv, "miss", w_up)
            attempts += 1
            iters += max(s.iterations, 0)
            if s.success:
                fine_miss = s
                fm = _miss_m(fine, s.w, pf)
                miss, miss_source = fm, "fine"  # the fine transcription's miss: the coarse one only sorts targets
                if fm <= cfg.checks.miss_tol_m:
                    fine_from = ("screen+fine_miss", (s.w, s.lam_x, s.lam_g))
    if fine_from is not None:
        # the screened plan first (measured: it converges in ~17 iterations), then the
        # neighbours' plans, then the cold starts
        fstarts = [(fine_from[0], lambda: fine_from[1])]
        if seed_sol is not None:
            fstarts.append(("mu_seed", lambda: seed_sol))
        if chain_sol is not None:
            fstarts.append((neighbour_label, lambda: chain_sol))
        for label, make in fine.cold_starts(p0, pf, frame, mu):
            fstarts.append((label, lambda make=make: (make(), None, None)))
        n_unverified = 0
        for label, make in fstarts:
            if timed_out():
                break
            w0, lx, lg = make()
            s = fine.solver.solve(hpv, "hard", np.asarray(w0, float),
                                  None if lx is None else np.asarray(lx, float),
                                  None if lg is None else np.asarray(lg, float))
            attempts += 1
            iters += max(s.iterations, 0)
            plan = fine.finish(p0, pf, mu, frame, thr, s, "hard", 0.0, iters, attempts, label)
            if best is None or _rank(plan) < _rank(best):
                best = plan
            if plan.verified:
                break
            n_unverified += plan.status == "unverified"
            if n_unverified >= 2:
                break  # converged twice but the replay disagrees: other starts find the same
    # 3. no verified hard-terminal plan: the miss-distance plan itself, when it lands within
    #    verify_tol_m (the definition of reachable; e.g. targets just outside the set that the
    #    hard constraint can meet exactly, where IPOPT reports an infeasible problem)
    plan_source = "hard"
    if (best is None or not best.verified) and w_up is not None and not timed_out():
        if fine_miss is None and fine_from is not None:  # the screen hit: no fine miss solve yet
            s = fine.solver.solve(fpv, "miss", w_up)
            attempts += 1
            iters += max(s.iterations, 0)
            if s.success:
                fine_miss = s
                miss, miss_source = _miss_m(fine, s.w, pf), "fine"  # the fine transcription's
        if fine_miss is not None and _miss_m(fine, fine_miss.w, pf) <= cfg.checks.verify_tol_m:
            plan = fine.finish(p0, pf, mu, frame, thr, fine_miss, "miss", 0.0, iters, attempts, "fine_miss")
            if plan.verified:
                best, plan_source = plan, "miss"
    return _result(cfg, q0, qf, mu, best, screen_label, miss, screen_sol, attempts, iters,
                   t_start, deadline, miss_source, plan_source)


EDGE_DUAL = 300.0
"""The chain step is not tried when the last reachable plan's terminal multiplier is larger than
this: |lambda| of its rows p(tf) - p_f = 0, the sensitivity |dJ*/dp_f| of its optimal cost to the
target [cost per m].  It grows without bound towards the edge of the reachable region, where the
terminal constraint can only just be met, so a large one says the step crosses the edge.  The
target then takes the path it takes after a failed step (the screening), so every verdict is
the one a failed step gives.  Measured on the paper grid (configs/friction-study.toml, fatrop,
every step tried, chains in order on one job): at mu = 0.7 the 803 steps that converge had
at most 254, and 79 of the 130 that fail had more than 300 (3071 of their 5066 iterations); at
mu = 0.3 at most 45, and 67 of 182 fail above 300; at mu = 1.0 at most 251, and 70 of 153.
The cost's weights scale it: with larger weights fewer steps are tried, which costs time (never
a verdict), and with smaller ones more, which costs what it cost before."""


def edge_dual(planner, sol) -> float:
    """|lambda| of the terminal rows p(tf) - p_f of the plan ``sol`` = (w, lam_x, lam_g) on
    ``planner``'s transcription [cost per m] (0 without multipliers)."""
    if sol[2] is None:
        return 0.0
    return float(np.linalg.norm(np.asarray(sol[2], float)[planner.solver.tr.g_terminal]))


FINE_MISS_BAND_M = None
"""Targets whose screened miss is within this band [m] get the miss re-solved on the fine
transcription (their stored ``miss_distance_m`` is then the fine one, ``miss_source = "fine"``);
None: the band is ``sweep.retry_miss_m``.  Farther targets keep the coarse screening estimate
(``miss_source = "screen"``), an upper bound that may exceed the fine miss by centimetres."""


def fine_miss_band_m(cfg: Config) -> float:
    band = FINE_MISS_BAND_M if FINE_MISS_BAND_M is not None else cfg.sweep.retry_miss_m
    return max(band, cfg.sweep.retry_miss_m)


def _result(cfg, p0, pf, mu, best, screen_label, miss, screen_sol, attempts, iters, t_start, deadline,
            miss_source="screen", plan_source="hard"):
    """The row (and the solutions to pass along the chain) of a planned target."""
    row = _base_row(cfg, p0, pf, mu)
    elapsed = time.perf_counter() - t_start
    verified = best is not None and best.verified
    # cut short by the time limit: past the deadline while still within reach of the screen (a
    # target screened out of reach was finished, not cut)
    timed_out = (not verified and time.perf_counter() > deadline
                 and not (math.isfinite(miss) and miss > cfg.sweep.retry_miss_m))
    row["status"] = verdict(verified, timed_out, miss, cfg.checks.verify_tol_m)
    if best is not None:
        d = _copy_plan(row, best)
        row["warm_start"] = f"{screen_label}>{d['warm_start']}"
        row["reason"] = d["reason"]
    else:
        row["solver_status"] = "screen: " + (screen_sol.solver_status if screen_sol else "no solution")
        row["reason"] = "screening failed" if not math.isfinite(miss) else ""
        row["warm_start"] = screen_label
    if row["status"] == UNREACHABLE:
        row["reason"] = (f"out of reach: the best plan misses the target by {miss:.3g} m"
                         + (f" ({row['reason']})" if row["reason"] else ""))
    if timed_out:
        row["reason"] = f"time limit {cfg.sweep.target_time_limit_s:g} s reached; " + row["reason"]
    if verified:
        row["plan_source"] = plan_source
    # a reachable row of the miss-distance OCP keeps its plan's miss (the replay's is final_error_m)
    row["miss_distance_m"] = (best.miss_distance_m if plan_source == "miss" else 0.0) if verified else miss
    row["miss_source"] = None if verified or not math.isfinite(miss) else miss_source
    row["attempts"], row["iterations"], row["solve_time_s"] = attempts, iters, elapsed
    sol = None
    if best is not None and best.verified:
        sol = (best.solution.w, best.solution.lam_x, best.solution.lam_g)
        row["sol_w"], row["sol_lam_x"], row["sol_lam_g"] = (list(map(float, a)) for a in sol)
    scr = (screen_sol.w, screen_sol.lam_x, screen_sol.lam_g) if screen_sol is not None else None
    reached = best is not None and best.verified
    screen_hit = miss <= cfg.checks.miss_tol_m if screen_sol is not None else reached
    return TargetResult(row, sol, scr, screen_hit, reached)


PLAN_COLUMNS = ("solver_status", "tf_s", "fun_N", "fut_N", "fub_N", "push_frame", "kf_J", "winch_energy_J",
                "winch_motor_J", "winch_brake_J", "winch_effort", "winch_energy_ropes_J", "winch_motor_ropes_J",
                "winch_brake_ropes_J", "winch_effort_ropes", "final_error_m", "min_clearance_m", "fr_N",
                "fr_ropes_N", "warm_start")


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
              state: ChainState | None = None, ipopt_only: bool = False) -> tuple[list, ChainState]:
    """Worker task: plan targets of a chain in order, each warm-started from the previous one.

    seeds[i] is None or (w, lam_x, lam_g) of target i at the nearest mu already done; ``state``
    is the chain's state before targets[0] (a fresh chain: None).  The sweep hands a worker a
    few targets at a time with the state the previous task left (:mod:`clio_reach.sweeps.runner`);
    planning a whole chain in one call, or one target per call, gives the same rows.
    ``ipopt_only``: see :func:`_planners`.
    Returns ([(row, solution or None)] in chain order, the state after the last target).
    """
    cfg, fine, screen = _planners(cfg_text, cfg_name, ipopt_only)
    p0 = np.asarray(cfg.p0_m, float)
    state = state or ChainState()
    out = []
    for pf, seed in zip(targets, seeds):
        if seed is not None and (len(seed[0]) != fine.solver.tr.n_w
                                 or (seed[2] is not None and len(seed[2]) != fine.solver.tr.n_g)):
            seed = None  # a study value's plan of another NLP (another N or number of ropes)
        r = plan_target(cfg, fine, screen, p0, pf, mu, state, _tuple(seed), "chain")
        out.append((r.row, r.solution))
        state = state.after(r)
    return out, state


def fill_holes(cfg_text: str, cfg_name: str, mu: float, holes, ipopt_only: bool = False) -> list[tuple]:
    """Worker task: re-plan each hole from its reachable neighbours' plans (in the given order).

    holes: [(target, [(neighbour label, (w, lam_x, lam_g)), ...])]; ``ipopt_only``: see
    :func:`_planners`.  Returns [(row or None, sol)].
    """
    cfg, fine, _ = _planners(cfg_text, cfg_name, ipopt_only)
    q0 = np.asarray(cfg.p0_m, float)
    p0 = fine.centre_of_mass(q0)       # the OCP's points are the CoM's (see _plan_target)
    out = []
    for qf, neighbours in holes:
        qf = np.asarray(qf, float)
        pf = fine.centre_of_mass(qf)
        if beyond_envelope_m(cfg, p0, pf) is not None:   # proven out of reach: nothing to fill
            out.append((None, None))
            continue
        t0 = time.perf_counter()
        deadline = t0 + cfg.sweep.target_time_limit_s
        frame = fine.frame(p0)
        thr = fine.thresholds(p0, pf)
        hpv = fine.solver.parameters(p0, pf, mu, frame.normal, frame.tangent, thr, "hard")
        mpv = fine.solver.parameters(p0, pf, mu, frame.normal, frame.tangent, thr, "miss")
        found, found_source, attempts, iters = None, "hard", 0, 0
        for label, sol in neighbours:
            if time.perf_counter() > deadline:
                break
            try:
                plan, source, n_solves, n_iters = _fill_from(cfg, fine, p0, pf, mu, frame, thr, hpv, mpv,
                                                             label, tuple(np.asarray(a, float) for a in sol))
            except Exception:  # noqa: BLE001 - a failed attempt is just a failed attempt
                continue
            attempts += n_solves
            iters += n_iters
            if plan is not None and plan.verified:
                found, found_source = plan, source
                break
        if found is None:
            out.append((None, None))
            continue
        row = _base_row(cfg, q0, qf, mu)
        _copy_plan(row, found)
        sol = (found.solution.w, found.solution.lam_x, found.solution.lam_g)
        row.update(status=REACHABLE, reason="", plan_source=found_source, attempts=attempts,
                   miss_distance_m=found.miss_distance_m if found_source == "miss" else 0.0,
                   iterations=iters, solve_time_s=time.perf_counter() - t0)
        row["sol_w"], row["sol_lam_x"], row["sol_lam_g"] = (list(map(float, a)) for a in sol)
        out.append((row, sol))
    return out


def _fill_from(cfg, fine, p0, pf, mu, frame, thr, hpv, mpv, label, start):
    """One hole-filling attempt from a neighbour's plan: the miss-distance OCP first (it
    converges where the hard terminal constraint cannot be met: measured, ~20 iterations where
    the hard solve ran to its 80-iteration cap on 89 of 103 attempts), then the hard terminal
    constraint from its solution when it reaches the target, or directly from the neighbour's
    plan when the miss solve failed; without a verified hard plan, the miss-distance plan itself
    when it lands within ``verify_tol_m``.  Returns (plan or None, plan source "hard" | "miss",
    solves, iterations)."""
    m = fine.solver.solve(mpv, "miss", *start)
    iters = max(m.iterations, 0)

    def miss_plan(n_solves):
        """The miss-distance plan itself, when its replay lands within verify_tol_m."""
        if m.success and _miss_m(fine, m.w, pf) <= cfg.checks.verify_tol_m:
            plan = fine.finish(p0, pf, mu, frame, thr, m, "miss", 0.0, iters, n_solves, label + ">miss")
            if plan.verified:
                return plan, "miss", n_solves, iters
        return None, "hard", n_solves, iters

    if m.success:
        if _miss_m(fine, m.w, pf) > cfg.checks.miss_tol_m:
            return miss_plan(1)
        start = (m.w, m.lam_x, m.lam_g)
    s = fine.solver.solve(hpv, "hard", *start)
    iters += max(s.iterations, 0)
    plan = fine.finish(p0, pf, mu, frame, thr, s, "hard", 0.0, iters, 2, label)
    if plan.verified:
        return plan, "hard", 2, iters
    return miss_plan(2)


def worth_filling(status: str, miss_m: float, cfg: Config) -> bool:
    """Is a target that is not reachable worth re-planning from its neighbours' plans?

    Not when the screening found it out of reach (a finite miss beyond ``retry_miss_m``: on the
    paper grid every cold start agrees with that miss distance); yes when a solve failed or
    the replay disagreed, and near the edge."""
    if status in (REACHABLE, EXCLUDED):
        return False
    if status in (ERROR, TIMEOUT, SOLVER_FAILED):
        return True
    return not math.isfinite(miss_m) or miss_m <= cfg.sweep.retry_miss_m


def _tuple(seed):
    if seed is None:
        return None
    return tuple(np.asarray(a, float) for a in seed)


# --- client side ----------------------------------------------------------------------------------
