"""The verdict of one target: the status vocabulary shared by the store, the summary, the maps
and the nightly report.

A target is *reachable* when some plan's replay lands within ``checks.verify_tol_m`` of it (the
definition; which OCP produced the plan is recorded beside the status, in ``plan_source``:
``"hard"`` for the hard-terminal OCP, ``"miss"`` for the miss-distance OCP).  Every other
verdict says why not:

* ``unreachable``   -- the best plan found misses by more than the tolerance (its miss distance
  [m] is stored with the row, ``miss_distance_m``; ``miss_source`` says which transcription
  computed it: a local optimum, so an upper bound of the best achievable miss; or ``"bound"``
  for a target never solved because the ballistic + winch envelope proves it out of reach
  (:mod:`clio_reach.physics.reach_bound`): then the stored miss is a certified *lower* bound);
* ``solver_failed`` -- no usable plan: the solver did not converge from any start, or it
  converged to plans that the replay does not confirm while the miss distance is within the
  tolerance;
* ``timeout``       -- stopped by a clock, in whatever stage: the target's time limit
  (``sweep.target_time_limit_s``), a solve's (``ocp.max_cpu_time_s``), a task's budget in the
  sweep's dispatcher, all CPU time, or that task's wall-time deadline (three budgets, against a
  hang that sleeps).  These depend on the machine, so the verdict is never final: a resumed
  sweep plans the target again;
* ``error``         -- an exception or a dead worker (never final: a resumed sweep retries it);
* ``excluded``      -- not admissible (behind the wall, above the anchor, inside an obstacle).

The rule (:func:`verdict`), in this order: a plan whose replay verifies makes the target
*reachable*; a target that a clock stopped (a stage skipped at its time limit, or a solve
ended by IPOPT's CPU-time limit, :func:`clock_stopped`) is a *timeout*; a target whose
best converged miss-distance solve misses by more than ``verify_tol_m`` is *unreachable*;
anything else is *solver_failed*.  In particular a hard-terminal plan that converged but whose
replay misses (formerly "unverified") is **solver_failed**, not unreachable: the transcription
says the target is hit, the replay disagrees, so it is a numerical failure of the plan -- it
proves nothing about the target, and calling it unreachable would call a possibly reachable
target unreachable.

Datasets and reports written before this vocabulary used ``failed`` and ``unverified``; they
are read through :func:`from_legacy`: ``unverified`` -> ``solver_failed``; ``failed`` ->
``timeout`` when its reason starts with "time limit", ``unreachable`` when its stored miss
distance is finite and beyond the tolerance, ``solver_failed`` otherwise.

Budgets in iterations, not seconds, decide every other verdict, so a target's verdict is a
function of its config alone: the same on every machine, however busy.  The time limits (CPU
time, and a task's wall-time deadline three times its CPU budget) are a safety net far above a
normal solve
(:func:`clio_reach.jump.pipeline.plan_target`).
"""

from __future__ import annotations

import math

REACHABLE = "reachable"
UNREACHABLE = "unreachable"
SOLVER_FAILED = "solver_failed"
TIMEOUT = "timeout"
ERROR = "error"
EXCLUDED = "excluded"

STATUSES = (REACHABLE, UNREACHABLE, SOLVER_FAILED, TIMEOUT, ERROR, EXCLUDED)
NOT_REACHED = (UNREACHABLE, SOLVER_FAILED, TIMEOUT, ERROR)   # admissible targets without a plan
RETRIED_ON_RESUME = (TIMEOUT, ERROR)                         # verdicts that are never final

#: one line per status, for legends and docs
DESCRIPTIONS = {
    REACHABLE: "reachable (replay lands within the tolerance)",
    UNREACHABLE: "unreachable (best plan misses)",
    SOLVER_FAILED: "solver failed (no confirmed plan)",
    TIMEOUT: "timeout (time limit)",
    ERROR: "error",
    EXCLUDED: "excluded (not admissible)",
}

LEGACY_STATUSES = ("failed", "unverified")
PLAN_SOURCES = ("hard", "miss")
MISS_SOURCES = ("fine", "screen", "bound")   # "bound": a certified lower bound (physics.reach_bound)


#: solver statuses of a solve that a clock ended (IPOPT's max_wall_time, max_cpu_time)
CLOCK_STOPS = ("Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded")


def clock_stopped(solver_status: str) -> bool:
    """Did a clock (not an iteration budget) end the solve that returned ``solver_status``?"""
    return solver_status in CLOCK_STOPS


def verdict(verified: bool, timed_out: bool, miss_m: float, tol_m: float) -> str:
    """The status of a planned (admissible) target: see the module docstring.

    ``verified``: some plan's replay verified; ``timed_out``: a clock stopped some stage of
    its planning (whatever it found before); ``miss_m`` [m]: the best miss distance of a converged miss-distance solve (NaN or
    inf when none converged); ``tol_m`` [m]: ``checks.verify_tol_m``."""
    if verified:
        return REACHABLE
    if timed_out:
        return TIMEOUT
    if miss_m is not None and math.isfinite(miss_m) and miss_m > tol_m:
        return UNREACHABLE
    return SOLVER_FAILED


def from_legacy(status: str, reason=None, miss_m=None, tol_m: float = 0.01) -> str:
    """The status of a row written with the old vocabulary (others are returned unchanged)."""
    if status == "unverified":
        return SOLVER_FAILED
    if status != "failed":
        return status
    if isinstance(reason, str) and reason.startswith("time limit"):
        return TIMEOUT
    try:
        m = float(miss_m)
    except (TypeError, ValueError):
        m = math.nan
    return UNREACHABLE if math.isfinite(m) and m > tol_m else SOLVER_FAILED


def worth_filling(status: str, miss_m: float, retry_miss_m: float) -> bool:
    """Is a target that is not reachable worth re-planning from its neighbours' plans (the
    sweep's hole filling, the refinement's second chance, ``solve --results``)?

    Not when the screening found it out of reach (a finite miss beyond ``retry_miss_m`` [m]: on
    the paper grid every cold start agrees with that miss distance); yes when a solve failed or
    the replay disagreed, and near the edge."""
    if status in (REACHABLE, EXCLUDED):
        return False
    if status in (ERROR, TIMEOUT, SOLVER_FAILED):
        return True
    return not math.isfinite(miss_m) or miss_m <= retry_miss_m


def excluded_fields(why: str) -> dict:
    """The verdict columns of a target that is not admissible (never solved): ``why`` is its reason."""
    return dict(status=EXCLUDED, reason=why, attempts=0, iterations=0, solve_time_s=0.0)


def lost_fields(status: str, reason: str) -> dict:
    """The verdict columns of a target whose task was given up (``error``) or stopped by a task's
    budget (``timeout``): no plan, ``reason`` says what happened; both are retried on resume."""
    if status not in RETRIED_ON_RESUME:
        raise ValueError(f"a lost target is one of {RETRIED_ON_RESUME}, not {status!r}")
    return dict(status=status, reason=reason, solver_status="not solved", miss_distance_m=math.nan)
