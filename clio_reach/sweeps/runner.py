"""The sweep's client: schedules chains and hole-filling rounds on workers, writes the store.

Only this process writes results (one atomic Parquet file per finished chain and per
hole-filling round), so a killed sweep leaves complete files only and ``--resume`` skips what
is stored.

Tasks
-----
A task is one target: the next target of a warm-start chain, handed over with the
:class:`~clio_reach.sweeps.chains.ChainState` the previous one left (so chains keep warm-starting
across processes and their rows do not depend on scheduling), or one hole of a hole-filling
round with its neighbours' plans.  Numbers in, numbers out (:func:`run_task` wraps
:func:`clio_reach.sweeps.chains.run_chain` and :func:`clio_reach.sweeps.chains.fill_holes`); each worker
process builds its planners once.  At most one task per worker slot is in flight, so the client
knows which target a dying worker held and how long it has been running.

Workers
-------
``loky`` (default): a pool of ``jobs`` worker processes (joblib's reusable loky executor, kept
between sweeps of one process like joblib keeps it).  ``dask``: the tasks go to a Dask cluster
with ``Client.submit`` -- the scheduler at ``scheduler`` (``tcp://host:8786``), or, without an
address, a local cluster of ``jobs`` single-threaded process workers on 127.0.0.1.

Faults
------
* **A worker process dies** (killed, segfault in a native library, out of memory): the tasks it
  held fail (loky fails every task in flight, Dask only the one of that worker; Dask may itself
  retry a task on another worker first, ``distributed.scheduler.allowed-failures``).  Each task
  in flight at the death is re-run alone (nothing else in flight, so a second death is
  attributed to the right target).  A task in flight at ``MAX_INCIDENTS`` deaths is given up:
  a chain's target is stored as ``error`` with the reason and the chain goes on from the state
  before it; a hole keeps its row.  The sweep goes on.
* **A task raises** (a bug, not a crash): a chain's target is stored as ``error`` with the
  exception; a hole keeps its row.
* **Time limit**, per target: a task has ``budget = sweep.target_time_limit_s +
  ocp.max_wall_time_s + TARGET_ALLOWANCE_S + TASK_MARGIN_S`` seconds.  ``plan_target`` stops
  between solves at its per-target deadline, but a solve hanging in native code never returns:
  the worker therefore arms a hard deadline at the budget (:mod:`faulthandler`'s watchdog
  thread, which runs without the GIL and ends the process), and the client stops a task still
  in flight ``WATCHDOG_GRACE_S`` later (loky: kills the pool; Dask: cancels the future).  A
  target stopped this way is stored as ``timeout`` with a reason starting "time limit" (its
  chain goes on; a resumed sweep retries it, as it retries ``error`` rows); the other tasks in
  flight are re-run.
* **Ctrl-C / SIGTERM** reach the client as KeyboardInterrupt (loky workers ignore SIGINT): the
  workers are stopped, the lock released, what was stored stays; the CLI exits with 130.

Fault injection (tests)
-----------------------
The environment variable ``CLIO_REACH_FAULT`` (read by the client when the sweep starts and
handed to every task; :func:`run_task` applies it) injects faults:
``ACTION[@KIND]:X,Y,Z[;...]``.  When a worker starts a task holding the target (X, Y, Z)
(rounded to 1e-6): ``crash`` ends the process (``os._exit(70)``), ``segv`` sends it SIGSEGV,
``crash-once`` crashes only the first task holding the target (a marker file in a temporary
folder of the client; local workers only), ``hang`` sleeps for ever (until the worker's hard
deadline ends it), ``stall`` disarms that deadline first and sleeps for ever (left to the
client's watchdog), ``raise`` raises RuntimeError.  ``KIND``: ``chain`` (default), ``fill`` (hole-filling tasks) or ``any``.
Example: ``CLIO_REACH_FAULT="segv@any:0.754,0.5,-14;hang:1.508,1,-18"``.
"""

from __future__ import annotations

import asyncio
import concurrent.futures as cf
import contextlib
import faulthandler
import logging
import math
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..errors import InputError
from ..status import EXCLUDED, NOT_REACHED, REACHABLE, TIMEOUT
from .frontier import grid_rows
from .store import SweepStore, load_results, load_warm_starts, target_key
from .chains import (ChainState, default_jobs, fill_holes, grid_neighbours, make_chains, mirrored_row,
                    run_chain, sweep_axes, worth_filling)

logger = logging.getLogger(__name__)

FAULT_ENV = "CLIO_REACH_FAULT"
FAULT_ACTIONS = ("crash", "crash-once", "segv", "hang", "stall", "raise")
FAULT_KINDS = ("chain", "fill", "any")
TARGET_ALLOWANCE_S = 0.5    # per target, beyond the time limit and one solve (replay, bookkeeping)
TASK_MARGIN_S = 5.0         # per task (building the planners)
WATCHDOG_GRACE_S = 10.0     # the client stops a task this long after its worker-side deadline
MAX_INCIDENTS = 2           # worker deaths a task may be in flight at before it is given up
POLL_S = 0.25               # the client's watchdog period
STOP_JOIN_S = 5.0           # the longest wait for loky's manager thread after stopping its workers
IDLE_WORKER_TIMEOUT_S = 300.0
SCHEDULER_TIMEOUT_S = 10.0


@dataclass
class MuReport:
    mu: float
    targets: int = 0
    solved_now: int = 0
    reachable: int = 0
    not_reached: int = 0        # admissible targets without a plan (clio_reach.status.NOT_REACHED)
    holes_closed: int = 0
    warm_started: int = 0
    median_solve_time_s: float = math.nan
    wall_time_s: float = 0.0
    rounds: int = 0
    worker_deaths: int = 0      # crash events seen (one loky crash may fail several tasks)
    tasks_rerun: int = 0        # tasks re-run after a crash or after being cut by another's stop
    timeouts: int = 0           # tasks stopped at their time budget
    given_up: int = 0           # tasks given up after MAX_INCIDENTS deaths or an exception
    targets_lost: int = 0       # targets stored without a result (error / time limit)


@dataclass
class SweepReport:
    out: str
    per_mu: list = field(default_factory=list)
    wall_time_s: float = 0.0
    jobs: int = 1
    refine: list = field(default_factory=list)  # per mu, clio_reach.sweeps.refine.RefineReport (--refine)


def _steps(values):
    v = np.unique(np.round(values, 6))
    d = np.diff(v)
    return float(d.min()) if d.size else 1.0


# --- worker side ----------------------------------------------------------------------------------

_DEVNULL = None


PARENT_POLL_S = 0.5  # how often a worker checks that its client is alive


def _worker_init(parent_pid: int | None = None):
    """loky worker initializer: Ctrl-C in a terminal reaches the whole process group; the
    workers ignore it and the client stops them.  A worker ends itself within about a second
    when the client dies, even of SIGKILL (:func:`exit_with_parent`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_with_parent(parent_pid)


def exit_with_parent(parent_pid: int | None = None, poll_s: float = PARENT_POLL_S) -> None:
    """End this process when the process ``parent_pid`` (default: the parent) dies.

    A daemon thread polls the pid every ``poll_s`` seconds (``os.getppid()`` changes when the
    parent dies and we are re-parented; ``kill(pid, 0)`` covers a pid handed over explicitly)
    and ends the process.  It runs whenever the worker waits, sleeps or is between solves; a
    solve hung in native code is ended by the task's hard deadline anyway.  Not
    ``prctl(PR_SET_PDEATHSIG)``: it fires when the *thread* that forked the worker ends, and
    loky may fork from its manager thread, whose end would then kill healthy workers.  A dead
    client writes no results, so nothing is lost.
    """
    ppid0 = os.getppid()
    parent_pid = parent_pid or ppid0

    def alive() -> bool:
        if os.getppid() != ppid0:
            return False
        try:
            os.kill(parent_pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:  # pragma: no cover - alive, another user's
            return True
        return True

    if not alive():  # died before we started watching
        os._exit(0)

    def watch():
        while alive():
            time.sleep(poll_s)
        os._exit(0)

    threading.Thread(target=watch, name="clio-reach-parent-watch", daemon=True).start()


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
             state=None):
    """Worker side of one task: ``run_chain(cfg_text, cfg_name, mu, payload, seeds, state)`` (kind
    "chain") or ``fill_holes(cfg_text, cfg_name, mu, payload)`` (kind "fill") of
    :mod:`clio_reach.sweeps.chains`, under a hard deadline of ``budget_s`` seconds (the process ends
    there, even in a native hang) and with the fault-injection hook ``fault``."""
    global _DEVNULL
    armed = False
    if budget_s and _own_process():
        if _DEVNULL is None:
            _DEVNULL = open(os.devnull, "w")  # noqa: SIM115 - kept open for faulthandler
        faulthandler.dump_traceback_later(float(budget_s), exit=True, file=_DEVNULL)
        armed = True
    try:
        if fault:
            _inject_fault(fault, kind, payload, fault_dir)
        if kind == "chain":
            return run_chain(cfg_text, cfg_name, mu, payload, seeds, state)
        return fill_holes(cfg_text, cfg_name, mu, payload)
    finally:
        if armed:
            faulthandler.cancel_dump_traceback_later()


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


def _inject_fault(spec, kind, payload, fault_dir):
    targets = _task_targets(kind, payload)
    for action, fkind, xyz in parse_faults(spec):
        if xyz not in targets or fkind not in (kind, "any"):
            continue
        if action == "crash-once":
            name = "crash-once_" + "_".join(f"{c:g}" for c in xyz) + f"_{kind}"
            try:
                os.close(os.open(os.path.join(fault_dir, name), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            except FileExistsError:
                continue
            os._exit(70)
        if action == "crash":
            os._exit(70)
        if action == "segv":
            os.kill(os.getpid(), signal.SIGSEGV)
            time.sleep(10.0)
            os._exit(71)  # pragma: no cover - SIGSEGV was handled
        if action in ("hang", "stall"):
            if action == "stall":
                faulthandler.cancel_dump_traceback_later()
            while True:
                time.sleep(3600.0)
        if action == "raise":
            raise RuntimeError(f"injected fault at target {xyz}")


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
    return {v: os.environ.get(v, "1") for v in names}


_TRACKER_FILTER = "ignore:resource_tracker:UserWarning"


def _quiet_resource_tracker():
    """loky's resource tracker (a child that outlives the client by a moment) warns on stderr when
    it cleans up the semaphores of workers that were killed -- after a Ctrl-C, a time limit or a
    crash, all deliberate here -- and that warning would come after the CLI's last line.  Python
    hands ``sys.warnoptions`` to the children it spawns (``-W``), so the tracker started after
    this call ignores its own cleanup warnings; it still cleans up."""
    if _TRACKER_FILTER not in sys.warnoptions:
        sys.warnoptions.append(_TRACKER_FILTER)


class _LokyPool:
    breaks_all = True  # one dead worker fails every task in flight

    def __init__(self, jobs: int):
        self.jobs = jobs
        self._ex = None
        _quiet_resource_tracker()

    def slots(self) -> int:
        return self.jobs

    def submit(self, *args):
        from joblib.externals.loky import get_reusable_executor

        self._ex = get_reusable_executor(max_workers=self.jobs, timeout=IDLE_WORKER_TIMEOUT_S,
                                         initializer=_worker_init, initargs=(os.getpid(),),
                                         env=_worker_env(self.jobs))
        return self._ex.submit(run_task, *args)

    @staticmethod
    def wait(futures, timeout):
        done, _ = cf.wait(futures, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return done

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
        ex.shutdown(wait=False)
        # let loky's manager thread see the dead workers and end now (bounded), so that nothing
        # it might write comes after the sweep's own last line
        if manager is not None and manager is not threading.current_thread():
            manager.join(timeout=STOP_JOIN_S)


class _DaskPool:
    breaks_all = False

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


# --- client side: running tasks robustly --------------------------------------------------------------


@dataclass(eq=False)
class _Task:
    kind: str            # "chain" or "fill"
    payload: list        # chain: targets; fill: [(target, neighbours)]
    seeds: list | None = None
    incidents: int = 0   # worker deaths this task was in flight at
    state: object = None  # chain: the ChainState before payload[0]
    chain: object = None  # chain: the client's _ChainRun this task is a step of

    @property
    def n(self) -> int:
        return len(self.payload)


def _budget(cfg: Config, n: int) -> float:
    per = cfg.sweep.target_time_limit_s + cfg.ocp.max_wall_time_s + TARGET_ALLOWANCE_S
    return n * per + TASK_MARGIN_S


def _time_limit_reason(cfg: Config, task: _Task) -> str:
    return (f"time limit: the worker did not finish this target within {_budget(cfg, task.n):.3g} s "
            f"(sweep.target_time_limit_s = {cfg.sweep.target_time_limit_s:g} s + ocp.max_wall_time_s = "
            f"{cfg.ocp.max_wall_time_s:g} s + {TARGET_ALLOWANCE_S:g} s per target, + {TASK_MARGIN_S:g} s); "
            "it was stopped")


def _crash_detail(exc) -> str:
    m = re.search(r"exit codes of the workers are (\{[^}]*\})", str(exc))
    return f"{type(exc).__name__}, exit codes {m.group(1)}" if m else type(exc).__name__


def _run_tasks(pool, tasks, cfg: Config, args_of, on_done, on_lost, rep: MuReport):
    """Run ``tasks`` on ``pool`` (at most one per worker slot in flight) until each is done
    (``on_done(task, result)``) or given up (``on_lost(task, status, reason)``); see the module
    docstring for crashes and time limits.  Both callbacks may return follow-up tasks (the next
    target of a chain), which run before the tasks not started yet."""

    def follow(more):
        if more:
            queue.extendleft(reversed(more))

    def lost(task, status, reason):
        follow(on_lost(task, status, reason))

    queue = deque(tasks)
    solo: deque = deque()
    inflight: dict = {}  # future -> (task, submitted at, run alone?)

    def submit(task, alone):
        inflight[pool.submit(*args_of(task))] = (task, time.monotonic(), alone)

    def top_up():
        if not any(alone for _, _, alone in inflight.values()):
            while queue and len(inflight) < pool.slots():
                submit(queue.popleft(), False)
            if not inflight and solo:
                submit(solo.popleft(), True)

    try:
        while queue or solo or inflight:
            top_up()
            done = pool.wait(list(inflight), POLL_S)
            finished, crashed, raised = [], [], []
            while done:
                for f in done:
                    task, t0, _ = inflight.pop(f)
                    try:
                        finished.append((task, f.result()))
                    except Exception as exc:  # noqa: BLE001 - sorted out below
                        if pool.is_crash(exc):
                            crashed.append((task, t0, exc))
                        else:
                            raised.append((task, f"{type(exc).__name__}: {exc}"[:300]))
                # a dead loky worker fails every task in flight: collect them all before judging
                done = pool.wait(list(inflight), 5.0) if crashed and pool.breaks_all and inflight else set()
            if not crashed:
                top_up()  # keep the workers busy while the client writes
            for task, result in finished:
                follow(on_done(task, result))
            for task, reason in raised:
                rep.given_up += 1
                lost(task, "error", reason)
            if crashed:
                _judge_crash(crashed, inflight, pool, queue, solo, cfg, lost, rep)
            now = time.monotonic()
            over = [f for f, (t, t0, _) in inflight.items()
                    if now - t0 > _budget(cfg, t.n) + WATCHDOG_GRACE_S]
            if over:
                for f in over:
                    task = inflight.pop(f)[0]
                    rep.timeouts += 1
                    lost(task, TIMEOUT, _time_limit_reason(cfg, task))
                pool.stop(over)
                if pool.breaks_all:  # the other tasks in flight were stopped with it
                    for f, (task, _, alone) in list(inflight.items()):
                        rep.tasks_rerun += 1
                        (solo if alone else queue).appendleft(task)
                    inflight.clear()
    except BaseException:
        if inflight:
            pool.stop(list(inflight))
        raise


def _judge_crash(crashed, inflight, pool, queue, solo, cfg, on_lost, rep):
    if pool.breaks_all and inflight:  # tasks that never reported back: stop and re-run them
        pool.stop(list(inflight))
        for f, (task, t0, _) in list(inflight.items()):
            crashed.append((task, t0, None))
        inflight.clear()
    rep.worker_deaths += 1
    now = time.monotonic()
    # a worker that ended itself at its hard deadline: the task past its budget is the cause
    timed = [c for c in crashed if now - c[1] >= _budget(cfg, c[0].n)]
    for task, _, exc in crashed:
        if timed:
            if any(task is c[0] for c in timed):
                rep.timeouts += 1
                on_lost(task, TIMEOUT, _time_limit_reason(cfg, task))
            else:
                rep.tasks_rerun += 1
                queue.appendleft(task)
            continue
        task.incidents += 1
        if task.incidents >= MAX_INCIDENTS:
            rep.given_up += 1
            on_lost(task, "error", f"worker process died {task.incidents} times while holding this "
                                   f"target ({_crash_detail(exc)}); given up")
        else:
            rep.tasks_rerun += 1
            solo.append(task)
    logger.warning("a worker process died (%s); %d task(s) in flight were affected",
                   _crash_detail(next((c[2] for c in crashed if c[2] is not None), None)), len(crashed))


@dataclass(eq=False)
class _ChainRun:
    """The client's record of one warm-start chain: its targets are handed to the workers one at
    a time (a task per target, with the state the previous target left), so a time limit or a
    crash costs one target; its rows are stored together when the last one is planned (unless
    ``stored`` is False: a stored chain re-planned only for the state its branches start from).
    ``children[i]``: the branch chains that start from the state after target i."""
    targets: list
    seeds: list
    stored: bool = True
    children: dict = field(default_factory=dict)
    results: list = field(default_factory=list)  # [(row, solution or None)] in chain order
    state: object = None                         # the ChainState after results[-1]

    def next_task(self) -> _Task:
        i = len(self.results)
        return _Task("chain", [self.targets[i]], [self.seeds[i]], state=self.state, chain=self)

    def advance(self, pairs, state, finish) -> list:
        """Record one target's result (tasks are one target each); the follow-up tasks: the
        chain's next target, then the first targets of the branches starting here (or
        ``finish(self)`` after the last target)."""
        (pair,) = pairs
        i = len(self.results)
        self.results.append(pair)
        self.state = state
        more = [self.next_task()] if len(self.results) < len(self.targets) else []
        for child in self.children.get(i, ()):
            child.state = state
            more.append(child.next_task())
        if len(self.results) == len(self.targets):
            finish(self)
        return more


def _chain_runs(chains, pending: set, seeds: dict) -> tuple[list, list]:
    """The runs of the ``pending`` chains (indices into ``chains``), wired to their branches; a
    stored chain that a pending branch starts from is re-planned (not stored) up to that branch's
    start.  Returns (the runs that start fresh, all runs)."""
    need = {i: len(chains[i]) for i in pending}
    for i in pending:
        c = chains[i]
        while c.parent is not None and need.get(c.parent, 0) < c.parent_index + 1:
            need[c.parent] = c.parent_index + 1
            c = chains[c.parent]
    runs = {i: _ChainRun(list(chains[i].targets[:n]), [seeds.get(_k3(p)) for p in chains[i].targets[:n]],
                         stored=i in pending) for i, n in sorted(need.items())}
    for i, run in runs.items():
        c = chains[i]
        if c.parent is not None:
            runs[c.parent].children.setdefault(c.parent_index, []).append(run)
    return [run for i, run in runs.items() if chains[i].parent is None], list(runs.values())


# --- the sweep ------------------------------------------------------------------------------------------


def run_sweep(cfg: Config, out, jobs: int = 0, fresh: bool = False, progress: bool = True,
              backend: str | None = None, scheduler: str | None = None, echo=print,
              max_targets: int | None = None, seed_dataset=None) -> SweepReport:
    """Run (or resume) the sweep a config describes into the dataset folder ``out``.

    ``seed_dataset``: another dataset folder (a study's nearest value done, :mod:`clio_reach.sweeps.study`)
    whose plans at the same mu seed a mu that has no plans here and no nearer mu done.

    Bad input before anything is allocated or written: more than ``max_targets`` rows
    (default :data:`clio_reach.config.MAX_TARGETS`), more workers than
    :func:`clio_reach.config.max_jobs`."""
    from ..config import MAX_TARGETS, check_jobs, check_sweep_size

    check_sweep_size(cfg, max_targets or MAX_TARGETS)
    jobs = check_jobs(default_jobs(jobs or cfg.sweep.jobs), "--jobs")
    backend = backend or cfg.sweep.backend
    scheduler = cfg.sweep.scheduler if scheduler is None else scheduler
    fault = os.environ.get(FAULT_ENV, "")
    parse_faults(fault)  # a malformed value is bad input, before anything is written
    store = SweepStore(out, cfg.result_hash(), cfg.source_text, cfg.name, fresh=fresh)
    report = SweepReport(out=str(out), jobs=jobs)
    t_sweep = time.perf_counter()
    xs, ys, zs, mirror = sweep_axes(cfg)
    chains, excluded = make_chains(cfg, xs, ys, zs)
    steps = (_steps(xs), _steps(ys), _steps(zs))
    text, name = cfg.source_text, cfg.name
    fault_dir = tempfile.mkdtemp(prefix="clio-reach-fault-") if "crash-once" in fault else ""
    try:
        with _pool(backend, scheduler, jobs) as pool, store.lock():
            report.jobs = pool.slots()

            def args_of(task):
                return (task.kind, text, name, mu, task.payload, task.seeds,
                        _budget(cfg, task.n), fault, fault_dir, task.state)

            done = store.done_keys()
            solutions: dict = {}  # mu -> {key3: (w, lam_x, lam_g)} of reachable, non-mirrored rows
            for mu in cfg.sweep.mu:
                t_mu = time.perf_counter()
                rep = MuReport(mu=mu)
                # excluded targets: one row each, never solved
                ex_rows = []
                for p, why in excluded:
                    for q in ([p] + ([np.array([p[0], -p[1], p[2]])] if mirror and p[1] > 0 else [])):
                        if target_key(mu, *q) not in done:
                            ex_rows.append(_excluded_row(cfg, q, mu, why, mirrored=q is not p))
                if ex_rows:
                    store.append(ex_rows, on_existing="skip")
                # seeds from the nearest mu already done
                solutions[mu] = load_warm_starts(out, mu, store.config_hash)
                seed_mu = _nearest_done(mu, [m for m in solutions if m != mu and solutions[m]])
                seeds = solutions.get(seed_mu, {}) if seed_mu is not None else {}
                if not seeds and not solutions[mu] and seed_dataset is not None:
                    seeds = load_warm_starts(seed_dataset, mu)  # the nearest study value's plans
                pending = {i for i, c in enumerate(chains)
                           if any(target_key(mu, *p) not in done for p in c.targets)}
                roots, runs = _chain_runs(chains, pending, seeds)
                tasks = [run.next_task() for run in roots]
                bar = _bar(progress, sum(len(r.targets) for r in runs), f"mu={mu:g}")
                times = []

                def finish_chain(run, mu=mu, bar=bar):
                    """All targets of a chain are planned: one atomic file of its rows."""
                    if not run.stored:
                        return
                    rows = []
                    for row, sol in run.results:
                        rows.append(row)
                        if sol is not None:
                            solutions[mu][_k3(row)] = sol
                        if mirror and row["y_m"] > 0:
                            rows.append(mirrored_row(row))
                    store.append(rows, on_existing="skip")
                    if bar:
                        bar.set_postfix(reachable=len(solutions[mu]))

                def on_done(task, result, rep=rep, bar=bar, times=times):
                    pairs, state = result
                    for row, _ in pairs:
                        times.append(row.get("solve_time_s") or 0.0)
                        rep.solved_now += 1
                        if (row.get("warm_start") or "").startswith(("chain", "mu_seed")):
                            rep.warm_started += 1
                    if bar:
                        bar.update(len(pairs))
                    return task.chain.advance(pairs, state, finish_chain)

                def on_lost(task, status, reason, rep=rep, mu=mu, bar=bar):
                    rep.targets_lost += task.n
                    p = task.payload[0]
                    logger.warning("mu=%g: the target (%g, %g, %g) stored as %s: %s", mu, *p, status, reason)
                    if bar:
                        bar.update(task.n)
                    pairs = [(_lost_row(cfg, q, mu, status, reason), None) for q in task.payload]
                    return task.chain.advance(pairs, (task.chain.state or ChainState()).after_lost(), finish_chain)

                try:
                    _run_tasks(pool, tasks, cfg, args_of, on_done, on_lost, rep)
                finally:
                    if bar:
                        bar.close()
                # hole filling, Jacobi rounds (not again when nothing was planned since it finished)
                if rep.solved_now or not store.fill_done(mu):
                    rep.holes_closed, rep.rounds = _fill_holes(cfg, store, out, mu, pool, solutions[mu],
                                                               steps, mirror, args_of, progress, rep)
                    store.mark_fill_done(mu)
                store.compact(mu)  # the chains' many small files of a finished mu: one
                df = grid_rows(load_results(out, columns=["status", "refine_level"], mu=mu))
                rep.reachable = int((df["status"] == REACHABLE).sum())
                rep.not_reached = int(df["status"].isin(NOT_REACHED).sum())
                rep.targets = len(df)
                if times:
                    rep.median_solve_time_s = float(np.median(times))
                rep.wall_time_s = time.perf_counter() - t_mu
                report.per_mu.append(rep)
    finally:
        if fault_dir:
            shutil.rmtree(fault_dir, ignore_errors=True)
    report.wall_time_s = time.perf_counter() - t_sweep
    return report


def _fill_holes(cfg, store, out, mu, pool, sols, steps, mirror, args_of, progress, rep):
    df = load_results(out, columns=["status", "miss_distance_m", "mirrored", "refine_level"], mu=mu)
    df = grid_rows(df[~df["mirrored"].fillna(False).astype(bool)])  # not the frontier's refinement
    status = {(_r(r.x_m), _r(r.y_m), _r(r.z_m)): r.status for r in df.itertuples()}
    # screened out of reach by more than retry_miss_m: no neighbour's plan gets there either
    hopeless = {(_r(r.x_m), _r(r.y_m), _r(r.z_m)) for r in df.itertuples()
                if not worth_filling(r.status, r.miss_distance_m, cfg)
                and r.status not in (REACHABLE, EXCLUDED)}
    tried: set = set()
    dropped: set = set()  # holes of tasks given up (a crash, an exception, the time limit)
    closed, rounds = 0, 0
    while True:
        holes = []
        for key in sorted(status):
            if status[key] in (REACHABLE, EXCLUDED) or key in dropped or key in hopeless:
                continue
            nbrs = [(f"fill:{n[0]:g},{n[1]:g},{n[2]:g}", sols[n]) for n in grid_neighbours(key, steps, cfg)
                    if n in sols and status.get(n) == REACHABLE and (key, n) not in tried]
            for n in grid_neighbours(key, steps, cfg):
                if n in sols:
                    tried.add((key, n))
            if nbrs:
                holes.append((np.array(key), nbrs))
        if not holes:
            return closed, rounds
        rounds += 1
        # holes are independent: one task per hole gives the same rows as any split, and a time
        # limit or a crash costs one hole
        tasks = [_Task("fill", [h]) for h in holes]
        rows, new = [], {}
        bar = _bar(progress, len(holes), f"mu={mu:g} fill {rounds}")

        def on_done(task, result, bar=bar):
            for row, sol in result:
                if row is not None:
                    rows.append(row)
                    new[_k3(row)] = sol
                    if mirror and row["y_m"] > 0:
                        rows.append(mirrored_row(row))
            if bar:
                bar.update(len(result))

        def on_lost(task, status_, reason, bar=bar):
            dropped.update(_k3(pf) for pf, _ in task.payload)
            logger.warning("mu=%g: a hole-filling task of %d hole(s) was dropped (%s): %s", mu,
                           task.n, status_, reason)
            if bar:
                bar.update(task.n)

        try:
            _run_tasks(pool, tasks, cfg, args_of, on_done, on_lost, rep)
        finally:
            if bar:
                bar.close()
        if not rows:
            return closed, rounds
        store.append(rows, on_existing="replace")  # one atomic file per round
        for k, sol in new.items():
            sols[k] = sol
            status[k] = REACHABLE
        closed += len(new)


def _excluded_row(cfg: Config, p, mu, why, mirrored=False):
    from .chains import _base_row

    row = _base_row(cfg, cfg.p0_m, p, mu)
    row.update(status=EXCLUDED, reason=why, mirrored=bool(mirrored), attempts=0, iterations=0,
               solve_time_s=0.0)
    return row


def _lost_row(cfg: Config, p, mu, status, reason):
    """The row of a target whose task was given up (status 'error') or stopped at its time
    limit ('timeout'): no plan, the reason says what happened."""
    from .chains import _base_row

    row = _base_row(cfg, cfg.p0_m, p, mu)
    row.update(status=status, reason=reason, solver_status="not solved", miss_distance_m=math.nan)
    return row


def _r(v):
    return round(float(v), 6) + 0.0


def _k3(p):
    if isinstance(p, dict):
        return (_r(p["x_m"]), _r(p["y_m"]), _r(p["z_m"]))
    return (_r(p[0]), _r(p[1]), _r(p[2]))


def _nearest_done(mu, done_mus):
    if not done_mus:
        return None
    return min(done_mus, key=lambda m: (abs(m - mu), m))


def _bar(progress, total, desc):
    if not progress or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="target", leave=True, dynamic_ncols=True)


def format_report(report: SweepReport) -> str:
    lines = [f"{'mu':>5} {'targets':>8} {'reachable':>10} {'not reached':>11} {'solved now':>10} "
             f"{'warm %':>7} {'holes closed':>12} {'median solve [s]':>16} {'wall [s]':>9}"]
    notes = []
    for r in report.per_mu:
        # nothing planned now (a finished sweep resumed): no share or median to show
        warm = f"{100.0 * r.warm_started / r.solved_now:.1f}" if r.solved_now else "–"
        med = f"{r.median_solve_time_s:.4f}" if math.isfinite(r.median_solve_time_s) else "–"
        lines.append(f"{r.mu:>5g} {r.targets:>8d} {r.reachable:>10d} {r.not_reached:>11d} {r.solved_now:>10d} "
                     f"{warm:>7} {r.holes_closed:>12d} {med:>16} {r.wall_time_s:>9.1f}")
        if r.worker_deaths or r.timeouts or r.given_up:
            notes.append(f"mu={r.mu:g}: {r.worker_deaths} worker death(s), {r.tasks_rerun} task(s) re-run, "
                         f"{r.timeouts} task(s) stopped at the time limit, {r.given_up} given up; "
                         f"{r.targets_lost} target(s) stored without a plan (see their reason)")
    lines += notes
    lines.append(f"total wall time {report.wall_time_s:.1f} s with {report.jobs} job(s); results in {report.out}")
    return "\n".join(lines)
