"""The client loop (clio_reach.sweeps.dispatch.plan_tasks) on real loky workers: what a Ctrl-C
keeps, and the follow-up tasks of a callback."""

from __future__ import annotations

import numpy as np
import pytest

from clio_reach.config import load_config
from clio_reach.sweeps.dispatch import FaultCounts, RowBuffer, Task, open_workers, plan_tasks
from clio_reach.sweeps.store import SweepStore, load_results

from .test_faults import write_config  # the fault tests' small config (N = 12)


@pytest.fixture
def setup(tmp_path):
    cfg = load_config(write_config(tmp_path / "dispatch.toml", x="[0.754]", y="[0.0, 0.5, 1.0]", z="[-14.0]"))
    store = SweepStore(tmp_path / "out", cfg.result_hash(), cfg.source_text, cfg.name, fresh=True)
    targets = [np.array([0.754, y, -14.0]) for y in (0.0, 0.5, 1.0)]
    return cfg, store, targets


def _never_lost(task, status, reason):
    raise AssertionError(f"task lost: {status}: {reason}")


def test_an_interrupt_keeps_the_rows_planned_and_stores_none_of_the_task_in_flight(setup):
    """A KeyboardInterrupt in the client (here from a callback, as Ctrl-C would arrive) stops the
    workers, flushes the rows kept so far and re-raises; the task in flight then (one worker:
    the next task is submitted before the callback runs) leaves no row."""
    cfg, store, targets = setup
    seen = []
    with open_workers(cfg, store, 1, backend="loky", fault="", progress=False) as workers:
        rows = RowBuffer(store, mirror=False, every=1000)  # nothing written before the end

        def on_done(task, result):
            (row, _), = result[0]
            rows.add(row)
            seen.append((row["x_m"], row["y_m"], row["z_m"]))
            if len(seen) == 2:
                raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            plan_tasks(workers, [Task("chain", [p], [None]) for p in targets], 0.7, on_done, _never_lost,
                       rows=rows)
    got = load_results(store.root)
    assert sorted(zip(got["x_m"], got["y_m"], got["z_m"])) == sorted(seen)
    assert len(seen) == 2 and 1.0 not in set(got["y_m"])


def test_follow_up_tasks_run_and_every_task_counts_once(setup):
    """A callback's follow-ups run (a chain's next target, with the state the last one left);
    no fault, nothing counted; each target planned once."""
    cfg, store, targets = setup
    done, faults = [], FaultCounts()
    with open_workers(cfg, store, 2, backend="loky", fault="", progress=False) as workers:

        def on_done(task, result):
            pairs, state = result
            done.extend(row["y_m"] for row, _ in pairs)
            i = len(done)
            return [Task("chain", [targets[i]], [None], state=state)] if i < len(targets) else []

        plan_tasks(workers, [Task("chain", [targets[0]], [None])], 0.7, on_done, _never_lost, faults)
    assert done == [0.0, 0.5, 1.0]
    assert faults == FaultCounts()


def test_a_row_buffer_appends_once_its_oldest_row_is_max_age_old():
    """RowBuffer(max_age_s=2): rows added within 2 s of the first kept one (by the injected
    clock) go to the store together, in one append; a flush that is not forced waits for the age
    (plan_tasks asks at every turn), a forced one does not; ``every`` rows still flush at once."""
    appended, now = [], [100.0]

    class Store:
        def append(self, rows, on_existing):
            appended.append(([r["y_m"] for r in rows], on_existing))

    rows = RowBuffer(Store(), mirror=True, every=float("inf"), max_age_s=2.0, clock=lambda: now[0])
    rows.extend([{"y_m": 0.0}, {"y_m": 0.5}])  # the second is mirrored: 3 rows
    now[0] = 101.9
    rows.add({"y_m": 1.0})
    rows.flush(force=False)
    assert appended == []
    now[0] = 102.0
    rows.flush(force=False)
    assert appended == [([0.0, 0.5, -0.5, 1.0, -1.0], "skip")]
    now[0] = 150.0
    rows.add({"y_m": 0.0})  # the age counts from this row, the first kept now
    now[0] = 151.0
    rows.flush(force=False)
    assert len(appended) == 1
    rows.flush()
    assert appended[-1] == ([0.0], "skip")
    rows.flush()
    assert len(appended) == 2  # nothing kept: nothing appended
    few = RowBuffer(Store(), mirror=False, every=2, clock=lambda: now[0])
    few.add({"y_m": 3.0})
    assert len(appended) == 2
    few.add({"y_m": 4.0})
    assert appended[-1] == ([3.0, 4.0], "skip")


def test_plan_tasks_stores_the_kept_rows_once_they_are_old_without_waiting_for_the_next_row(setup):
    """plan_tasks checks the row buffer's age at every turn: rows that came of age (an injected
    clock jumps 10 s in the first task's callback) are appended before the next task's callback,
    not when the next row arrives.  One worker: one task ends per turn."""
    cfg, store, targets = setup
    now, seen, appended = [0.0], [], []

    class Recorder:
        def append(self, rows, on_existing):
            appended.append((len(seen), [r["y_m"] for r in rows]))

    with open_workers(cfg, store, 1, backend="loky", fault="", progress=False) as workers:
        rows = RowBuffer(Recorder(), mirror=False, every=float("inf"), max_age_s=2.0, clock=lambda: now[0])

        def on_done(task, result):
            (row, _), = result[0]
            seen.append(row["y_m"])
            rows.add(row)
            now[0] += 10.0  # this row is now 10 s old

        plan_tasks(workers, [Task("chain", [p], [None]) for p in targets], 0.7, on_done, _never_lost,
                   rows=rows)
    assert [n for n, _ in appended] == [1, 2, 3]  # each row stored in the turn it arrived
    assert [ys for _, ys in appended] == [[y] for y in seen]


def test_a_worker_has_its_next_task_waiting_and_its_clock_starts_when_it_runs(setup):
    """loky's pool has depth 2: each worker slot holds a second task in loky's queue, so that a
    worker starts it the moment it ends the first (one worker, three tasks: two in flight at
    once).  A waiting task's clock (time limit, crash attribution) starts only when it becomes
    one of the ``slots`` oldest in flight, i.e. when a worker can run it."""
    from clio_reach.sweeps.dispatch import _Inflight

    inflight = _Inflight(2)
    for name in "abc":
        inflight.add(name, Task("chain", [name]), False)
    assert [e[1] is not None for e in inflight.values()] == [True, True, False]
    inflight.pop("a")
    inflight.clock()
    assert [e[1] is not None for e in inflight.values()] == [True, True]

    cfg, store, targets = setup
    with open_workers(cfg, store, 1, backend="loky", fault="", progress=False) as workers:
        pool, outstanding, most = workers.pool, [0], [0]
        submit = pool.submit
        assert pool.depth == 2 and pool.slots() == 1

        def counting_submit(*args):
            future = submit(*args)
            outstanding[0] += 1
            most[0] = max(most[0], outstanding[0])
            future.add_done_callback(lambda _: outstanding.__setitem__(0, outstanding[0] - 1))
            return future

        pool.submit = counting_submit
        done = []
        plan_tasks(workers, [Task("chain", [p], [None]) for p in targets], 0.7,
                   lambda task, result: done.append(result[0][0][0]["y_m"]), _never_lost)
    assert sorted(done) == [0.0, 0.5, 1.0] and most[0] == 2


def test_a_task_waiting_in_the_queue_when_a_worker_dies_is_re_run_as_it_was(setup):
    """One worker, two tasks in flight: the first crashes (``crash-once``) while the second waits
    in loky's queue, and loky fails both.  Only the one that ran can have ended the worker: it is
    re-run alone with IPOPT; the waiting one is re-run as it was (with the config's solver), so
    its row does not depend on which task it happened to wait behind (a busy machine's timing)."""
    cfg, store, targets = setup
    submitted, faults = [], FaultCounts()
    with open_workers(cfg, store, 1, backend="loky", fault="crash-once:0.754,0,-14", progress=False) as workers:
        pool = workers.pool
        submit = pool.submit

        def spying_submit(*args):
            submitted.append((float(args[4][0][1]), bool(args[10])))   # (target's y, IPOPT alone?)
            return submit(*args)

        pool.submit = spying_submit
        done = []
        plan_tasks(workers, [Task("chain", [p], [None]) for p in targets], 0.7,
                   lambda task, result: done.append(result[0][0][0]["y_m"]), _never_lost, faults)
    assert sorted(done) == [0.0, 0.5, 1.0]
    assert faults.worker_deaths == 1 and faults.tasks_rerun == 2
    assert submitted[:2] == [(0.0, False), (0.5, False)]
    assert sorted(submitted[2:]) == [(0.0, True), (0.5, False), (1.0, False)]


def _fatrop_setup(tmp_path):
    """The fault tests' config with fatrop, its solve limit 3 s of CPU (a healthy solve of this
    config takes ~10 ms) and a target time limit of 30 s, and a fresh store."""
    path = write_config(tmp_path / "fatrop.toml", x="[0.754]", y="[0.0, 0.5, 1.0]", z="[-14.0, -18.0]",
                        extra="target_time_limit_s = 30.0")
    path.write_text(path.read_text().replace('solver = "ipopt"', 'solver = "fatrop"')
                    .replace("[ocp]\n", "[ocp]\nmax_cpu_time_s = 3.0\n"))
    cfg = load_config(path)
    return cfg, SweepStore(tmp_path / "out", cfg.result_hash(), cfg.source_text, cfg.name, fresh=True)


def _chain_tasks():
    """Three tasks of warm-started pairs of targets (the second target's solves are fatrop's)."""
    p = lambda y, z: np.array([0.754, y, z])  # noqa: E731
    return [Task("chain", [p(0.0, -14.0), p(0.5, -14.0)], [None, None]),
            Task("chain", [p(0.0, -18.0), p(0.5, -18.0)], [None, None]),
            Task("chain", [p(1.0, -14.0)], [None])]


def _plan_spied(cfg, store, fault, faults):
    """plan_tasks of :func:`_chain_tasks` on 2 loky workers with ``fault``: ({(y, z) of a target:
    its row}, [(the task's first (y, z), IPOPT alone?) of each submission])."""
    rows, submitted = {}, []
    with open_workers(cfg, store, 2, backend="loky", fault=fault, progress=False) as workers:
        submit = workers.pool.submit

        def spying_submit(*args):
            submitted.append(((float(args[4][0][1]), float(args[4][0][2])), bool(args[10])))
            return submit(*args)

        def on_done(task, result):
            for row, _ in result[0]:
                rows[(row["y_m"], row["z_m"])] = row

        workers.pool.submit = spying_submit
        plan_tasks(workers, _chain_tasks(), 0.7, on_done, _never_lost, faults)
    return rows, submitted


def test_a_task_running_beside_the_one_whose_fatrop_solve_ended_the_worker_is_re_run_as_it_was(tmp_path):
    """Two workers: the first task's first fatrop solve spins (``hang-fatrop``, as libfatrop's
    loop can) until its 3 s CPU limit ends the worker, while the second task sleeps beside it
    (``hang-once``) and loky fails both.  The second cannot be told apart by its age (it was
    handed over as early), so both are re-run alone as they were; the first ends its worker
    again, alone, and only it is then planned with IPOPT.  So the second task's rows, iteration
    counts included, are those of the run without the fault: they do not depend on which task
    the worker death happened beside (before, every task running at a death was re-run with
    IPOPT).

    No race with the wall clock: the spin reaches 3 s of CPU long before the 38.5 s budget
    (30 + 3 + 0.5 + 5 s) ends the sleeping worker, even on a machine 10 times slower; a healthy
    solve takes ~10 ms of CPU."""
    cfg, store = _fatrop_setup(tmp_path)
    clean, _ = _plan_spied(cfg, store, "", FaultCounts())
    faults = FaultCounts()
    got, submitted = _plan_spied(cfg, store, "hang-fatrop:0.754,0,-14;hang-once:0.754,0,-18", faults)
    assert faults.given_up == 0 and faults.timeouts == 0
    assert 1 <= faults.worker_deaths <= 2  # 2: the first task was a suspect beside the second
    assert sorted(got) == sorted(clean), (sorted(got), sorted(clean))
    assert {first for first, ipopt in submitted if ipopt} == {(0.0, -14.0)}
    for key in [(0.0, -18.0), (0.5, -18.0), (1.0, -14.0)]:
        for col in ("status", "iterations", "tf_s", "winch_energy_J"):
            assert got[key][col] == clean[key][col], (key, col)
    assert got[(0.5, -14.0)]["status"] == clean[(0.5, -14.0)]["status"]


def test_the_suspects_of_a_worker_death_by_a_cpu_limit_are_the_tasks_old_enough(setup):
    """After a death by SIGVTALRM alone (a fatrop solve's limit) or SIGPROF alone (a task's CPU
    budget), a task handed over less than that limit / the number of CPUs ago cannot have used
    the limit's CPU time: it is not a suspect; after any other death (or when no task is old
    enough) every running task is."""
    import os
    import signal

    from clio_reach.sweeps.dispatch import budget, cpu_limit, suspects

    cfg = setup[0]
    cpus = os.cpu_count() or 1
    old, young = Task("chain", [0]), Task("chain", [1])
    vt, prof = -signal.SIGVTALRM, -signal.SIGPROF
    assert cpu_limit([vt], cfg)(old) == cfg.ocp.max_cpu_time_s
    assert cpu_limit([prof, prof], cfg)(old) == budget(cfg, 1)
    for codes in ([vt, prof], [-signal.SIGSEGV], [vt, 70], []):
        assert cpu_limit(codes, cfg) is None
    limit = lambda task: 3.0 * cpus  # noqa: E731
    old.submitted_s, young.submitted_s = 100.0, 102.5
    running = [(old, 100.1, None), (young, 102.6, None)]
    assert [c[0] for c in suspects(running, limit, 104.0)] == [old]
    assert [c[0] for c in suspects(running, limit, 105.5)] == [old, young]
    assert [c[0] for c in suspects(running, None, 104.0)] == [old, young]
    assert [c[0] for c in suspects(running, limit, 102.0)] == [old, young]  # none old enough


def test_a_worker_that_gets_ctrl_c_while_it_starts_lives_on_and_prints_no_traceback(setup, capfd):
    """A Ctrl-C reaches the whole process group; one that lands while a worker is still starting
    (importing, before its initializer ignores SIGINT) ended it with a KeyboardInterrupt traceback
    on the terminal (seen in the graph's Ctrl-C test on a busy machine).  A pool starts its
    workers with SIGINT blocked: the signal sent to a worker the moment it exists stays pending
    and is discarded, the worker plans its task, and nothing is printed.  (Before, this failed
    whenever the signal landed before the worker's initializer, which is almost always.)"""
    import os
    import signal

    from clio_reach.sweeps.dispatch import Workers
    from clio_reach.sweeps.workers import _LokyPool

    cfg, _, targets = setup
    pool = _LokyPool(1, private=True)
    try:
        future = pool.submit(*Workers(pool, cfg).args(Task("chain", [targets[0]], [None]), 0.7))
        pids = list(pool._ex._processes)   # the worker just started (loky's table of its workers)
        assert pids
        for pid in pids:
            os.kill(pid, signal.SIGINT)
        (row, _), = future.result(timeout=300)[0]
        assert row["y_m"] == 0.0
    finally:
        pool.close()
    assert "KeyboardInterrupt" not in capfd.readouterr().err
