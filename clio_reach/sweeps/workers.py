"""The workers that plan a sweep's targets: the worker side of a task and the pools that run them.

Workers
-------
``loky`` (default): a pool of ``jobs`` worker processes (joblib's reusable loky executor, kept
between sweeps of one process like joblib keeps it).  ``dask``: the tasks go to a Dask cluster
with ``Client.submit`` -- the scheduler at ``scheduler`` (``tcp://host:8786``), or, without an
address, a local cluster of ``jobs`` single-threaded process workers on 127.0.0.1.  Each worker
process builds its planners once (:mod:`clio_reach.sweeps.chains`) and ends itself when its
client dies (:mod:`clio_reach.sweeps.parent_watch`).  A task runs under a budget of CPU time and
a wall-time deadline (:func:`run_task`); the client side of tasks, their time limits and crashes:
:mod:`clio_reach.sweeps.dispatch`.

Fault injection (tests)
-----------------------
The environment variable ``CLIO_REACH_FAULT`` (read by the client when the sweep starts and
handed to every task; :func:`run_task` applies it) injects faults:
``ACTION[@KIND]:X,Y,Z[;...]``.  When a worker starts a task holding the target (X, Y, Z)
(rounded to 1e-6): ``crash`` ends the process (``os._exit(70)``), ``segv`` sends it SIGSEGV,
``crash-once`` crashes only the first task holding the target (a marker file in the
run's marker folder; local workers only), ``hang`` sleeps for ever (until the worker's
wall-time deadline ends it), ``hang-once`` does so only in the first task holding the target (its
marker file holds the worker's pid: a test waits for it, then kills or stops that worker while it
holds the target), ``stall`` disarms the worker's deadlines first and sleeps for ever (left to
the client's watchdog), ``spin`` loops for ever at full CPU outside any solve (until the task's
CPU budget ends the worker), ``slow`` sleeps 1.5 times the task's CPU budget, then plans the
task (as on a machine that much slower: wall time passes, CPU time does not),
``hang-fatrop`` makes the task's first fatrop solve hang (as libfatrop's search
direction can, :mod:`clio_reach.jump.hard_limit`; ended by its solve limit), ``raise`` raises
RuntimeError, ``die-sending-once`` ends the first task holding the target as a worker killed
while it sends its result does (loky backend only): half a message in loky's result pipe, its
write lock held, then ``os._exit(70)``.  ``KIND``: ``chain`` (default), ``fill`` (hole-filling
tasks) or ``any``.
Example: ``CLIO_REACH_FAULT="segv@any:0.754,0.5,-14;hang:1.508,1,-18"``.

The marker folder of the ``-once`` actions is ``CLIO_REACH_FAULT_DIR`` when set (created if
needed and kept, so that a whole run, a study's sweeps and its grow rounds included, shares
it; a marker is named ``ACTION_X_Y_Z_KIND``, e.g. ``hang-once_2.262_0.5_-14_chain``), else a
temporary folder of each batch of workers (:func:`clio_reach.sweeps.dispatch.open_workers`),
removed when it ends.
"""

from __future__ import annotations

import asyncio
import concurrent.futures as cf
import contextlib
import logging
import math
import os
import signal
import sys
import threading
import time

from ..errors import InputError
from ..jump import hard_limit
from ..jump.compiled import NO_COMPILE_ENV
from .chains import _PLANNERS, fill_holes, run_chain
from ..keys import key_round as _r
from .parent_watch import worker_init

logger = logging.getLogger(__name__)

FAULT_ENV = "CLIO_REACH_FAULT"
FAULT_DIR_ENV = "CLIO_REACH_FAULT_DIR"
FAULT_ACTIONS = ("crash", "crash-once", "segv", "hang", "hang-once", "hang-fatrop", "spin", "slow", "stall",
                 "raise", "die-sending-once")
FAULT_KINDS = ("chain", "fill", "any")
STOP_JOIN_S = 5.0           # the longest wait for loky's manager thread after stopping its workers
DEAD_WORKER_GRACE_S = 10.0  # a worker dead this long that loky has not noticed: its manager is stuck
IDLE_WORKER_TIMEOUT_S = 300.0
SCHEDULER_TIMEOUT_S = 10.0


# --- worker side ----------------------------------------------------------------------------------


def _own_process() -> bool:
    """True when this task is the only one running in its process (loky, or a Dask worker with
    one thread), so that a hard deadline may end the process."""
    if threading.current_thread() is threading.main_thread():
        return True
    if "distributed" not in sys.modules:
        return False
    try:
        from distributed import get_worker

        w = get_worker()
        n = getattr(getattr(w, "state", None), "nthreads", None) or getattr(w, "nthreads", None)
        return n == 1
    except Exception:  # noqa: BLE001 - not in a Dask worker
        return False


def run_task(kind, cfg_text, cfg_name, mu, payload, seeds, budget_s=None, fault="", fault_dir="",
             state=None, ipopt_only=False, p0_m=None, stall_s=None):
    """Worker side of one task: ``run_chain(cfg_text, cfg_name, mu, payload, seeds, state)`` (kind
    "chain") or ``fill_holes(cfg_text, cfg_name, mu, payload)`` (kind "fill") of
    :mod:`clio_reach.sweeps.chains`, under a budget of ``budget_s`` seconds of CPU time and a
    stall deadline of ``stall_s`` seconds of wall time (the process ends at either, even in a
    native hang; :mod:`clio_reach.jump.hard_limit`, which also bounds each fatrop solve by
    ``ocp.max_cpu_time_s`` of CPU time) and with the fault-injection hook ``fault``.
    ``ipopt_only``: every solve with IPOPT, whatever ``[ocp] solver`` says (a re-run after the
    worker died); ``p0_m``: the lift-off point [m] (None: the config's)."""
    for planners in list(_PLANNERS.values()):   # libraries compiled in the background since the last task
        for planner in planners[1:]:
            planner.solver.load_new_libraries()
    armed = False
    if not _own_process():
        hard_limit.share_process()   # IPOPT's wall clock for the solvers it builds (not one solve's CPU)
    elif budget_s:
        hard_limit.arm(float(budget_s), None if stall_s is None else float(stall_s))
        armed = True
    try:
        if fault:
            _inject_fault(fault, kind, payload, fault_dir, budget_s)
        if kind == "chain":
            return run_chain(cfg_text, cfg_name, mu, payload, seeds, state, ipopt_only, p0_m)
        return fill_holes(cfg_text, cfg_name, mu, payload, ipopt_only, p0_m)
    finally:
        if armed:
            hard_limit.cancel()


def read_fault() -> str:
    """The ``CLIO_REACH_FAULT`` value of this process, checked (InputError when malformed): read
    before anything is written, so a malformed value is bad input."""
    fault = os.environ.get(FAULT_ENV, "")
    parse_faults(fault)
    return fault


def parse_faults(spec: str) -> list:
    """[(action, kind, (x, y, z))] of a ``CLIO_REACH_FAULT`` value (InputError when malformed)."""
    out = []
    for part in (p.strip() for p in (spec or "").split(";")):
        if not part:
            continue
        try:
            head, coords = part.split(":", 1)
            action, _, kind = head.strip().partition("@")
            kind = kind or "chain"
            xyz = tuple(_r(float(c)) for c in coords.split(","))
            ok = action in FAULT_ACTIONS and kind in FAULT_KINDS and len(xyz) == 3 \
                and all(math.isfinite(c) for c in xyz)
        except ValueError:
            ok = False
        if not ok:
            raise InputError(FAULT_ENV, part, f"ACTION[@KIND]:X,Y,Z[;...] with ACTION one of "
                             f"{', '.join(FAULT_ACTIONS)} and KIND one of {', '.join(FAULT_KINDS)}")
        out.append((action, kind, xyz))
    return out


def _task_targets(kind, payload):
    if kind == "chain":
        return {_k3(p) for p in payload}
    return {_k3(pf) for pf, _ in payload}


def _inject_fault(spec, kind, payload, fault_dir, budget_s=None):
    targets = _task_targets(kind, payload)
    for action, fkind, xyz in parse_faults(spec):
        if xyz not in targets or fkind not in (kind, "any"):
            continue
        if action in ("crash-once", "hang-once", "die-sending-once"):
            name = f"{action}_" + "_".join(f"{c:g}" for c in xyz) + f"_{kind}"
            try:
                fd = os.open(os.path.join(fault_dir, name), os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                continue
            os.write(fd, f"{os.getpid()}\n".encode())
            os.close(fd)
            if action == "crash-once":
                os._exit(70)
            if action == "die-sending-once":
                _die_sending()
            action = "hang"
        if action == "crash":
            os._exit(70)
        if action == "segv":
            os.kill(os.getpid(), signal.SIGSEGV)
            time.sleep(10.0)
            os._exit(71)  # pragma: no cover - SIGSEGV was handled
        if action == "hang-fatrop":
            if hard_limit.armed():
                hard_limit.inject_hang()
            continue
        if action == "spin":
            while True:
                pass
        if action == "slow":
            time.sleep(1.5 * float(budget_s or 0.0))
            continue
        if action in ("hang", "stall"):
            if action == "stall":
                hard_limit.cancel()
            while True:
                time.sleep(3600.0)
        if action == "raise":
            raise RuntimeError(f"injected fault at target {xyz}")


def _die_sending():
    """Fault injection: end this loky worker half-way through sending a result, as a SIGKILL
    that lands while a worker writes its result does: the result queue's write lock taken (it
    stays taken), the header of a 1 MB message and 1 kB of it written, then the process ends."""
    import struct

    frame = sys._getframe()
    while frame is not None and "result_queue" not in frame.f_locals:
        frame = frame.f_back
    if frame is None:  # not a loky worker
        os._exit(70)
    queue = frame.f_locals["result_queue"]
    if queue._wlock is not None:
        queue._wlock.acquire()
    os.write(queue._writer.fileno(), struct.pack("!i", 1 << 20) + b"\0" * 1024)
    os._exit(70)


# --- client side: worker pools ----------------------------------------------------------------------


def _worker_env(jobs: int) -> dict:
    """Thread limits of the native libraries in the workers (what joblib's loky backend sets)."""
    try:
        from joblib._parallel_backends import LokyBackend

        names = list(LokyBackend.MAX_NUM_THREADS_VARS)
    except Exception:  # noqa: BLE001 - private joblib API moved
        names = ["OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                 "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"]
    # one thread per worker whatever the number of jobs: the NLPs are too small to gain from
    # native threads, which only contend with the other workers (see clio_reach/__init__.py)
    env = {v: os.environ.get(v, "1") for v in names}
    # and no worker compiles (none of a target's time limit goes to it): the client has the NLPs
    # compiled by a detached process (runner.compile_nlps), whose libraries the workers load
    # between tasks as they appear (run_task)
    env[NO_COMPILE_ENV] = "1"
    return env


#: exit codes (128 + signal) of the stop signals the CLI's handler received (:func:`note_stop`)
_PENDING_STOP: list = []


class StopRequested(KeyboardInterrupt):
    """A stop signal whose first KeyboardInterrupt was lost; ``code``: 128 + the signal."""

    def __init__(self, code: int):
        super().__init__(code)
        self.code = code


def note_stop(code: int) -> None:
    """Record a stop signal (called by the CLI's signal handler, which then raises).  A signal
    handler's exception raised while the main thread runs a finalizer (loky's semaphore
    cleanup, at garbage collection) is printed as "Exception ignored" and lost: seen, a SIGTERM
    during a grow round let the sweep run to its end with exit 0.  The pools' ``wait``, which
    the client calls every few tenths of a second, raises it again (:func:`raise_pending_stop`)."""
    _PENDING_STOP.append(int(code))


def forget_stop() -> None:
    """Forget the recorded stop signals (the CLI, once its run has ended)."""
    _PENDING_STOP.clear()


def raise_pending_stop() -> None:
    """Raise :class:`StopRequested` when a stop signal was recorded (and forget it)."""
    if _PENDING_STOP:
        code = _PENDING_STOP[-1]
        _PENDING_STOP.clear()
        raise StopRequested(code)


_TRACKER_FILTER = "ignore:resource_tracker:UserWarning"


def _quiet_resource_tracker():
    """loky's resource tracker (a child that outlives the client by a moment) warns on stderr when
    it cleans up the semaphores of workers that were killed -- after a Ctrl-C, a time limit or a
    crash, all deliberate here -- and that warning would come after the CLI's last line.  Python
    hands ``sys.warnoptions`` to the children it spawns (``-W``), so the tracker started after
    this call ignores its own cleanup warnings; it still cleans up."""
    if _TRACKER_FILTER not in sys.warnoptions:
        sys.warnoptions.append(_TRACKER_FILTER)


def _end_result_read(results) -> None:
    """End the read of loky's manager thread from the result queue ``results`` of its executor
    (the workers dead): the client's own end of the pipe is closed, so the thread reads the end
    of the pipe, marks the executor broken and fails every task in flight."""
    with contextlib.suppress(OSError, AttributeError):
        results._writer.close()


def _reading_a_result(thread) -> bool:
    """Whether ``thread`` (loky's manager thread) is inside its read of a result message."""
    frame = sys._current_frames().get(thread.ident)
    names = set()
    while frame is not None:
        names.add(frame.f_code.co_name)
        frame = frame.f_back
    return "wait_result_broken_or_wakeup" in names and bool(names & {"recv", "recv_bytes", "_recv_bytes", "_recv"})


class _LokyPool:
    """``jobs`` loky workers: the process's reusable executor (every sweep of the process shares
    it), or with ``private`` an executor of this pool's own (several pools side by side, each
    with its own workers: a jump graph's nodes built at once, :mod:`clio_reach.sweeps.graph`),
    shut down by :meth:`close`.  :meth:`halt` makes every later :meth:`wait` raise
    :class:`StopRequested` (another thread's Ctrl-C)."""

    breaks_all = True  # one dead worker fails every task in flight
    depth = 2          # tasks in flight per worker: one running, one waiting in loky's FIFO queue

    def __init__(self, jobs: int, private: bool = False):
        self.jobs, self.private = jobs, private
        self._ex = None
        self._halted = False
        self._dead_since = None  # time.monotonic() when a dead worker of the executor was first seen
        self._env = _worker_env(jobs)  # once: it is read at every submit
        _quiet_resource_tracker()

    def slots(self) -> int:
        return self.jobs

    def submit(self, *args):
        from joblib.externals.loky import ProcessPoolExecutor, get_reusable_executor

        kwargs = dict(max_workers=self.jobs, timeout=IDLE_WORKER_TIMEOUT_S, initializer=worker_init,
                      initargs=(os.getpid(),), env=self._env)
        with _sigint_blocked():   # a submit may start workers (and loky's manager thread, which starts others)
            if not self.private:
                self._ex = get_reusable_executor(**kwargs)
            elif self._ex is None or _ended(self._ex):   # a new one after a crash or a stop, as loky's own
                self._ex = ProcessPoolExecutor(**kwargs)
            return self._ex.submit(run_task, *args)

    def halt(self) -> None:
        self._halted = True

    def close(self) -> None:
        """Shut a private executor's idle workers down (the reusable one stays for the process)."""
        ex, self._ex = self._ex, None
        if self.private and ex is not None:
            ex.shutdown(wait=True)

    def wait(self, futures, timeout):
        if self._halted:
            raise StopRequested(130)
        raise_pending_stop()
        done, _ = cf.wait(futures, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        raise_pending_stop()
        if not done and futures and self._stuck():
            self._unstick()
            done, _ = cf.wait(futures, timeout=STOP_JOIN_S, return_when=cf.FIRST_COMPLETED)
        return done

    def _stuck(self) -> bool:
        """Whether loky's manager thread is blocked for good: a worker of the executor has been
        dead for :data:`DEAD_WORKER_GRACE_S` (loky notices a death within milliseconds) and the
        thread waits for the rest of a result message.  A worker killed while it writes its
        result leaves half a message in the result pipe, which the thread reads for ever (and the
        other workers wait for ever for the pipe's write lock the dead one held): no task in flight
        would end, and the process would hang at exit, where loky joins that thread."""
        from multiprocessing.connection import wait as ready

        ex = self._ex
        procs, manager = getattr(ex, "_processes", None), getattr(ex, "_executor_manager_thread", None)
        if not isinstance(procs, dict) or manager is None or not manager.is_alive():
            self._dead_since = None
            return False
        try:
            dead = bool(ready([p.sentinel for p in list(procs.values())], timeout=0))
        except (OSError, ValueError, AttributeError):  # a process just closed, loky internals changed
            dead = False
        now = time.monotonic()
        if not dead:
            self._dead_since = None
            return False
        if self._dead_since is None:
            self._dead_since = now
        return now - self._dead_since >= DEAD_WORKER_GRACE_S and _reading_a_result(manager)

    def _unstick(self):
        """Unblock loky's manager thread (:meth:`_stuck`): the workers killed, the client's own
        end of the result pipe closed, the thread reads the end of the pipe, marks the executor
        broken and fails every task in flight (a crash, re-run as such by the caller)."""
        ex, self._dead_since = self._ex, None
        logger.warning("a worker process died while sending its result and the pool did not notice; "
                       "its workers are stopped and the tasks in flight re-run")
        for pid in list(ex._processes):
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        _end_result_read(ex._result_queue)
        ex._executor_manager_thread.join(timeout=STOP_JOIN_S)

    @staticmethod
    def is_crash(exc) -> bool:
        from joblib.externals.loky.process_executor import BrokenProcessPool, ShutdownExecutorError

        return isinstance(exc, (BrokenProcessPool, ShutdownExecutorError, cf.CancelledError))

    def stop(self, futures):
        """Stop the tasks in flight: loky cannot stop one, the pool's processes are killed.

        They are killed here (the executor then breaks and fails its futures) rather than with
        ``shutdown(kill_workers=True)``, which races with a task just submitted (loky's manager
        thread dies with a KeyError on stderr)."""
        ex, self._ex = self._ex, None
        if ex is None:
            return
        procs = getattr(ex, "_processes", None)
        if not isinstance(procs, dict):  # pragma: no cover - loky internals changed
            ex.shutdown(wait=False, kill_workers=True)
            return
        for pid in list(procs):
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        manager = getattr(ex, "_executor_manager_thread", None)
        results = getattr(ex, "_result_queue", None)  # shutdown() forgets it
        ex.shutdown(wait=False)
        # let loky's manager thread see the dead workers and end now (bounded), so that nothing
        # it might write comes after the sweep's own last line; a worker killed (or dead) while
        # it wrote its result leaves the thread waiting for the rest of the message for ever, and
        # the process would hang at exit, where loky joins it: that read is ended
        if manager is not None and manager is not threading.current_thread():
            manager.join(timeout=STOP_JOIN_S)
            if manager.is_alive() and _reading_a_result(manager):
                _end_result_read(results)
                manager.join(timeout=STOP_JOIN_S)


class _DaskPool:
    breaks_all = False
    depth = 1          # the scheduler places tasks on workers as it likes: one per slot

    def __init__(self, client):
        self.client = client
        self._slots, self._t = 1, -math.inf

    def slots(self) -> int:
        now = time.monotonic()
        if now - self._t > 5.0:  # workers may join or leave
            self._slots = max(1, sum(self.client.nthreads().values()))
            self._t = now
        return self._slots

    def submit(self, *args):
        return self.client.submit(run_task, *args, pure=False)

    @staticmethod
    def wait(futures, timeout):
        from distributed import wait

        raise_pending_stop()
        try:
            done, _ = wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        except (TimeoutError, asyncio.TimeoutError):
            return set()
        return done

    @staticmethod
    def is_crash(exc) -> bool:
        from distributed.scheduler import KilledWorker

        return isinstance(exc, (KilledWorker, cf.CancelledError, asyncio.CancelledError))

    def stop(self, futures):
        self.client.cancel(list(futures))


@contextlib.contextmanager
def _sigint_blocked():
    """SIGINT blocked in this thread for the block.  A process started here inherits the mask (so
    does a thread started here, and what it starts): a Ctrl-C of the process group that lands
    while a new worker is still importing, before :func:`worker_init` ignores SIGINT, stays
    pending in it and is then discarded, instead of ending it with a traceback on the terminal
    (loky's resource tracker is started so too).  This thread gets a Ctrl-C of the block once it
    ends.  The standard library's resource tracker is made to run first: loky's spawn asks for
    it, and its first start unblocks SIGINT in the calling thread whatever the mask was before
    (``multiprocessing.resource_tracker.ensure_running``, Python 3.11)."""
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _ended(ex) -> bool:
    """Whether loky's executor ``ex`` is broken (a worker died) or shut down."""
    flags = getattr(ex, "_flags", None)
    return flags is None or bool(flags.broken or flags.shutdown)


@contextlib.contextmanager
def _pool(backend: str, scheduler: str, jobs: int):
    if backend != "dask":
        yield _LokyPool(jobs)
        return
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--backend", "dask", "'loky', or install the Dask extra "
                         "(pip install 'clio-reach[dask]')") from None
    cluster = client = None
    try:
        try:
            if scheduler:
                client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
            else:
                # we retry crashed tasks ourselves (alone, see the module docstring)
                with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
                    cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address=None)
                client = Client(cluster)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError("--scheduler", scheduler or "(local cluster)",
                             "the address of a running Dask scheduler, e.g. tcp://host:8786",
                             f"{type(exc).__name__}: {exc}"[:200]) from None
        yield _DaskPool(client)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


@contextlib.contextmanager
def node_pools(backend: str, scheduler: str, jobs: int):
    """The pools of a jump graph's build (:mod:`clio_reach.sweeps.graph`): ``(wide, narrow)``,
    ``wide`` the ``jobs`` workers of :func:`_pool`, for a node built alone, and ``narrow`` (loky,
    ``jobs`` >= 2) ``jobs`` private pools of one worker each, one per node built at once; none
    with Dask or one job (the nodes are built one after the other)."""
    narrow = [_LokyPool(1, private=True) for _ in range(jobs)] if backend != "dask" and jobs > 1 else []
    try:
        with _pool(backend, scheduler, jobs) as wide:
            yield wide, narrow
    finally:
        for pool in narrow:
            pool.close()


# --- target keys -------------------------------------------------------------------------------------


def _k3(p):
    """The (x, y, z) key of a target [m] (a point or a row), rounded to 1e-6 like the store's."""
    if isinstance(p, dict):
        return (_r(p["x_m"]), _r(p["y_m"]), _r(p["z_m"]))
    return (_r(p[0]), _r(p[1]), _r(p[2]))
