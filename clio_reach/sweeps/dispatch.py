"""Handing planning tasks to the workers: the client loop of a sweep, a grow round and a refinement.

:func:`open_workers` opens what one run of the client holds (the worker pool, the dataset's
lock, the fault-injection hook); :func:`plan_tasks` runs a batch of tasks on it, with their
follow-ups, until each target is planned or given up.  Only the client writes the store
(:class:`RowBuffer`, or the callers' own atomic files), so a killed client leaves complete files
only and a resumed one skips what is stored.

Tasks
-----
A task (:class:`Task`) is the next few targets of a warm-start chain, handed over with the
:class:`~clio_reach.jump.warm_start.ChainState` the previous task left (so chains keep
warm-starting across processes and their rows do not depend on scheduling; a sweep's chains
have up to ``runner.CHAIN_TASK_TARGETS`` targets a task, a grow round's and a refinement's one),
or one hole of a hole-filling round with its neighbours' plans.  Numbers in, numbers out
(:func:`clio_reach.sweeps.workers.run_task` wraps :func:`clio_reach.sweeps.chains.run_chain` and
:func:`clio_reach.sweeps.chains.fill_holes`).  At most ``pool.depth`` tasks per worker slot are in
flight: with loky two, so that a worker takes its next task from loky's queue the moment it ends
one instead of waiting for the client to answer.  loky's workers take tasks in the order given,
so the ``slots`` oldest tasks in flight are the ones running: each task's clock starts when it
becomes one of them (:class:`_Inflight`), and the client knows which target a dying worker held
and how long it has been running.

Faults
------
* **A worker process dies** (killed, segfault in a native library, out of memory): the tasks it
  held fail (loky fails every task in flight, Dask only the one of that worker; Dask may itself
  retry a task on another worker first, ``distributed.scheduler.allowed-failures``).  A task that
  was still waiting in loky's queue (never started: no clock) is re-run as it was.  Of the tasks
  running at the death, the *suspects* are those that may have ended the worker
  (:func:`suspects`): all of them, except after a death by SIGVTALRM alone, fatrop's solve limit
  (a fatrop solve that used more than ``ocp.max_cpu_time_s`` of CPU time ends its worker,
  :mod:`clio_reach.jump.hard_limit`), which a task handed over less than ``ocp.max_cpu_time_s``
  / the number of CPUs ago cannot have reached.  The others are re-run as they were: their rows
  do not depend on which task they happened to run beside (a busy machine's timing).  A lone
  suspect is the cause: it is re-run alone (nothing else in flight, so a second death is
  attributed to it too), with IPOPT for every solve whatever ``[ocp] solver`` says, since
  fatrop's native loop is the one known to hang and IPOPT is the reference solver, so the re-run
  gives the target its verdict.  Several suspects are each re-run alone as they were, and the one
  that ends its worker alone is the cause.  A task that was the cause of ``MAX_INCIDENTS`` deaths
  is given up (``on_lost(task, "error", reason)``: a chain's target is stored as ``error`` with
  the reason and the chain goes on from the state before it; a hole
  keeps its row; a sweep's chain task of several targets plans them again one per task, so that
  only the target that fails alone is lost).  The run goes on.  A worker killed while it writes
  its result (half a message in loky's result pipe, its write lock held) is one that loky's
  manager thread never notices: it would wait for the rest of that message for ever, no task in
  flight would end and the process would hang at exit; the pool's ``wait`` sees the dead worker
  (:data:`~clio_reach.sweeps.workers.DEAD_WORKER_GRACE_S` later), unblocks that thread and
  the tasks in flight fail as in any crash (:meth:`~clio_reach.sweeps.workers._LokyPool.wait`).
* **A task raises** (a bug, not a crash): given up the same way, the reason is the exception.
* **Time limit**, per target: a task of n targets has ``budget = n * (sweep.target_time_limit_s +
  ocp.max_cpu_time_s + TARGET_ALLOWANCE_S) + TASK_MARGIN_S`` seconds of CPU time (:func:`budget`).
  ``plan_target`` stops between solves at its per-target deadline (CPU time too), but a solve
  hanging in native code never returns: the worker therefore ends itself when the task has used
  its budget of CPU time, or, for a hang that sleeps, when ``STALL_FACTOR`` times the budget has
  passed in wall time (:func:`stall_s`; :func:`~clio_reach.sweeps.workers.run_task`,
  :mod:`clio_reach.jump.hard_limit`), and the client stops a task still in flight
  ``WATCHDOG_GRACE_S`` after that (loky: kills the pool; Dask: cancels the future).  CPU time,
  so that a busy machine, which slows a task's wall clock, cannot bring a healthy task to its
  budget: only a wall time ``STALL_FACTOR`` times the budget can, a machine that many times
  slower than the budget's own margins.  A death by the budget's SIGPROF is blamed on a task
  as a fatrop solve's SIGVTALRM is (:func:`suspects`): where two running tasks could be the
  cause, each is re-run alone as it was, and the one that ends its worker again alone is it.
  A target stopped by either clock is lost as ``timeout`` with a reason starting "time limit"
  (a chain goes on; a resumed sweep retries it, as it retries ``error`` rows; a sweep's chain
  task of several targets is planned again one target per task first); the other tasks in
  flight are re-run.
* **Ctrl-C / SIGTERM** reach the client as KeyboardInterrupt (loky workers ignore SIGINT): the
  workers are stopped, the rows kept so far flushed, the lock released, what was stored stays;
  the CLI exits with 130.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import shutil
import signal
import tempfile
import time
from collections import deque
from dataclasses import dataclass

from ..config import Config
from ..status import TIMEOUT
from .grid_chains import mirrored_row
from .workers import FAULT_DIR_ENV, _pool, read_fault

logger = logging.getLogger(__name__)

TARGET_ALLOWANCE_S = 0.5    # per target, beyond the time limit and one solve (replay, bookkeeping)
TASK_MARGIN_S = 5.0         # per task (building the planners)
STALL_FACTOR = 3.0          # a task's wall-time deadline, in CPU budgets (a hang that sleeps)
WATCHDOG_GRACE_S = 10.0     # the client stops a task this long after its worker-side deadline
MAX_INCIDENTS = 2           # worker deaths a task may be in flight at before it is given up
POLL_S = 0.25               # the client's watchdog period


@dataclass
class FaultCounts:
    """What the faults of :func:`plan_tasks` cost (a sweep's per-mu report has these fields)."""

    worker_deaths: int = 0      # crash events seen (one loky crash may fail several tasks)
    tasks_rerun: int = 0        # tasks re-run after a crash or after being cut by another's stop
    timeouts: int = 0           # tasks stopped at their time budget
    given_up: int = 0           # tasks given up after MAX_INCIDENTS deaths or an exception
    fill_tasks: int = 0         # hole-filling tasks handed to a worker (a re-run counts again)


@dataclass(eq=False)
class Task:
    kind: str            # "chain" or "fill"
    payload: list        # chain: targets; fill: [(target, neighbours)]
    seeds: list | None = None
    incidents: int = 0   # worker deaths this task was the cause of (module docstring, Faults)
    state: object = None  # chain: the ChainState before payload[0]
    chain: object = None  # the caller's record this task is a step of (a chain, an edge)
    settles: bool = True  # its end advances the progress bar by n (False: a follow-up holds its targets)
    submitted_s: float | None = None  # time.monotonic() [s] when it was last handed to the pool

    @property
    def n(self) -> int:
        return len(self.payload)


def budget(cfg: Config, n: int) -> float:
    """The time budget [s of CPU time] of a task of ``n`` targets (module docstring, Faults)."""
    per = cfg.sweep.target_time_limit_s + cfg.ocp.max_cpu_time_s + TARGET_ALLOWANCE_S
    return n * per + TASK_MARGIN_S


def stall_s(cfg: Config, n: int) -> float:
    """The wall-time deadline [s] of a task of ``n`` targets: ``STALL_FACTOR`` budgets."""
    return STALL_FACTOR * budget(cfg, n)


def _time_limit_reason(cfg: Config, task: Task, stalled: bool = False) -> str:
    within = f"{budget(cfg, task.n):.3g} s of CPU time"
    if stalled:
        within = f"{stall_s(cfg, task.n):.3g} s of wall time ({STALL_FACTOR:g} times its budget of {within})"
    return (f"time limit: the worker did not finish this target within {within} "
            f"(sweep.target_time_limit_s = {cfg.sweep.target_time_limit_s:g} s + ocp.max_cpu_time_s = "
            f"{cfg.ocp.max_cpu_time_s:g} s + {TARGET_ALLOWANCE_S:g} s per target, + {TASK_MARGIN_S:g} s); "
            "it was stopped")


#: where loky's crash message lists the dead workers' exit codes, e.g. "{SIGVTALRM(-26)}"
_EXIT_CODES_RE = re.compile(r"exit codes of the workers are \{([^}]*)\}")


def _crash_detail(exc) -> str:
    m = _EXIT_CODES_RE.search(str(exc))
    return f"{type(exc).__name__}, exit codes {{{m.group(1)}}}" if m else type(exc).__name__


# --- the workers of one run, and the rows it keeps ---------------------------------------------------


@dataclass
class Workers:
    """What :func:`open_workers` holds for one run: the pool, the config the tasks plan, the
    fault-injection hook handed to every task, and whether to draw progress bars; ``p0_m``:
    the lift-off point [m] of every task (None: the config's; a jump graph plans from many
    lift-off points with one config, :mod:`clio_reach.sweeps.graph`)."""

    pool: object
    cfg: Config
    fault: str = ""
    fault_dir: str = ""
    progress: bool = True
    p0_m: tuple | None = None

    def slots(self) -> int:
        return self.pool.slots()

    def args(self, task: Task, mu: float) -> tuple:
        """The arguments of :func:`clio_reach.sweeps.workers.run_task` for ``task`` at ``mu``: a
        task re-run after a worker died in it plans with IPOPT alone (module docstring)."""
        cfg = self.cfg
        return (task.kind, cfg.source_text, cfg.name, mu, task.payload, task.seeds, budget(cfg, task.n),
                self.fault, self.fault_dir, task.state, task.incidents > 0, self.p0_m, stall_s(cfg, task.n))


@contextlib.contextmanager
def open_workers(cfg: Config, store, jobs: int, backend: str | None = None, scheduler: str | None = None,
                 fault: str | None = None, progress: bool = True):
    """The worker pool (``backend``, default ``cfg.sweep.backend``; ``scheduler``, default
    ``cfg.sweep.scheduler``; ``jobs`` workers) with ``store``'s lock held, as :class:`Workers`.
    ``fault``: the ``CLIO_REACH_FAULT`` value (default: read now,
    :func:`~clio_reach.sweeps.workers.read_fault`); the ``-once`` actions get a marker folder:
    ``CLIO_REACH_FAULT_DIR``, or a temporary one removed at the end."""
    fault = read_fault() if fault is None else fault
    with fault_folder(fault) as fault_dir, \
            _pool(backend or cfg.sweep.backend, cfg.sweep.scheduler if scheduler is None else scheduler,
                  jobs) as pool, store.lock():
        yield Workers(pool, cfg, fault, fault_dir, progress)


@contextlib.contextmanager
def fault_folder(fault: str):
    """The marker folder of the ``-once`` actions of the fault spec ``fault`` (``""`` without
    one): ``CLIO_REACH_FAULT_DIR`` (created if needed, kept), or a temporary folder removed at
    the end (:mod:`clio_reach.sweeps.workers`)."""
    fault_dir = os.environ.get(FAULT_DIR_ENV, "") if "-once" in fault else ""
    temporary = "-once" in fault and not fault_dir
    if temporary:
        fault_dir = tempfile.mkdtemp(prefix="clio-reach-fault-")
    elif fault_dir:
        os.makedirs(fault_dir, exist_ok=True)
    try:
        yield fault_dir
    finally:
        if temporary:
            shutil.rmtree(fault_dir, ignore_errors=True)


def with_mirror(row: dict, mirror: bool) -> list:
    """``[row]``, and its mirrored row on a mirrored sweep when it lies at Y > 0."""
    return [row, mirrored_row(row)] if mirror and row["y_m"] > 0 else [row]


class RowBuffer:
    """Rows kept for the store (each with its mirrored row on a mirrored sweep), appended with
    ``on_existing`` (default "skip") at least every ``every`` rows (``math.inf``: only at the
    end), once the oldest row kept is ``max_age_s`` seconds old (by ``clock``, [s]; checked when a
    row is added and at every turn of :func:`plan_tasks`), and when :func:`plan_tasks` ends (also
    on Ctrl-C or an error).  So a client killed outright (SIGKILL, power loss) loses the rows of
    the tasks in flight and at most ``max_age_s`` seconds' worth of kept rows; a resumed run plans
    them again."""

    def __init__(self, store, mirror: bool, every: float = 1, on_existing: str = "skip",
                 max_age_s: float = math.inf, clock=time.monotonic):
        self.store, self.mirror, self.every, self.on_existing = store, mirror, every, on_existing
        self.max_age_s, self.clock = max_age_s, clock
        self.rows: list = []
        self._since = None  # clock time of the oldest row kept

    def add(self, row: dict) -> None:
        self.extend([row])

    def extend(self, rows) -> None:
        """Keep ``rows`` (one flush check for all of them)."""
        if not self.rows:
            self._since = self.clock()
        for row in rows:
            self.rows += with_mirror(row, self.mirror)
        self.flush(force=False)

    def flush(self, force: bool = True) -> None:
        """Append the rows kept: always (``force``), or when there are ``every`` of them or the
        oldest is ``max_age_s`` old."""
        if self.rows and (force or len(self.rows) >= self.every
                          or self.clock() - self._since >= self.max_age_s):
            self.store.append(list(self.rows), on_existing=self.on_existing)
            self.rows.clear()


def progress_bar(progress: bool, total: int, desc: str):
    """A tqdm bar of ``total`` targets, or None (no progress asked for, or nothing to do)."""
    if not progress or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="target", leave=True, dynamic_ncols=True)


# --- the loop -------------------------------------------------------------------------------------------


class _Inflight(dict):
    """future -> [task, running since (time.monotonic(), None while it waits in the pool's queue),
    run alone?], in the order of submission: the ``slots`` oldest are the ones running (loky's
    workers take tasks first in, first out; a pool of depth 1 runs every task it holds)."""

    def __init__(self, slots: int):
        super().__init__()
        self.slots = slots

    def add(self, future, task, alone: bool) -> None:
        self[future] = [task, None, alone]
        self.clock()

    def clock(self) -> None:
        """Start the clock of the tasks that now run (after a task ended or was added)."""
        now = None
        for i, entry in enumerate(self.values()):
            if i >= self.slots:
                break
            if entry[1] is None:
                entry[1] = now = now or time.monotonic()


def plan_tasks(workers: Workers, tasks, mu: float, on_done, on_lost, faults=None, desc: str = "",
               total: int | None = None, postfix=None, rows: RowBuffer | None = None) -> None:
    """Run ``tasks`` at friction ``mu`` on ``workers`` (at most ``pool.depth`` per slot in flight)
    until each is done (``on_done(task, result)``) or given up (``on_lost(task, status,
    reason)``, status ``error`` or ``timeout``); see the module docstring for crashes and time
    limits.  Both callbacks may return follow-up tasks (the next target of a chain), which run
    before the tasks not started yet.

    ``faults``: the :class:`FaultCounts` (e.g. a sweep's per-mu report) to count what the
    faults cost in.  Progress: a bar named ``desc`` of ``total`` targets (default: those of ``tasks``),
    advanced by a task's targets when it ends unless a callback cleared ``task.settles``;
    ``postfix()``: the bar's postfix (a dict) after each step.  ``rows`` (a :class:`RowBuffer`):
    flushed when its rows are ``max_age_s`` old and at the end, whatever ends the batch; the
    workers in flight are stopped on any exception (Ctrl-C)."""
    faults = FaultCounts() if faults is None else faults
    cfg, pool = workers.cfg, workers.pool
    bar = progress_bar(workers.progress, sum(t.n for t in tasks) if total is None else total, desc)

    def follow(task, more):
        if bar and task.settles:
            bar.update(task.n)
            if postfix is not None:
                bar.set_postfix(**postfix())
        if more:
            queue.extendleft(reversed(more))

    def lost(task, status, reason):
        follow(task, on_lost(task, status, reason))

    queue = deque(tasks)
    solo: deque = deque()
    depth = getattr(pool, "depth", 1)
    inflight = _Inflight(pool.slots())

    def submit(task, alone):
        if task.kind == "fill":
            faults.fill_tasks += task.n
        task.submitted_s = time.monotonic()
        inflight.add(pool.submit(*workers.args(task, mu)), task, alone)

    def top_up():
        if not any(alone for _, _, alone in inflight.values()):
            inflight.slots = pool.slots()
            while queue and len(inflight) < inflight.slots * depth:
                submit(queue.popleft(), False)
            if not inflight and solo:
                submit(solo.popleft(), True)

    try:
        while queue or solo or inflight:
            top_up()
            done = pool.wait(list(inflight), POLL_S)
            finished, crashed, raised = [], [], []
            while done:
                # the tasks that ended first (a worker went on to the next task in the queue), then
                # those a dead worker failed, with the clock as it was: a task still waiting in the
                # pool's queue then has none (it never ran, so it did not end the worker)
                for f in sorted(done, key=lambda f: _failed(pool, f)) if pool.breaks_all else done:
                    task, t0, _ = inflight.pop(f)
                    try:
                        finished.append((task, f.result()))
                    except Exception as exc:  # noqa: BLE001 - sorted out below
                        if pool.is_crash(exc):
                            crashed.append((task, t0, exc))
                            continue
                        raised.append((task, f"{type(exc).__name__}: {exc}"[:300]))
                    inflight.clock()
                # a dead loky worker fails every task in flight: collect them all before judging
                done = pool.wait(list(inflight), 5.0) if crashed and pool.breaks_all and inflight else set()
            if not crashed:
                top_up()  # keep the workers busy while the client writes
            for task, result in finished:
                follow(task, on_done(task, result))
            for task, reason in raised:
                faults.given_up += 1
                lost(task, "error", reason)
            if crashed:
                _judge_crash(crashed, inflight, pool, queue, solo, cfg, lost, faults)
            if rows is not None:
                rows.flush(force=False)  # rows kept max_age_s long
            now = time.monotonic()
            over = [f for f, (t, t0, _) in inflight.items()
                    if t0 is not None and now - t0 > stall_s(cfg, t.n) + WATCHDOG_GRACE_S]
            if over:
                for f in over:
                    task = inflight.pop(f)[0]
                    faults.timeouts += 1
                    lost(task, TIMEOUT, _time_limit_reason(cfg, task, stalled=True))
                pool.stop(over)
                if pool.breaks_all:  # the other tasks in flight were stopped with it
                    for f, (task, _, alone) in list(inflight.items()):
                        faults.tasks_rerun += 1
                        (solo if alone else queue).appendleft(task)
                    inflight.clear()
                inflight.clock()
    except BaseException:
        if inflight:
            pool.stop(list(inflight))
        raise
    finally:
        if rows is not None:
            rows.flush()
        if bar:
            bar.close()


def _failed(pool, future) -> bool:
    """Whether the ended loky ``future`` was failed by a dead worker."""
    exc = future.exception()
    return exc is not None and pool.is_crash(exc)


def _exit_codes(exc) -> list:
    """The exit codes loky reports for the workers a crash ``exc`` ended ([] if it does not say)."""
    m = _EXIT_CODES_RE.search(str(exc))
    return [int(c) for c in re.findall(r"\((-?\d+)\)", m.group(1))] if m else []


def cpu_limit(codes, cfg: Config):
    """The CPU time [s] a task may use (a function of the task) before the limit whose signal
    ended the dead workers (their exit ``codes``): SIGVTALRM alone, a fatrop solve's
    ``ocp.max_cpu_time_s``; SIGPROF alone, the task's :func:`budget`; None after any other death
    (:mod:`clio_reach.jump.hard_limit`)."""
    if _died_of(codes, signal.SIGVTALRM):
        return lambda task: cfg.ocp.max_cpu_time_s
    if _died_of(codes, signal.SIGPROF):
        return lambda task: budget(cfg, task.n)
    return None


def _died_of(codes, sig) -> bool:
    """Whether every dead worker (its exit ``codes``, at least one) was ended by the signal ``sig``."""
    return bool(codes) and all(c == -sig for c in codes)


def suspects(running, limit, now: float) -> list:
    """Which of the tasks ``running`` at a worker death (each ``(task, ...)``, ``task.submitted_s``
    on ``now``'s clock [s]) may have ended the worker, given the CPU ``limit`` whose signal ended
    it (:func:`cpu_limit`; None: any other death): only those handed to the pool at least their
    limit / the number of CPUs seconds before ``now`` (a process uses at most one second of CPU
    per second and CPU, and a task cannot start before it is handed over: this holds on a
    machine of any speed); after any other death, or when none is that old, all of them."""
    if limit is None:
        return list(running)
    cpus = os.cpu_count() or 1
    old = [c for c in running if c[0].submitted_s is None or now - c[0].submitted_s >= limit(c[0]) / cpus]
    return old or list(running)


def _judge_crash(crashed, inflight, pool, queue, solo, cfg, on_lost, faults):
    """Sort out the tasks ``crashed`` (each ``(task, clock or None, exception or None)``) of one
    worker death: stopped at their budget, re-run as they were, re-run alone, or given up
    (module docstring, Faults)."""
    if pool.breaks_all and inflight:  # tasks that never reported back: stop and re-run them
        pool.stop(list(inflight))
        for f, (task, t0, _) in list(inflight.items()):
            crashed.append((task, t0, None))
        inflight.clear()
    faults.worker_deaths += 1
    now = time.monotonic()
    exc = next((c[2] for c in crashed if c[2] is not None), None)
    codes = _exit_codes(exc)
    running = [c for c in crashed if c[1] is not None]
    # a worker that ended itself at its wall-time deadline: the task past it is the cause
    stalled = [c for c in running if now - c[1] >= stall_s(cfg, c[0].n)]
    blamed = suspects(running, cpu_limit(codes, cfg), now) if not stalled else []
    # ... or at its task's CPU budget: the one task that may have used it; where the pool does
    # not say how its worker ended (Dask), a task that has run that long in wall time
    if _died_of(codes, signal.SIGPROF):
        spent = blamed if len(blamed) == 1 else []
    else:
        spent = [c for c in running if now - c[1] >= budget(cfg, c[0].n)] if not (codes or stalled) else []
    for task, t0, _ in crashed:
        timed = next((c for c in stalled + spent if task is c[0]), None)
        if timed is not None:
            faults.timeouts += 1
            on_lost(task, TIMEOUT, _time_limit_reason(cfg, task, stalled=bool(stalled)))
            continue
        if spent:   # the budget's death: every other task re-run as it was
            faults.tasks_rerun += 1
            queue.appendleft(task)
            continue
        cause = len(blamed) == 1 and task is blamed[0][0]
        if cause:
            task.incidents += 1
        if cause and task.incidents >= MAX_INCIDENTS:
            faults.given_up += 1
            on_lost(task, "error", f"worker process died {task.incidents} times while holding this "
                                   f"target ({_crash_detail(exc)}); given up")
            continue
        faults.tasks_rerun += 1
        if any(task is c[0] for c in blamed):
            solo.append(task)         # alone: with IPOPT if the cause, else as it was
        else:
            queue.appendleft(task)    # not the cause: as it was
    logger.warning("a worker process died (%s); %d task(s) in flight were affected",
                   _crash_detail(exc), len(crashed))
