"""The sweep's client: schedules warm-start chains and hole-filling rounds on workers, writes the store.

Only this process writes results (one atomic Parquet file of the chains finished within
``sweep.store_every_s`` seconds, and one per hole-filling round), so a killed sweep leaves
complete files only and ``--resume`` skips what is stored.  A chain's targets are handed to the
workers a few at a time (``CHAIN_TASK_TARGETS``), each task with the state the previous one left
(:class:`_ChainRun`); the holes of a hole-filling round are one task each (:func:`_fill_holes`).  How the tasks run
-- workers, time limits, crashes, Ctrl-C: :mod:`clio_reach.sweeps.dispatch` and
:mod:`clio_reach.sweeps.workers` (with the ``CLIO_REACH_FAULT`` fault-injection hook).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..status import EXCLUDED, NOT_REACHED, REACHABLE, excluded_fields, lost_fields
from ..jump.pipeline import CHAIN_MAX_ITER
from ..jump.warm_start import ChainState
from .chains import screening_nlp, worth_filling
from .grid_chains import default_jobs, grid_neighbours, grid_step, make_chains, sweep_axes
from .dispatch import FaultCounts, RowBuffer, Task, open_workers, plan_tasks
from .frontier import grid_rows
from .progress import SweepProgress
from .store import SweepStore, load_warm_starts, resolve_config_hash, target_key
from .workers import FAULT_ENV, _k3, _r, read_fault

logger = logging.getLogger(__name__)

__all__ = ["FAULT_ENV", "MuReport", "SweepReport", "format_report", "run_sweep"]


@dataclass(kw_only=True)
class MuReport(FaultCounts):
    """One mu of a sweep: its targets and verdicts, what was planned now, and (the fields of
    :class:`~clio_reach.sweeps.dispatch.FaultCounts`) what the faults cost."""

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
    targets_lost: int = 0       # targets stored without a result (error / time limit)


@dataclass
class SweepReport:
    out: str
    per_mu: list = field(default_factory=list)
    wall_time_s: float = 0.0
    jobs: int = 1
    refine: list = field(default_factory=list)  # per mu, clio_reach.sweeps.refine.RefineReport (--refine)


# --- chains ---------------------------------------------------------------------------------------------

# Targets of a chain per task.  A task costs the client and the worker ~1-2 ms of CPU beyond its
# planning (loky's queues, pickling, the futures; a fatrop chain step plans a target in ~6 ms),
# on the two cores the workers share with the client.  Measured on the default sweep (fatrop,
# compiled, 2 jobs, 3 interleaved rounds, medians): 1 target 11.5 s, 2: 10.1 s, 4: 9.8 s, 8: 9.2 s,
# the same rows; again (cached, 2 jobs, 3 interleaved rounds, means): 4: 8.97 s wall, 15.97 s CPU;
# 8: 8.37 s, 15.0 s; 16: 8.32 s, 15.0 s.  A task ends at a branch point anyway (most hold fewer),
# and a failed task is planned again one target at a time (see _ChainRun): 8 costs a fault
# ~8 targets' planning (~50 ms)
CHAIN_TASK_TARGETS = 8


@dataclass(eq=False)
class _ChainRun:
    """The client's record of one warm-start chain: its targets are handed to the workers a few at
    a time (a task of up to CHAIN_TASK_TARGETS consecutive targets, with the state the previous
    task left, ending at a target that branches start from); a task that fails (its time limit,
    its worker dying twice, an exception) costs no target by itself: its targets are planned again
    one per task from the same state (:meth:`one_at_a_time`), so that only the target that fails
    alone is lost.  Its rows go to the store together when the last one is planned (unless
    ``stored`` is False: a stored chain re-planned only for the state its branches start from).
    ``children[i]``: the branch chains that start from the state after target i."""
    targets: list
    seeds: list
    stored: bool = True
    children: dict = field(default_factory=dict)
    results: list = field(default_factory=list)  # [(row, solution or None)] in chain order
    state: object = None                         # the ChainState after results[-1]
    single_until: int = -1                       # targets up to this index: one per task

    def next_task(self) -> Task:
        """The chain's next CHAIN_TASK_TARGETS targets (one while within ``single_until``), up to
        the first that branches start from (they start from the state after it)."""
        i = len(self.results)
        j = i + 1 if i <= self.single_until else min(i + CHAIN_TASK_TARGETS, len(self.targets))
        j = next((k + 1 for k in range(i, j) if k in self.children), j)
        return Task("chain", self.targets[i:j], self.seeds[i:j], state=self.state, chain=self)

    def one_at_a_time(self, task: Task) -> Task:
        """The follow-up of the failed task ``task`` of several targets: the first of them alone,
        from the same state, and the others one per task after it."""
        self.single_until = len(self.results) + task.n - 1
        task.settles = False  # its targets' progress comes with the tasks that plan them
        return self.next_task()

    def advance(self, pairs, state, finish) -> list:
        """Record a task's results; the follow-up tasks: the chain's next targets, then the first
        targets of the branches starting after the last of them (or ``finish(self)`` after the
        chain's last target)."""
        self.results.extend(pairs)
        i = len(self.results) - 1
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


# a sweep with more rows to solve compiles its missing NLPs first: fatrop's libraries of the
# paper's robot took ~17 s on 2 cores (~10 s since their C is a file per function, the Hessian's
# ~9 s of it), and an interpreted fatrop row costs ~30 ms of wall more than a compiled one on 2
# jobs (the default sweep: ~70 s interpreted with the compile running beside it, 5.7 s compiled,
# 2268 rows; a two-rope row more): waiting paid from ~600 rows (now from ~350: not re-measured)
COMPILE_FIRST_ROWS = 500


def compile_nlps(cfg: Config, targets=None, p0_m=None, intervals=None, jobs: int = 1, first: bool = False,
                 defer: list | None = None) -> int:
    """``[ocp] compiled = true``: the client compiles the NLPs that the workers will solve (the
    fine and the screening transcription, each near the surfaces and far from them as the
    targets ask, :meth:`~clio_reach.jump.solver.JumpSolver.landing_needed`; default targets: those
    of the config's sweep chains); no worker compiles, so no target's time limit is spent
    compiling (:mod:`clio_reach.jump.compiled`; ~20 s per NLP, once: the cache serves every later
    run).  Where: in the foreground (``clio-reach compile``, :func:`~clio_reach.jump.compiled.foreground`,
    or ``first``: a large sweep, whose interpreted solves would cost more than waiting for the
    compiled ones) here, ``jobs`` compilers at a time, before the workers start (``first`` with
    fatrop: fatrop's libraries; IPOPT's, for its few cold solves, in the background, and with
    ``defer`` (a list) only once the caller runs the job appended to it: a sweep, when its workers
    are done, so that the compile takes no CPU from them, ~3 s of a first run's ~9 s sweep on 2
    cores); else in a detached process (:func:`~clio_reach.jump.compiled.in_background`), and the
    workers start at once, interpreted, and load each library as it appears (the same iterates
    either way).  Returns
    how many libraries it compiled here (not those another process was compiling meanwhile).
    ``p0_m`` [m]: the lift-off point (default the config's); ``intervals``: the transcriptions'
    N (default the fine and the screening one).

    Building the NLPs to find their libraries takes ~0.8 s, serial, before the workers start; so
    once every NLP of a sweep has its library, they are stamped with what decided them (the
    result hash, the targets, the package's code; :func:`~clio_reach.jump.compiled.stamped`), and a
    later run of the same sweep checks the stamp only."""
    if not cfg.ocp.compiles:
        return 0
    if targets is None:
        if cfg.sweep.grid is None and cfg.graph is not None:  # a jump graph's: the NLPs of its edges
            from .edge_config import graph_config

            cfg = dataclasses.replace(graph_config(cfg), ocp=cfg.ocp)
        targets = ([p for c in make_chains(cfg, *sweep_axes(cfg)[:3])[0] for p in c.targets]
                   if cfg.sweep.grid is not None else [])
    if not targets:
        return 0
    import hashlib

    from ..jump.compiled import (foreground, in_background, in_foreground, may_compile, parallel_builds,
                                 recording_libraries, stamp_libraries, stamped, usable_cache, working_compiler)
    from .provenance import package_source_hash

    p0_m = cfg.p0_m if p0_m is None else p0_m
    intervals = tuple(dict.fromkeys(intervals or (cfg.ocp.n_intervals, cfg.sweep.screen_intervals)))
    stamp = hashlib.sha256(f"{cfg.result_hash()}\0{package_source_hash()}\0{intervals}\0".encode()
                           + np.asarray(p0_m, float).tobytes()
                           + np.asarray(targets, float).tobytes()).hexdigest()
    if stamped(stamp):
        return 0
    def in_the_background(jobs: int = 1):   # a detached process compiles what is missing, stamps the sweep
        if usable_cache() is not None:
            in_background(lambda: compile_nlps(cfg, targets, p0_m, intervals, jobs=jobs))

    if not in_foreground() and not (first and may_compile() and working_compiler(notice=False) is not None):
        if may_compile() and working_compiler() is not None:   # the workers load each library as it appears
            in_the_background()
        return 0
    later = first and not in_foreground() and cfg.ocp.solver == "fatrop"
    with foreground(), parallel_builds(jobs) as built:   # generated here, built together
        _nlp_libraries(cfg, targets, p0_m, intervals, ipopt=not later)
    if later:   # IPOPT's derivatives (its few cold solves, 22 of 2491 in the default sweep)
        if defer is None:
            in_the_background()
        else:   # after the sweep: nothing else to share the cores with, so jobs compilers
            defer.append(lambda: in_the_background(jobs))
        return len(built)
    with foreground(), recording_libraries() as loaded:   # each one loaded (or, if one failed, built)
        expected = _nlp_libraries(cfg, targets, p0_m, intervals)
    if len(set(loaded)) == expected:  # each NLP has its library (none stayed interpreted)
        stamp_libraries(stamp, set(loaded))
    return len(built)


def _nlp_libraries(cfg: Config, targets, p0_m, intervals, ipopt: bool = True) -> int:
    """Ask for the library of every NLP that a sweep of ``targets`` from ``p0_m`` solves (each
    transcription of ``intervals``, near and far, IPOPT's derivatives -- unless not ``ipopt``
    -- and fatrop's functions): loaded from the cache, or compiled
    (:mod:`clio_reach.jump.compiled`'s rules).  Returns how many libraries the sweep uses."""
    import dataclasses

    from ..config import make_planner
    from ..jump.compiled import cached_derivatives, derivatives_library

    expected = 0
    for n in intervals:
        screening = n == cfg.sweep.screen_intervals and screening_nlp(cfg)   # as target_planners builds it
        planner = make_planner(dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, n_intervals=n)),
                               screening=screening)
        js = planner.solver
        p0 = planner.centre_of_mass(p0_m)
        frame = planner.frame(p0)
        variants = set()
        for q in targets:
            pf = planner.centre_of_mass(q)
            pvec = js.parameters(p0, pf, 0.0, frame.normal, frame.tangent, planner.thresholds(p0, pf), "hard")
            variants.add(not js.landing_needed(pvec))
            if len(variants) == 2:
                break
        for far in sorted(variants):
            nlp = (js.far_transcription() if far else js.tr).nlp
            expected += 1
            key = js.nlp_key(far)   # (it serialises the NLP: once, for the layout's file too)
            rare = js.ipopt_rare(far)
            if ipopt and not derivatives_library(nlp, key, rare).is_file():   # compiled, unless
                js.solver(False, far=far)                                      # another process is at it
            elif ipopt:
                cached_derivatives(nlp, key, rare)   # loaded: recorded for the stamp
            if cfg.ocp.solver == "fatrop" and js.layout(far) is not None:  # fatrop's NLP functions
                expected += 1
                js.fatrop_solver("warm", CHAIN_MAX_ITER, far)
    return expected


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
    fault = read_fault()  # a malformed value is bad input, before anything is written
    store = SweepStore(out, cfg.result_hash() if fresh else resolve_config_hash(out, cfg), cfg.source_text,
                       cfg.name, fresh=fresh)
    report = SweepReport(out=str(out), jobs=jobs)
    t_sweep = time.perf_counter()
    xs, ys, zs, mirror = sweep_axes(cfg)
    chains, excluded = make_chains(cfg, xs, ys, zs)
    steps = (grid_step(xs), grid_step(ys), grid_step(zs))
    done = store.done_keys()
    rows = sum(target_key(mu, *p) not in done for mu in cfg.sweep.mu for c in chains for p in c.targets)
    after_workers: list = []   # what compile_nlps leaves until the workers are done (IPOPT's compile)
    compile_nlps(cfg, [p for c in chains for p in c.targets], jobs=jobs, first=rows > COMPILE_FIRST_ROWS,
                 defer=after_workers)
    with open_workers(cfg, store, jobs, backend, scheduler, fault, progress) as workers:
        report.jobs = workers.slots()
        done = store.done_keys()
        log = SweepProgress.for_sweep(cfg, chains, done, report.jobs, progress)  # opening line, log lines
        solutions: dict = {}  # mu -> {key3: (w, lam_x, lam_g)} of reachable, non-mirrored rows
        for mu in cfg.sweep.mu:
            t_mu = time.perf_counter()
            rep = MuReport(mu=mu)
            _store_excluded(cfg, store, excluded, mirror, mu, done)
            # seeds from the nearest mu already done
            solutions[mu] = load_warm_starts(out, mu, store.config_hash)
            seeds = _mu_seeds(solutions, mu)
            if not seeds and not solutions[mu] and seed_dataset is not None:
                seeds = load_warm_starts(seed_dataset, mu)  # the nearest study value's plans
            pending = {i for i, c in enumerate(chains)
                       if any(target_key(mu, *p) not in done for p in c.targets)}
            roots, runs = _chain_runs(chains, pending, seeds)
            times = []
            # the finished chains' rows, stored together once the first is sweep.store_every_s
            # old (and when the mu's chains end, Ctrl-C included): one file, one Parquet write and
            # a few fsyncs for several chains, where an append costs ~15 ms of the client's CPU,
            # which the workers share, whatever its size.  A client killed outright (SIGKILL,
            # power loss) loses at most that much finished work.
            kept = RowBuffer(store, mirror, every=math.inf, max_age_s=cfg.sweep.store_every_s)

            def finish_chain(run, mu=mu, kept=kept):
                """All targets of a chain are planned: its rows to the store."""
                if not run.stored:
                    return
                for row, sol in run.results:
                    if sol is not None:
                        solutions[mu][_k3(row)] = sol
                kept.extend(row for row, _ in run.results)

            def on_done(task, result, rep=rep, times=times):
                pairs, state = result
                for row, _ in pairs:
                    times.append(row.get("solve_time_s") or 0.0)
                    rep.solved_now += 1
                    if (row.get("warm_start") or "").startswith(("chain", "mu_seed")):
                        rep.warm_started += 1
                log.advance(len(pairs), sum(row.get("status") == REACHABLE for row, _ in pairs))
                return task.chain.advance(pairs, state, finish_chain)

            def on_lost(task, status, reason, rep=rep, mu=mu):
                if task.n > 1:  # planned again one target per task: only the one that fails alone is lost
                    return [task.chain.one_at_a_time(task)]
                rep.targets_lost += task.n
                log.advance(task.n)
                p = task.payload[0]
                logger.warning("mu=%g: the target (%g, %g, %g) stored as %s: %s", mu, *p, status, reason)
                pairs = [(_lost_row(cfg, q, mu, status, reason), None) for q in task.payload]
                return task.chain.advance(pairs, (task.chain.state or ChainState()).after_lost(), finish_chain)

            plan_tasks(workers, [run.next_task() for run in roots], mu, on_done, on_lost, rep, desc=f"mu={mu:g}",
                       total=sum(len(r.targets) for r in runs),
                       postfix=lambda mu=mu: {"reachable": len(solutions[mu])}, rows=kept)
            # hole filling, Jacobi rounds (not again when nothing was planned since it finished)
            if rep.solved_now or not store.fill_done(mu):
                rep.holes_closed, rep.rounds = _fill_holes(cfg, store, mu, workers, solutions[mu],
                                                           steps, mirror, rep)
                store.mark_fill_done(mu)
            store.compact(mu)  # the chains' many small files of a finished mu: one
            df = grid_rows(store.results(columns=["status", "refine_level"], mu=mu))
            rep.reachable = int((df["status"] == REACHABLE).sum())
            rep.not_reached = int(df["status"].isin(NOT_REACHED).sum())
            rep.targets = len(df)
            if times:
                rep.median_solve_time_s = float(np.median(times))
            rep.wall_time_s = time.perf_counter() - t_mu
            report.per_mu.append(rep)
    report.wall_time_s = time.perf_counter() - t_sweep
    for job in after_workers:
        job()
    return report


def _store_excluded(cfg: Config, store, excluded, mirror: bool, mu, done: set) -> None:
    """One row for each excluded target (and its mirror image) not stored yet: never solved."""
    rows = [_excluded_row(cfg, q, mu, why, mirrored=q is not p)
            for p, why in excluded
            for q in ([p] + ([np.array([p[0], -p[1], p[2]])] if mirror and p[1] > 0 else []))
            if target_key(mu, *q) not in done]
    if rows:
        store.append(rows, on_existing="skip")


def _mu_seeds(solutions: dict, mu) -> dict:
    """The plans of the nearest other mu with plans (``solutions``: mu -> plans), or {}."""
    seed_mu = _nearest_done(mu, [m for m in solutions if m != mu and solutions[m]])
    return solutions.get(seed_mu, {}) if seed_mu is not None else {}


def is_hole(st) -> bool:
    """Whether a stored target of status ``st`` is a hole to fill: neither reachable nor excluded."""
    return st not in (REACHABLE, EXCLUDED)


def hole_neighbours(key, status, sols, steps, cfg, tried) -> list:
    """The grid neighbours of hole ``key`` it may be filled from: reachable (``status``), with a
    plan (``sols``), and the pair (``key``, neighbour) not in ``tried``."""
    return [n for n in grid_neighbours(key, steps, cfg)
            if n in sols and status.get(n) == REACHABLE and (key, n) not in tried]


def _fill_holes(cfg, store, mu, workers, sols, steps, mirror, rep, tried=None):
    """Hole-filling rounds at ``mu`` (see :mod:`clio_reach.sweeps.chains`); ``tried``: (hole,
    neighbour) pairs not to try (``sweep --grow`` passes the pairs an earlier fill tried).
    Returns (holes closed, rounds)."""
    df = store.results(columns=["status", "miss_distance_m", "mirrored", "refine_level"], mu=mu)
    df = grid_rows(df[~df["mirrored"].fillna(False).astype(bool)])  # not the frontier's refinement
    status = {(_r(r.x_m), _r(r.y_m), _r(r.z_m)): r.status for r in df.itertuples()}
    # screened out of reach by more than retry_miss_m: no neighbour's plan gets there either
    hopeless = {(_r(r.x_m), _r(r.y_m), _r(r.z_m)) for r in df.itertuples()
                if not worth_filling(r.status, r.miss_distance_m, cfg)
                and r.status not in (REACHABLE, EXCLUDED)}
    tried = set() if tried is None else set(tried)
    dropped: set = set()  # holes of tasks given up (a crash, an exception, the time limit)
    closed, rounds = 0, 0
    while True:
        holes = []
        for key in sorted(status):
            if not is_hole(status[key]) or key in dropped or key in hopeless:
                continue
            nbrs = [(f"fill:{n[0]:g},{n[1]:g},{n[2]:g}", sols[n])
                    for n in hole_neighbours(key, status, sols, steps, cfg, tried)]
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
        tasks = [Task("fill", [h]) for h in holes]
        # one atomic file per round, written when the round ends, Ctrl-C included
        rows, new = RowBuffer(store, mirror, every=math.inf, on_existing="replace"), {}

        def on_done(task, result):
            for row, sol in result:
                if row is not None:   # reachable, or a timeout (planned again on resume)
                    rows.add(row)
                if sol is not None:
                    new[_k3(row)] = sol

        def on_lost(task, status_, reason):
            # lost (a crash, the task's budget): stored as such, planned again on resume
            dropped.update(_k3(pf) for pf, _ in task.payload)
            for pf, _ in task.payload:
                rows.add(_lost_row(cfg, pf, mu, status_, reason))
            logger.warning("mu=%g: a hole-filling task of %d hole(s) was dropped (%s): %s", mu,
                           task.n, status_, reason)

        plan_tasks(workers, tasks, mu, on_done, on_lost, rep, desc=f"mu={mu:g} fill {rounds}", rows=rows)
        if not new:
            return closed, rounds
        for k, sol in new.items():
            sols[k] = sol
            status[k] = REACHABLE
        closed += len(new)


def _excluded_row(cfg: Config, p, mu, why, mirrored=False):
    from .chains import _base_row

    row = _base_row(cfg, cfg.p0_m, p, mu)
    row.update(excluded_fields(why), mirrored=bool(mirrored))
    return row


def _lost_row(cfg: Config, p, mu, status, reason):
    """The row of a target whose task was given up (status 'error') or stopped by its task's
    budget ('timeout'): :func:`clio_reach.status.lost_fields`."""
    from .chains import _base_row

    row = _base_row(cfg, cfg.p0_m, p, mu)
    row.update(lost_fields(status, reason))
    return row


def _nearest_done(mu, done_mus):
    if not done_mus:
        return None
    return min(done_mus, key=lambda m: (abs(m - mu), m))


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
