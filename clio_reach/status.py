"""The verdict of one target: the status vocabulary shared by the store, the summary, the maps
and the nightly report.

A target is *reachable* when some plan's replay lands within ``checks.verify_tol_m`` of it (the
definition; which OCP produced the plan is recorded beside the status, not in it).  Every other
verdict says why not:

* ``unreachable``   -- the best plan found misses by more than the tolerance (its miss distance
  [m] is stored with the row);
* ``solver_failed`` -- no usable plan: the solver did not converge from any start;
* ``timeout``       -- stopped by the per-target time limit (depends on the machine's load: a
  resumed sweep retries it);
* ``error``         -- an exception or a dead worker (never final: a resumed sweep retries it);
* ``excluded``      -- not admissible (behind the wall, above the anchor, inside an obstacle).
"""

from __future__ import annotations

REACHABLE = "reachable"
UNREACHABLE = "unreachable"
SOLVER_FAILED = "solver_failed"
TIMEOUT = "timeout"
ERROR = "error"
EXCLUDED = "excluded"

STATUSES = (REACHABLE, UNREACHABLE, SOLVER_FAILED, TIMEOUT, ERROR, EXCLUDED)
NOT_REACHED = (UNREACHABLE, SOLVER_FAILED, TIMEOUT, ERROR)   # admissible targets without a plan
RETRIED_ON_RESUME = (TIMEOUT, ERROR)                         # verdicts that are never final
