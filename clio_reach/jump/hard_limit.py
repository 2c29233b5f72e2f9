"""Hard limits that end the process: for native code that no flag can stop.

A sweep worker plans each task under a *task deadline* [s of wall time], after which the
process ends even when a solve hangs in native code (:func:`arm`;
:func:`clio_reach.sweeps.workers.run_task` arms it, only where the task owns its process).
Inside that, :func:`native_solve` bounds one native solve by its *CPU time* [s]: libfatrop 1.1.8
(as CasADi 3.7 ships it) has no time limit, and its search direction can cycle for ever
(``IpSearchDirImpl::compute_search_dir`` raises the regularisation in a ``while (!solved)`` loop
with no upper bound; measured: one chain step of configs/friction-study.toml at mu = 0.5, from
the tangent start at the target (0.754, 0.25, -9) m, spun at 100 % CPU for minutes in its fourth
iteration, where IPOPT solves it in 3 iterations and fatrop with other options in 11-13).  Such
a solve then ends the worker after ``limit_s`` seconds of CPU instead of the whole task budget,
and the sweep's client re-runs the task with IPOPT alone (:mod:`clio_reach.sweeps.dispatch`).

How: the task deadline is faulthandler's timer (``dump_traceback_later(exit=True)``, which fires
from its own C thread, so a solve that never returns to Python is ended too); the solve limit is
the process's virtual (user CPU time) interval timer, ``setitimer(ITIMER_VIRTUAL)``, whose
SIGVTALRM ends the process by default -- two system calls a solve (~4 us with the context
manager, measured), where re-arming faulthandler's timer around it cost ~100 us, and CPU time,
so a busy machine cannot make a healthy solve reach it.  Where SIGVTALRM has a handler (a
sampling profiler), the solve limit is not used.
Outside an armed task (``clio-reach solve``, a notebook, a test) nothing is armed and
:func:`native_solve` does nothing: ending that process is not ours to do.
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import signal

_armed = False        # a task deadline is armed in this process
_cpu_limits = False   # and SIGVTALRM ends it (its default action), so solves get their limit
_devnull = None       # faulthandler writes its traceback here (kept open)
_hang_next = False    # fault injection (tests): the next native solve hangs


def arm(budget_s: float) -> None:
    """End this process ``budget_s`` seconds of wall time from now, whatever it is doing then;
    from now on :func:`native_solve` limits apply."""
    global _armed, _cpu_limits, _devnull
    if _devnull is None:
        _devnull = open(os.devnull, "w")  # noqa: SIM115 - kept open for faulthandler
    faulthandler.dump_traceback_later(float(budget_s), exit=True, file=_devnull)
    _armed = True
    _cpu_limits = signal.getsignal(signal.SIGVTALRM) == signal.SIG_DFL


def cancel() -> None:
    """Disarm the task deadline and any solve limit within it."""
    global _armed, _hang_next
    _armed, _hang_next = False, False
    faulthandler.cancel_dump_traceback_later()
    signal.setitimer(signal.ITIMER_VIRTUAL, 0.0)


def armed() -> bool:
    return _armed


def inject_hang() -> None:
    """Fault injection: the next :func:`native_solve` block of this armed task spins for ever at
    full CPU, as libfatrop's loop does, so that its limit ends the process (:func:`cancel`
    clears it)."""
    global _hang_next
    _hang_next = True


@contextlib.contextmanager
def native_solve(limit_s: float):
    """Within an armed task, end the process when the block has used more than ``limit_s``
    seconds of CPU time (the task deadline holds throughout)."""
    global _hang_next
    if not (_armed and _cpu_limits):
        yield
        return
    signal.setitimer(signal.ITIMER_VIRTUAL, float(limit_s))
    try:
        if _hang_next:
            _hang_next = False
            while True:
                pass
        yield
    finally:
        signal.setitimer(signal.ITIMER_VIRTUAL, 0.0)
