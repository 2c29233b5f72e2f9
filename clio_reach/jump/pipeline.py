"""The one way a target is planned: ``clio-reach solve``, :func:`clio_reach.plan_jump`, the
sweep's chains and hole filling, ``--refine`` and ``--grow`` all call :func:`plan_target`
(and :func:`fill_target`, the re-plan of a target from its neighbours' plans).

:func:`plan_target`, in this order (the reasons for each step are measured on the paper grid,
see the comments):

0. **Reach bound.** A target that the ballistic + winch envelope proves out of reach
   (:mod:`clio_reach.physics.reach_bound`) is not solved: unreachable, its miss the certified
   lower bound (``Strategy.reach_bound``).
1. **Quick starts** (only with a warm start): the hard-terminal OCP on the fine transcription,
   a few iterations each from the target's own plan at the nearest mu done (``seed``), then from
   the warm start's last reachable plan moved along the chain (a secant), along the tangent of the
   solution path, or unmoved (:class:`~clio_reach.jump.warm_start.ChainState`).  A quick start
   that fatrop ends unconverged but primal feasible (its dual infeasibility stalls on the
   two-rope NLP) is polished by IPOPT from its iterate (``POLISH_MAX_ITER``, ``... >polish``);
   on a chain whose last ``STALLED_STEPS`` plans needed that (``ChainState.stalled``) the next
   step first runs from fatrop's low-barrier option set, capped at ``QUICK_MAX_ITER``
   (``...~low``), and is polished from there.
2. **Screen:** the miss-distance OCP (terminal constraint replaced by min |p(tf) - pf|, always
   feasible) on the coarse transcription, from the warm start's last screen (moved along the chain)
   and the cold starts; ``SCREEN_STARTS`` successful screens at most.
3. **Miss distance** on the fine transcription for a screened miss within the band
   (``Strategy.fine_miss_band_m``, at least ``retry_miss_m``).
4. **Hard terminal** on the fine transcription from the screened plan, the seed, the warm
   start's plan and the cold starts, once a miss-distance solve reaches the target.
5. **Replay**: every plan is replayed open loop and verified (:meth:`Planner.finish`); without a
   verified hard-terminal plan, the fine miss-distance plan itself when it lands within
   ``verify_tol_m``.
6. **Verdict**: :func:`clio_reach.status.verdict`.

A sweep adds only what a chain gives: the warm start (a
:class:`~clio_reach.jump.warm_start.ChainState` and a seed plan).  Budgets in iterations decide
every verdict; the clocks (``TargetRules.time_limit_s``, every solve's ``ocp.max_cpu_time_s``;
both CPU time, which a busy machine does not bring nearer) are a safety net only: a target they
stop in any stage is a ``timeout`` (retried on resume), never a verdict.  So is a target not reached after a stopped one on its chain (``ChainState.stopped``: its
warm start depends on the machine's speed too); a resumed sweep plans the chain again.  Everything here takes plain settings (planners, :class:`TargetRules`), never a Config.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..physics import reach_bound
from ..status import clock_stopped, verdict
from . import hard_limit
from .ocp import SCREEN_COST_SHARE
from .planner import Plan, rank_plans
from .solver import QUICK_MAX_ITER, Solution
from .warm_start import LOW_LABEL, POLISH_LABEL, ChainState


def cpu_seconds() -> float:
    """The CPU time [s] this thread has used, with the forked children it ran its fatrop solves in
    outside a sweep's worker (:func:`clio_reach.jump.hard_limit.children_cpu_s`): the clock of a
    target's time limit, which a busy machine does not move faster, nor other threads of the
    process (a Dask worker's, a notebook's)."""
    return time.thread_time() + hard_limit.children_cpu_s()


SCREEN_STARTS = 2   # successful screening solves tried before a target is called out of reach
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
STALLED_STEPS = 2        # plans in a row that fatrop stalled on (ChainState.stalled) before a chain
#                          steps from the low barrier (_quick_starts).  Measured, one process, the
#                          same reachable rows in every variant: after one, the two-rope wall's
#                          fatrop iterations 23 415 -> 15 100 (IPOPT's 1 570 -> 1 900), but the
#                          friction study's (the dirac push, where a stall is a one-off and a
#                          low-barrier step from a neighbour mostly ends infeasible) +6 000 and
#                          18 375 -> 18 778 solves; after two: 23 415 -> 17 575 (IPOPT's 1 786) on
#                          the wall (one process, 3 interleaved rounds: 69.2 / 45.0 / 52.5 s ->
#                          51.7 / 40.3 / 44.6 s of CPU), the friction study 18 463 solves, the
#                          default sweep 2475 (2474)
POLISH_MAX_ITER = 20     # IPOPT's cap on the polish of a quick start that fatrop left unconverged
#                          (below).  fatrop's stage-wise regularisation stalls the dual infeasibility
#                          of the two-rope NLP near 1e-5 (its Riccati recursion needs every stage's
#                          reduced Hessian positive definite, the whole NLP's is): measured on the
#                          two-rope wall at 1 m (configs/one-vs-two-ropes.toml, 143 targets), 54 of
#                          the 97 quick starts of reachable targets ran to fatrop's cap (80 did not
#                          help, nor any of its option sets), primal feasible and at IPOPT's
#                          objective to 1e-7, and even from IPOPT's own solution fatrop ran 80
#                          iterations; IPOPT from fatrop's last iterate (with its multipliers)
#                          converged on all of them in 2-25 iterations (10-20 ms), where each had
#                          gone through the screening and IPOPT's hard solve from the screened plan
#                          (~100 ms); on the unreachable targets it fails, at up to its cap
POLISH_MAX_VIOLATION = 1e-3  # and only from an iterate that meets every row within this (the rows'
#                          units: m, m/s, N).  Measured (fatrop's iterates at the cap, the row
#                          violation against the polish): the two-rope wall at 1 m, 65 quick starts:
#                          every iterate at most 6.6e-7 polished in 2-11 iterations, the 16 from
#                          7.7e-3 up polished in 17-20 or failed (all 12 unreachable targets among
#                          them, 1.2e-2 and up); configs/paper.toml, 52: the 12 at most 7.3e-5 in
#                          2-5, the 40 from 2.4e-3 up failed at the cap (~117 ms each) but 2, and the
#                          same reachable targets there and on both sweeps at full size


@dataclass(frozen=True)
class Strategy:
    """How the pipeline spends its iterations (none of it changes what *reachable* means; the
    defaults are those of every sweep and solve, the others exist to measure and test them).

    ``reach_bound``: skip the targets the ballistic + winch envelope proves out of reach
    (:mod:`clio_reach.physics.reach_bound`; they are stored as unreachable, unsolved).

    ``screen_secant``: a chain's screens start from the last one moved along the chain (a secant),
    and from the last one itself only when that fails.  Measured (one job, chains in order, every
    verdict and plan source the same, misses within 9e-7 m): fatrop, paper grid at mu = 0.7:
    38 826 -> 34 638 iterations (the screens 16 920 -> 12 732), mu = 1.0: 44 506 -> 41 464,
    mu = 0.3: 44 533 -> 44 190; IPOPT (its starts carry duals): 38 160 -> 38 069.

    ``edge_dual`` [cost per m]: the chain step is not tried when the last reachable plan's terminal
    multiplier is larger than this: |lambda| of its rows p(tf) - p_f = 0, the sensitivity
    |dJ*/dp_f| of its optimal cost to the target.  It grows without bound towards the edge of the
    reachable region, where the terminal constraint can only just be met, so a large one says the
    step crosses the edge.  The target then takes the path it takes after a failed step (the
    screening), so every verdict is the one a failed step gives.  Measured on the paper grid
    (configs/friction-study.toml, fatrop, every step tried, chains in order on one job): at
    mu = 0.7 the 803 steps that converge had at most 254, and 79 of the 130 that fail had more than
    300 (3071 of their 5066 iterations); at mu = 0.3 at most 45, and 67 of 182 fail above 300; at
    mu = 1.0 at most 251, and 70 of 153.

    ``fine_miss_band_m`` [m]: targets whose screened miss is within this band get the miss
    re-solved on the fine transcription (their stored ``miss_distance_m`` is then the fine one,
    ``miss_source = "fine"``); None: the band is ``retry_miss_m``.  Farther targets keep the coarse
    screening estimate (``miss_source = "screen"``), an upper bound that may exceed the fine miss
    by centimetres.

    ``hard_cold_band_m`` [m]: a target whose fine miss-distance solve (``retry_miss_m``'s band)
    stops with a miss within this band (above ``miss_tol_m``) is not called out of reach before the hard-terminal OCP on the
    fine transcription has been tried from the warm start's plan and the cold starts (the miss
    solve can stop in a local optimum: on the rock wall's graph, (-4, -8) -> (-1, -6) m ended at
    0.48 m and the hard cold starts verify it at 599.5 J).  This can change a verdict (to
    reachable only).  0: off, every sweep's default; a jump graph's edges use
    :data:`GRAPH_HARD_COLD_BAND_M` (:func:`clio_reach.sweeps.chains.target_rules`)."""

    reach_bound: bool = True
    screen_secant: bool = True
    edge_dual: float = 300.0
    fine_miss_band_m: float | None = None
    hard_cold_band_m: float = 0.0


GRAPH_HARD_COLD_BAND_M = 0.6   # the band [m] of Strategy.hard_cold_band_m on a jump graph's edges
HARD_COLD_MAX_ITER = 150       # IPOPT's cap on each of those hard cold starts (the verified ones: 33-109)
# the cold starts (Planner.cold_starts' names) those hard solves start from, after the warm
# ones: measured with every start tried, on the pillar graph (configs/routes-paper.toml: 17 edges
# in the band, none verified) and the rock sub-lattice (Y -4...-1, Z -9...-6: 20 in the band, 17
# verified, 11 from "wind_in", 6 from the chain's plan), the pendulum guesses verified none and
# took 58 % of the band's 78 s of CPU; "wind_in_long" verified none either: without it the pillar
# graph, the rock sub-lattice and the two-rope sub-lattice (configs/routes-two-ropes.toml, Y -2...1,
# Z -10...-6) verify the same edges (194, 161, 169) with 17, 1 and 25 fewer solves (777 -> 760,
# 481 -> 480, 603 -> 578), each a failed IPOPT hard solve of 80-150 iterations (~0.3 s)
HARD_COLD_STARTS = ("wind_in",)


@dataclass(frozen=True)
class TargetRules:
    """What a target's planning may spend: ``retry_miss_m`` [m] (``sweep.retry_miss_m``: a
    screened miss within it is worth the fine solves), ``time_limit_s`` [s of CPU time,
    :func:`cpu_seconds`] (``sweep.target_time_limit_s``: a safety net, see the module docstring),
    and the :class:`Strategy`."""

    retry_miss_m: float = 0.15
    time_limit_s: float = 30.0
    strategy: Strategy = Strategy()

    def fine_band_m(self) -> float:
        band = self.strategy.fine_miss_band_m
        return max(band if band is not None else self.retry_miss_m, self.retry_miss_m)


@dataclass
class TargetOutcome:
    """What planning one target found.  ``target``: the given point [m] (a foot point with a foot
    offset); ``best``: the best plan (None: no hard-terminal solve was tried); ``miss_m`` [m]:
    the best converged miss distance (inf: none); ``stopped``: why a clock stopped it ("":
    it was not); ``bound_m`` [m]: the certified miss lower bound of a target never solved."""

    target: tuple
    verdict: str
    best: Plan | None = None
    miss_m: float = math.inf
    miss_source: str = "screen"
    plan_source: str = "hard"
    screen_sol: Solution | None = None
    screen_label: str = "none"
    attempts: int = 0
    iterations: int = 0
    elapsed_s: float = 0.0
    stopped: str = ""
    bound_m: float | None = None
    screen_hit: bool = False        # the screen reached the target (without a screen: the plan did)
    fallback: object = None         # () -> the Plan of the best miss-distance solve (to show one), or None

    @property
    def reached(self) -> bool:
        return self.best is not None and self.best.verified

    @property
    def solution(self) -> tuple | None:
        """(w, lam_x, lam_g) of the reachable plan, else None."""
        if not self.reached:
            return None
        s = self.best.solution
        return (s.w, s.lam_x, s.lam_g)

    @property
    def screen(self) -> tuple | None:
        s = self.screen_sol
        return (s.w, s.lam_x, s.lam_g) if s is not None else None


@dataclass
class _Run:
    """One target's planning in progress: the planners, points, parameters and counters."""

    fine: object
    p0: np.ndarray
    pf: np.ndarray
    mu: float
    rules: TargetRules
    clock: object
    deadline: float
    frame: object = None
    thr: np.ndarray = None
    hpv: np.ndarray = None
    attempts: int = 0
    iterations: int = 0
    stopped: str = ""
    fallback: object = None

    last: tuple | None = None       # (planner, Solution, mode) of the last solve

    def keep_fallback(self, planner, sol: Solution, label: str, mode: str = "miss") -> None:
        """``sol`` (a solve of ``planner``) is the plan to show without a better one."""
        self.fallback = lambda: planner.finish(self.p0, self.pf, self.mu, self.frame, self.thr, sol, mode,
                                               0.0, self.iterations, self.attempts, label)

    def solve(self, planner, pvec, mode, start, **kw) -> Solution:
        """One solve, counted; a solve that its CPU-time limit ended marks the target stopped."""
        w0, lx, lg = start
        s = planner.solver.solve(pvec, mode, np.asarray(w0, float),
                                 None if lx is None else np.asarray(lx, float),
                                 None if lg is None else np.asarray(lg, float), **kw)
        self.attempts += 1
        self.iterations += max(s.iterations, 0)
        self.last = (planner, s, mode)
        if clock_stopped(s.solver_status) and not self.stopped:
            self.stopped = (f"time limit: ocp.max_cpu_time_s = "
                            f"{planner.settings.max_cpu_time_s:g} s of CPU stopped a solve")
        return s

    def out_of_time(self) -> bool:
        """Past the target's time limit: the caller stops here, and the target is stopped."""
        if self.clock() > self.deadline:
            if not self.stopped:
                self.stopped = f"time limit: sweep.target_time_limit_s = {self.rules.time_limit_s:g} s of CPU reached"
            return True
        return False

    def finish(self, sol, mode, label) -> Plan:
        return self.fine.finish(self.p0, self.pf, self.mu, self.frame, self.thr, sol, mode, 0.0,
                                self.iterations, self.attempts, label)


def beyond_envelope_m(planner, p0, pf, strategy: Strategy = Strategy()) -> float | None:
    """The certified miss lower bound [m] of a target (CoM points p0 -> pf [m]) out of the
    envelope's reach of ``planner``'s robot, else None.  A landing patch's miss is at least the
    bound less the patch's reach radius (:meth:`~clio_reach.physics.targets.Patch.reach_radius_m`,
    the farthest landing point of the patch from its centre); a patch on a curved surface is never
    skipped."""
    if not strategy.reach_bound:
        return None
    s, tol = planner.settings, planner.checks.verify_tol_m
    env = reach_bound.Envelope.of(planner.params, s.impulse_model, s.tf_min_s, s.tf_max_s)
    if planner.patch is None:
        return reach_bound.out_of_reach(env, p0, pf, tol)
    radius = planner.patch.reach_radius_m(planner.scene, planner.params)  # with a foot offset: the CoM's
    if radius is None:
        return None
    b = reach_bound.miss_lower_bound_m(env, p0, pf) - radius
    return b if b > tol else None


def edge_dual(planner, sol) -> float:
    """|lambda| of the terminal rows p(tf) - p_f of the plan ``sol`` = (w, lam_x, lam_g) on
    ``planner``'s transcription [cost per m] (0 without multipliers)."""
    if sol[2] is None:
        return 0.0
    return float(np.linalg.norm(np.asarray(sol[2], float)[planner.solver.tr.g_terminal]))


def resample(src, dst, w) -> np.ndarray:
    """A start on the transcription of planner ``dst`` from the decision vector ``w`` of planner
    ``src``: the same tf and push, Fr sampled at the middle of each of ``dst``'s control
    intervals (each grid its own: :meth:`~clio_reach.jump.ocp.Transcription.control_times_s`), and
    the states interpolated at ``dst``'s nodes (coarse -> fine after a screen, fine -> coarse
    to screen from a neighbour's plan)."""
    u = src.solver.unpack(np.asarray(w, float))
    t_d, t_s = dst.solver.tr.control_times_s(u["tf_s"]), u["t_controls_s"]
    idx = np.clip(np.searchsorted(t_s, 0.5 * (t_d[:-1] + t_d[1:]), side="right") - 1, 0, len(t_s) - 2)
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


def _fatrop_steps(planner, pvec) -> bool:
    """Does fatrop solve the chain steps (a warm hard-terminal start) of the parameters pvec?"""
    s = planner.solver
    return s.fatrop_start("hard", True, PREDICTED_MAX_ITER, not s.landing_needed(pvec)) is not None


def _polishable(planner, pvec, sol: Solution, cap: int) -> bool:
    """Is ``sol`` a hard-terminal quick start (capped at ``cap``) that fatrop ended unconverged,
    worth IPOPT's polish from its iterate: primal feasible within POLISH_MAX_VIOLATION?  Not a
    solve stopped by a clock, nor one IPOPT ran."""
    s = planner.solver
    return (s.fatrop_start("hard", True, cap, not s.landing_needed(pvec)) is not None
            and sol.iterations > 0 and not clock_stopped(sol.solver_status)
            and not sol.solver_status.startswith("error") and bool(np.all(np.isfinite(sol.w)))
            and s.row_violation(pvec, "hard", sol.w) <= POLISH_MAX_VIOLATION)


def _start(fine, q0, qf, mu, rules, clock) -> _Run:
    p0, pf = fine.centre_of_mass(np.asarray(q0, float)), fine.centre_of_mass(np.asarray(qf, float))
    run = _Run(fine, p0, pf, mu, rules, clock, clock() + rules.time_limit_s)
    run.frame = fine.frame(p0)
    run.thr = fine.thresholds(p0, pf)
    run.hpv = fine.solver.parameters(p0, pf, mu, run.frame.normal, run.frame.tangent, run.thr, "hard")
    return run


def plan_target(fine, screen, q0, qf, mu: float, warm: ChainState | None = None, seed=None,
                rules: TargetRules = TargetRules(), label: str = "chain",
                clock=cpu_seconds) -> TargetOutcome:
    """Plan the target ``qf`` [m] from the lift-off point ``q0`` [m] at friction coefficient
    ``mu`` (foot points with a foot offset: the OCP plans the centres of mass) with the fine and
    the screening planner (the same config, the screen on ``sweep.screen_intervals``); ``warm``:
    what a chain gives (``label`` names its starts), ``seed``: the target's own plan at the
    nearest mu done, (w, lam_x, lam_g).  ``clock``: seconds, for the time limit (the outcome's
    ``elapsed_s`` is wall time).  See the module docstring."""
    t0 = time.perf_counter()
    warm = warm or ChainState()
    tol = fine.checks.verify_tol_m
    q0, qf = np.asarray(q0, float), np.asarray(qf, float)
    target = tuple(float(c) for c in qf)
    p0, pf = fine.centre_of_mass(q0), fine.centre_of_mass(qf)
    b = beyond_envelope_m(fine, p0, pf, rules.strategy)
    if b is not None:
        return TargetOutcome(target, verdict(False, False, b, tol), miss_m=b, miss_source="bound",
                             bound_m=b, elapsed_s=time.perf_counter() - t0)
    run = _start(fine, q0, qf, mu, rules, clock)
    if warm.stopped:   # its start depends on a stopped target's: so does any verdict but reachable
        run.stopped = "time limit: a target before it on its chain was stopped (or lost)"
    plan, label_used, quick_failed = _quick_starts(run, warm, seed, qf, label)
    if plan is not None:
        return _outcome(run, target, plan, label_used, 0.0, None, t0)
    screen_sol, miss, screen_label = _screen(run, screen, warm, qf, quick_failed)
    best, miss, miss_source, plan_source = _fine_stages(run, screen, screen_sol, miss, warm, seed, label)
    if run.fallback is None and screen_sol is not None:
        run.keep_fallback(screen, screen_sol, screen_label)
    return _outcome(run, target, best, screen_label, miss, screen_sol, t0, miss_source, plan_source)


def _quick_starts(run: _Run, warm: ChainState, seed, qf, label):
    """Step 1: (a verified plan or None, its label, whether a quick start failed).  Each quick
    start has a tight iteration cap: the target's plan at the nearest mu already done (a plan at
    a neighbouring mu most often converges in a few iterations; where it is a KKT point of this
    mu's NLP, its friction cone inactive, it is taken as it is, :meth:`~clio_reach.jump.solver.
    JumpSolver.start_solution`), then, when the previous target
    of the chain was reachable, its plan (with duals), extrapolated along the chain when the two
    plans before it lie on its line."""
    fine = run.fine
    quick, after_low = [], None   # after_low: the usual step behind a stalled chain's low one
    if seed is not None:
        quick.append(("mu_seed", seed, QUICK_MAX_ITER, False))
    sol = warm.sol
    at_edge = sol is not None and warm.reached and edge_dual(fine, sol) > run.rules.strategy.edge_dual
    if sol is not None and warm.reached and not at_edge:
        # the secant where the two plans before lie on the chain's line, else the tangent of
        # the solution path (the first step of a branch, after a gap), else the plan itself.
        # Measured on the default sweep (4428 targets, the same reachable set in every variant):
        # 43 708 IPOPT iterations with the secant or the plan, 43 369 with the tangent in place
        # of the plan; the tangent first converges in 10.3 iterations where it does, against
        # 17.4 from the secant on the same steps, but it fails on 7 % of them (an active set
        # changes along the step) and those go to the screening: 45 941, and 47 126 with the
        # secant tried after a failed tangent (the extra quick start at the region's edge)
        predicted = warm.predict(qf)   # the chain steps between the rows' (given) targets
        # the tangent only for IPOPT, which starts from its duals too: fatrop takes the primal
        # alone and re-centres, and there the tangent's KKT solve cost more than it saved
        # (fatrop compiled, one job: 34 638 iterations with it, 34 844 from the plan itself, the
        # same verdicts, and ~0.85 s of CPU for its 114 tangents; IPOPT: 38 069 against 38 828)
        tangent = (warm.tangent(fine, run.p0, run.mu, run.hpv)
                   if predicted is None and not _fatrop_steps(fine, run.hpv) else None)
        if predicted is not None:
            step = (label + "+secant", predicted, PREDICTED_MAX_ITER, False)
        elif tangent is not None:
            step = (label + "+tangent", tangent, PREDICTED_MAX_ITER, True)
        else:
            step = (label, sol, CHAIN_MAX_ITER, False)
        if warm.stalled >= STALLED_STEPS and _fatrop_steps(fine, run.hpv):
            # where fatrop stalled on the steps before (its dual infeasibility near 1e-5, polished
            # by IPOPT), it stalls again: the step from a low barrier parameter, capped at
            # QUICK_MAX_ITER (fatrop's "seed" set), reaches the same stall in fewer iterations
            # and is polished from there; the usual step after it only where that ended
            # infeasible (not polished)
            quick.append((step[0] + LOW_LABEL, step[1], QUICK_MAX_ITER, False))
            after_low = step[0]
        quick.append(step)
    # when none returns below (a step not tried at the region's edge counts as failed: the
    # same path after it)
    quick_failed = bool(quick) or at_edge
    polished_low = False
    for name, start, cap, precise in quick:
        if polished_low and name == after_low:
            break   # the low step's iterate was feasible and IPOPT's polish did not verify it
        # the plan at another mu is this mu's solution too where the friction cone is inactive
        # (mu enters only its rows): taken as it is when its KKT error here is within tol
        s = fine.solver.start_solution(run.hpv, "hard", *start) if name == "mu_seed" else None
        if s is None:
            s = run.solve(fine, run.hpv, "hard", start, max_iter=cap, precise=precise)
        if not s.success and _polishable(fine, run.hpv, s, cap):
            s = run.solve(fine, run.hpv, "hard", (s.w, s.lam_x, s.lam_g), max_iter=POLISH_MAX_ITER, ipopt=True)
            polished_low = name.endswith(LOW_LABEL)
            name += POLISH_LABEL
        if s.success:
            plan = run.finish(s, "hard", name)
            if plan.verified:
                return plan, name, quick_failed
    return None, "none", quick_failed


def _screen(run: _Run, screen, warm: ChainState, qf, quick_failed: bool):
    """Step 2: (the best screening solve or None, its miss [m], its label)."""
    frame, p0, pf, mu, thr = run.frame, run.p0, run.pf, run.mu, run.thr
    checks = run.fine.checks
    spv = screen.solver.parameters(p0, pf, mu, frame.normal, frame.tangent, thr, "miss", SCREEN_COST_SHARE)
    screen_sol, miss, screen_label = None, math.inf, "none"
    starts = []
    if warm.screen is not None:
        ahead = warm.predict_screen(qf) if run.rules.strategy.screen_secant else None
        if ahead is not None:
            starts.append(("chain+secant", lambda: ahead))
        starts.append(("chain", lambda: warm.screen))
    for name, make in screen.cold_starts(p0, pf, frame, mu):
        starts.append((name, lambda make=make: (make(), None, None)))
    if warm.screen is not None and warm.screen_hit and not quick_failed:
        # the chain's previous target was reachable on the screen: its neighbour most likely is
        # too, and a hard-terminal solve from there proves it in a few iterations (not tried
        # after a quick fine start failed: measured, it then seldom converges, and skipping it
        # saved 6-17 % of the iterations of a grid column, with the same reachable targets)
        hpv_s = screen.solver.parameters(p0, pf, mu, frame.normal, frame.tangent, thr, "hard")
        s = run.solve(screen, hpv_s, "hard", warm.screen, max_iter=2 * QUICK_MAX_ITER)
        if s.success:
            return s, 0.0, "chain_hard"
    n_ok = 0
    for name, make in starts:
        if n_ok >= SCREEN_STARTS:
            break
        if name == "chain" and screen_label == "chain+secant":
            continue  # the chain's start, moved along it, converged: it stands for the chain's
        if run.out_of_time():
            break
        s = run.solve(screen, spv, "miss", make())
        if not s.success:
            continue
        n_ok += 1
        m = screen.solver.miss_m(s.w, pf)
        if m < miss:
            screen_sol, miss, screen_label = s, m, name
        if miss <= checks.miss_tol_m or miss > run.rules.retry_miss_m:
            break  # reachable on the screen, or out of reach (measured on the paper grid: at the
            #        boundary all six cold starts find the miss distance of the chain's start)
    return screen_sol, miss, screen_label


def _fine_stages(run: _Run, screen, screen_sol, miss, warm: ChainState, seed, label):
    """Steps 3-5: (best plan or None, miss [m], miss source, plan source).  The hard terminal
    constraint is only tried once a miss-distance solve says the target is within reach."""
    fine, pf, checks = run.fine, run.pf, run.fine.checks
    fine_from, fine_miss, w_up, miss_source = None, None, None, "screen"
    fpv = fine.solver.parameters(run.p0, pf, run.mu, run.frame.normal, run.frame.tangent, run.thr, "miss")
    if screen_sol is not None and miss <= run.rules.fine_band_m() and not run.out_of_time():
        w_up = resample(screen, fine, screen_sol.w)
        if miss <= checks.miss_tol_m:
            fine_from = ("screen", (w_up, None, None))
        else:  # near the edge: the fine transcription may reach what the coarse one cannot
            s = run.solve(fine, fpv, "miss", (w_up, None, None))
            if s.success:
                fine_miss = s
                # the fine transcription's miss: the coarse one only sorts targets
                miss, miss_source = fine.solver.miss_m(s.w, pf), "fine"
                if miss <= checks.miss_tol_m:
                    fine_from = ("screen+fine_miss", (s.w, s.lam_x, s.lam_g))
    best = None
    if fine_from is not None:
        best = _hard_starts(run, fine_from, warm, seed, label)
    elif (miss_source == "fine" and checks.miss_tol_m < miss <= run.rules.strategy.hard_cold_band_m
          and not run.out_of_time()):
        best = _hard_starts(run, None, warm, seed, label)   # the fine miss solve's optimum may be local
    # no verified hard-terminal plan: the miss-distance plan itself, when it lands within
    # verify_tol_m (the definition of reachable; e.g. targets just outside the set that the
    # hard constraint can meet exactly, where IPOPT reports an infeasible problem)
    plan_source = "hard"
    if (best is None or not best.verified) and w_up is not None and not run.out_of_time():
        if fine_miss is None and fine_from is not None:  # the screen hit: no fine miss solve yet
            s = run.solve(fine, fpv, "miss", (w_up, None, None))
            if s.success:
                fine_miss = s
                miss, miss_source = fine.solver.miss_m(s.w, pf), "fine"  # the fine transcription's
        if fine_miss is not None and fine.solver.miss_m(fine_miss.w, pf) <= checks.verify_tol_m:
            plan = run.finish(fine_miss, "miss", "fine_miss")
            if plan.verified:
                best, plan_source = plan, "miss"
    if fine_miss is not None:
        run.keep_fallback(fine, fine_miss, "fine_miss")
    return best, miss, miss_source, plan_source


def _hard_starts(run: _Run, fine_from, warm: ChainState, seed, label) -> Plan | None:
    """Step 4: the hard terminal constraint from the screened plan first (measured: it converges
    in ~17 iterations), then the neighbours' plans, then the cold starts; the best plan.
    ``fine_from`` None: no screened plan reaches the target (``Strategy.hard_cold_band_m``): then
    the warm starts and the cold starts of :data:`HARD_COLD_STARTS`, each solved by IPOPT
    (measured on the rock wall's graph, (-4, -8) -> (-1, -6) m: fatrop's hard cold starts fail
    there, IPOPT's verify the jump from the wind-in guess)."""
    fine = run.fine
    band = fine_from is None
    fstarts = [] if band else [(fine_from[0], lambda: fine_from[1])]
    kw = {"ipopt": True, "max_iter": HARD_COLD_MAX_ITER} if band else {}
    if seed is not None:
        fstarts.append(("mu_seed", lambda: seed))
    if warm.sol is not None:
        fstarts.append((label, lambda: warm.sol))
    for name, make in fine.cold_starts(run.p0, run.pf, run.frame, run.mu):
        if not band or name in HARD_COLD_STARTS:
            fstarts.append((name, lambda make=make: (make(), None, None)))
    best, n_unverified = None, 0
    for name, make in fstarts:
        if run.out_of_time():
            break
        s = run.solve(fine, run.hpv, "hard", make(), **kw)
        plan = run.finish(s, "hard", name)
        if best is None or rank_plans(plan) < rank_plans(best):
            best = plan
        if plan.verified:
            break
        n_unverified += plan.status == "unverified"
        if n_unverified >= 2:
            break  # converged twice but the replay disagrees: other starts find the same
    return best


def _outcome(run: _Run, target, best, screen_label, miss, screen_sol, t0, miss_source="screen",
             plan_source="hard") -> TargetOutcome:
    verified = best is not None and best.verified
    checks = run.fine.checks
    if best is None and run.fallback is None and run.last is not None:
        planner, sol, mode = run.last
        run.keep_fallback(planner, sol, "last", mode)
    return TargetOutcome(target, verdict(verified, bool(run.stopped), miss, checks.verify_tol_m),
                         best, miss, miss_source, plan_source, screen_sol, screen_label, run.attempts,
                         run.iterations, time.perf_counter() - t0, "" if verified else run.stopped,
                         screen_hit=miss <= checks.miss_tol_m if screen_sol is not None else verified,
                         fallback=run.fallback)


def fill_target(fine, q0, qf, mu: float, neighbours, rules: TargetRules = TargetRules(),
                clock=cpu_seconds) -> TargetOutcome | None:
    """Re-plan the target ``qf`` [m] from its reachable neighbours' plans (``neighbours``:
    [(label, (w, lam_x, lam_g))], in order) until one verifies: the sweep's hole filling, the
    refinement's second chance and ``solve --results``'s.  None: proven out of reach (nothing
    to fill).  The outcome is reachable, a timeout (stopped by a clock), or, neither,
    ``solver_failed`` (the caller keeps the verdict it had).  ``clock``: as :func:`plan_target`'s."""
    t0 = time.perf_counter()
    q0, qf = np.asarray(q0, float), np.asarray(qf, float)
    if beyond_envelope_m(fine, fine.centre_of_mass(q0), fine.centre_of_mass(qf), rules.strategy) is not None:
        return None
    run = _start(fine, q0, qf, mu, rules, clock)
    mpv = fine.solver.parameters(run.p0, run.pf, mu, run.frame.normal, run.frame.tangent, run.thr, "miss")
    found, source = None, "hard"
    for name, sol in neighbours:
        if run.out_of_time():
            break
        try:
            found, source = _fill_from(run, mpv, name, tuple(np.asarray(a, float) for a in sol))
        except Exception:  # noqa: BLE001 - a failed attempt is just a failed attempt
            continue
        if found is not None:
            break
    target = tuple(float(c) for c in qf)
    out = _outcome(run, target, found, "fill", math.nan, None, t0, "fine", source)
    return out


def _fill_from(run: _Run, mpv, name, start):
    """One hole-filling attempt from a neighbour's plan: the miss-distance OCP first (it
    converges where the hard terminal constraint cannot be met: measured, ~20 iterations where
    the hard solve ran to its 80-iteration cap on 89 of 103 attempts), then the hard terminal
    constraint from its solution when it reaches the target, or directly from the neighbour's
    plan when the miss solve failed; without a verified hard plan, the miss-distance plan itself
    when it lands within ``verify_tol_m``.  Returns (verified plan or None, plan source)."""
    fine, pf, checks = run.fine, run.pf, run.fine.checks
    m = run.solve(fine, mpv, "miss", start)

    def miss_plan():
        """The miss-distance plan itself, when its replay lands within verify_tol_m."""
        if m.success and fine.solver.miss_m(m.w, pf) <= checks.verify_tol_m:
            plan = run.finish(m, "miss", name + ">miss")
            if plan.verified:
                return plan, "miss"
        return None, "hard"

    if m.success:
        if fine.solver.miss_m(m.w, pf) > checks.miss_tol_m:
            return miss_plan()
        start = (m.w, m.lam_x, m.lam_g)
    s = run.solve(fine, run.hpv, "hard", start)
    plan = run.finish(s, "hard", name)
    if plan.verified:
        return plan, "hard"
    return miss_plan()
