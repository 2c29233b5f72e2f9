"""Hard limits that end the process: for native code that no flag can stop.

A sweep worker plans each task under a *task budget* [s of CPU time], after which the
process ends even when a solve hangs in native code, and a *stall deadline* [s of wall time],
a multiple of it, for a hang that sleeps (:func:`arm`; :func:`clio_reach.sweeps.workers.run_task`
arms them, only where the task owns its process).  The budget is CPU time so that a busy
machine, which slows a task's wall clock and not its CPU time, cannot bring a healthy task to it.
Inside that, :func:`native_solve` bounds one native solve by its *CPU time* [s]: libfatrop 1.1.8
(as CasADi 3.7 ships it) has no time limit, and its search direction can cycle for ever
(``IpSearchDirImpl::compute_search_dir`` raises the regularisation in a ``while (!solved)`` loop
with no upper bound; measured: one chain step of configs/friction-study.toml at mu = 0.5, from
the tangent start at the target (0.754, 0.25, -9) m, spun at 100 % CPU for minutes in its fourth
iteration, where IPOPT solves it in 3 iterations and fatrop with other options in 11-13).  Such
a solve then ends the worker after ``limit_s`` seconds of CPU instead of the whole task budget,
and the sweep's client re-runs the task with IPOPT alone (:mod:`clio_reach.sweeps.dispatch`).

How: the task budget is the process's profiling interval timer, ``setitimer(ITIMER_PROF)``
(the user and system time of all its threads), whose SIGPROF ends the process by default, from
the kernel, so a solve that never returns to Python is ended too; the stall deadline is
faulthandler's timer (``dump_traceback_later(exit=True)``, which fires from its own C thread);
where SIGPROF has a handler (a sampling profiler), the task budget is that timer's wall time
instead, as it was before.  The solve limit is
the process's virtual (user CPU time) interval timer, ``setitimer(ITIMER_VIRTUAL)``, whose
SIGVTALRM ends the process by default -- two system calls a solve (~4 us with the context
manager, measured), where re-arming faulthandler's timer around it cost ~100 us, and CPU time,
so a busy machine cannot make a healthy solve reach it.  Where SIGVTALRM has a handler (a
sampling profiler), the solve limit is not used.
Outside an armed task (``clio-reach solve``, :func:`clio_reach.plan_jump`, a notebook, a test)
ending the process is not ours to do, so :func:`bounded` runs the solve in a child process
(``os.fork``: it shares the parent's built solvers, copy on write) under the same CPU limit, and
hands its numbers back through a pipe; a child that the limit ends (or that dies) gives None, and
the caller solves with IPOPT instead.  Measured (a fork and a 3000-value result back, the
process holding configs/paper.toml's planner, 58 MB): 33-50 ms a call on a machine at load 12 on
2 cores (mostly the wait for a CPU; not measured on a quiet one), where the CPU limit costs ~4 us;
only the fatrop solves of jumps planned outside a sweep pay it (a reachable jump's cold solve is
IPOPT's; an unreachable one's miss-distance solves from a guess are fatrop's, a few).
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import pickle
import signal
import threading

_armed = False        # a task budget is armed in this process
_cpu_limits = False   # and SIGVTALRM ends it (its default action), so solves get their limit
_devnull = None       # faulthandler writes its traceback here (kept open)
_hang_next = False    # fault injection (tests): the next native solve hangs
_shared = False       # this process plans in several threads at once (share_process)
_child_cpu = threading.local()   # .s: CPU time [s] of this thread's ended bounded() children


def share_process() -> None:
    """Mark this process as one that plans in several threads at once (a Dask worker with more
    than one thread): its CPU time is then not one solve's, so IPOPT's limit of the solvers built
    from now on is its wall clock (:meth:`clio_reach.jump.solver.JumpSolver._ipopt_options`)."""
    global _shared
    _shared = True


def shared_process() -> bool:
    return _shared


def children_cpu_s() -> float:
    """The CPU time [s] of the forked children that :func:`bounded` ran for this thread and that
    have ended (fatrop's solves outside a sweep's worker)."""
    return getattr(_child_cpu, "s", 0.0)


def _reap(pid: int) -> None:
    """Wait for the child ``pid`` and add its CPU time to this thread's :func:`children_cpu_s`."""
    _, _, ru = os.wait4(pid, 0)
    _child_cpu.s = children_cpu_s() + ru.ru_utime + ru.ru_stime


def arm(budget_s: float, stall_s: float | None = None) -> None:
    """End this process once it has used ``budget_s`` seconds of CPU time from now, or
    ``stall_s`` seconds of wall time from now (None: ``budget_s``), whatever it is doing then;
    from now on :func:`native_solve` limits apply.  Where SIGPROF has a handler, the CPU budget
    is not armed and the wall deadline is ``budget_s``."""
    global _armed, _cpu_limits, _devnull
    if _devnull is None:
        _devnull = open(os.devnull, "w")  # noqa: SIM115 - kept open for faulthandler
    cpu_budget = signal.getsignal(signal.SIGPROF) == signal.SIG_DFL
    wall_s = float(budget_s if stall_s is None or not cpu_budget else stall_s)
    faulthandler.dump_traceback_later(wall_s, exit=True, file=_devnull)
    if cpu_budget:
        signal.setitimer(signal.ITIMER_PROF, float(budget_s))
    _armed = True
    _cpu_limits = signal.getsignal(signal.SIGVTALRM) == signal.SIG_DFL


def cancel() -> None:
    """Disarm the task budget, its stall deadline and any solve limit within it."""
    global _armed, _hang_next
    _armed, _hang_next = False, False
    faulthandler.cancel_dump_traceback_later()
    signal.setitimer(signal.ITIMER_VIRTUAL, 0.0)
    if signal.getsignal(signal.SIGPROF) == signal.SIG_DFL:
        signal.setitimer(signal.ITIMER_PROF, 0.0)


def armed() -> bool:
    return _armed


def inject_hang() -> None:
    """Fault injection: the next :func:`native_solve` block (of this armed task, or of a
    :func:`bounded` child) spins for ever at full CPU, as libfatrop's loop does, so that its limit
    ends the process (:func:`cancel` clears it)."""
    global _hang_next
    _hang_next = True


@contextlib.contextmanager
def native_solve(limit_s: float):
    """Within an armed task, end the process when the block has used more than ``limit_s``
    seconds of CPU time (the task budget holds throughout)."""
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


def bounded(fn, limit_s: float):
    """``fn()`` with at most ``limit_s`` seconds of CPU time, in every process: within an armed
    task under :func:`native_solve` (past the limit the process ends), else in a forked child
    under the same limit (past it the child ends).  Returns ``fn()``'s value (it must pickle), or
    None when the child ended without one (its limit, a crash); an exception of ``fn`` is raised
    here.  Ctrl-C ends the child and raises KeyboardInterrupt."""
    global _hang_next
    if _armed:
        with native_solve(limit_s):
            return fn()
    hang, _hang_next = _hang_next, False
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: the solve under its CPU limit, its result down the pipe, no cleanup
        code = 1
        try:
            os.close(read_fd)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            signal.signal(signal.SIGVTALRM, signal.SIG_DFL)
            signal.setitimer(signal.ITIMER_VIRTUAL, float(limit_s))
            while hang:
                pass
            try:
                out = (True, fn())
            except Exception as exc:  # noqa: BLE001 - raised again in the parent
                out = (False, exc)
            data = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
            with os.fdopen(write_fd, "wb") as f:
                f.write(data)
            code = 0
        finally:
            os._exit(code)
    os.close(write_fd)
    try:
        with os.fdopen(read_fd, "rb") as f:
            data = f.read()
        _reap(pid)
    except BaseException:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
            _reap(pid)
        raise
    try:
        ok, value = pickle.loads(data)
    except Exception:  # noqa: BLE001 - no (or a torn) result: the child ended early
        return None
    if not ok:
        raise value
    return value
