"""The jump graph's nodes built at once (:func:`clio_reach.sweeps.graph.run_nodes`): a node starts
once the nodes it reads have ended, a node alone gets every worker, an error or a Ctrl-C stops
the others.  No test here waits on the clock: the builds meet at barriers whose timeout (60 s)
only ends a test that would otherwise hang."""

from __future__ import annotations

import threading

import pytest

from clio_reach.sweeps.graph import build_order, run_nodes, seed_nodes

MEET_S = 60.0


class _Pool:
    def __init__(self, name):
        self.name, self.halted = name, threading.Event()

    def halt(self):
        self.halted.set()


def _lattice(ny, nz):
    """A lattice's nodes in build order, each one's seed nodes as its deps (a plane graph's)."""
    keys = [(iy, iz) for iz in range(nz) for iy in range(ny)]
    order = build_order(keys)
    points = {k: (0.0, float(k[0]), float(k[1])) for k in keys}
    return order, {k: frozenset(seed_nodes(k, order[:i], points)) for i, k in enumerate(order)}


def test_a_node_starts_once_its_seed_nodes_have_ended_and_the_independent_ones_run_at_once():
    """On a 3 x 3 lattice built row by row each node reads its left and lower neighbours: the
    nodes of an anti-diagonal are independent.  The two of the second one meet at a barrier (so
    they ran at once, each on a narrow pool); every node started after its deps ended; the first
    node, alone, ran on the wide pool; ``finish`` saw every node once, in this thread."""
    order, deps = _lattice(3, 3)
    wide, narrow = _Pool("wide"), [_Pool("a"), _Pool("b")]
    ended, started, lock = set(), {}, threading.Lock()
    meet = threading.Barrier(2, timeout=MEET_S)
    main = threading.current_thread()

    def start(key):
        assert threading.current_thread() is main

        def build(pool):
            with lock:
                started[key] = (frozenset(ended), pool.name)
            if key in ((1, 0), (0, 1)):
                meet.wait()
            return key

        return build

    def finish(key, result):
        assert threading.current_thread() is main and result == key
        with lock:
            ended.add(key)

    run_nodes(order, deps, start, finish, wide, narrow)
    assert ended == set(order)
    for key in order:
        assert deps[key] <= started[key][0], key
    assert started[(0, 0)][1] == "wide"
    assert {started[(1, 0)][1], started[(0, 1)][1]} == {"a", "b"}


def test_without_narrow_pools_the_nodes_are_built_one_after_the_other_here():
    order, deps = _lattice(2, 2)
    seen = []
    main = threading.current_thread()

    def start(key):
        return lambda pool: (threading.current_thread() is main, pool.name, key)

    run_nodes(order, deps, start, lambda key, r: seen.append(r), _Pool("wide"), [])
    assert seen == [(True, "wide", k) for k in order]


def test_a_node_s_error_halts_the_nodes_running_beside_it_and_is_raised():
    """Node (1, 0) fails while (0, 1) runs: (0, 1)'s pool is halted (its waits raise, as a
    Ctrl-C's would), run_nodes waits for it to end and raises the error; nothing after them
    starts."""
    order, deps = _lattice(3, 3)
    narrow = [_Pool("a"), _Pool("b")]
    meet = threading.Barrier(2, timeout=MEET_S)
    ran = []

    def start(key):
        def build(pool):
            ran.append(key)
            if key == (1, 0):
                meet.wait()
                raise OSError("disk full")
            if key == (0, 1):
                meet.wait()
                assert pool.halted.wait(MEET_S)
                raise KeyboardInterrupt   # what a halted pool's wait raises (StopRequested)
            return key

        return build

    with pytest.raises(OSError, match="disk full"):
        run_nodes(order, deps, start, lambda key, r: None, _Pool("wide"), narrow)
    assert sorted(ran) == sorted([(0, 0), (1, 0), (0, 1)])


def test_ctrl_c_while_nodes_are_built_at_once_stops_cleanly_and_the_same_command_resumes(tmp_path):
    """Ctrl-C (SIGINT of the process group) while two nodes are built at once, one of them with
    a worker hung in a target (the ``hang-once`` fault on the first node's own point, which only
    the other nodes plan: so the first node has ended and two run at once): exit 130, the
    documented last line, no traceback, no lock left, the stored rows readable; the same command
    completes the graph (no ``timeout`` or ``error`` row), and once more plans nothing."""
    import os
    import signal
    import time

    import pandas as pd

    from clio_reach.sweeps.store import LOCK_FILE
    from clio_reach.sweeps.workers import FAULT_DIR_ENV

    from .test_faults import CLI, FAULT_ENV, start
    from .test_graph import TINY

    cfg = tmp_path / "g.toml"
    cfg.write_text(TINY)
    out, marks = tmp_path / "g", tmp_path / "marks"
    cmd = CLI + ["graph", "--config", str(cfg), "--out", str(out), "--jobs", "2", "--no-progress"]
    proc = start(cmd, env={FAULT_ENV: "hang-once@any:0.24,0,-10", FAULT_DIR_ENV: str(marks)})
    try:
        deadline = time.monotonic() + 180   # a bound a busy machine does not reach (no clock raced)
        while not (marks.is_dir() and any(m.read_text().endswith("\n") for m in marks.glob("hang-once_*"))):
            assert proc.poll() is None, proc.communicate()[1]
            assert time.monotonic() < deadline, "no worker held the target within 180 s"
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=180)
        assert proc.returncode == 130, err
        assert "Traceback" not in err
        last = err.strip().splitlines()[-1]
        assert last.startswith("clio-reach: interrupted") and "run the same command again to resume" in last
        assert not list(out.rglob(LOCK_FILE))
        assert len(pd.read_parquet(out)) > 0
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(30)
    import subprocess

    for planned in ("", " 0 edge(s) planned now"):
        again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert again.returncode == 0 and "Traceback" not in again.stderr, again.stderr
        assert planned in again.stdout.splitlines()[-1]
    df = pd.read_parquet(out)
    assert not df["status"].isin(["timeout", "error"]).any()
    assert not df.duplicated(["p0_y_m", "p0_z_m", "y_m", "z_m"]).any()
