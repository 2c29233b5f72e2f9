"""Where a cached sweep's (or jump graph's) time goes, per stage of the target pipeline.

The sweep's tasks run one at a time in a forked child of this process (a pool of one worker that
runs this process's instrumented code, :class:`InlinePool`), and each native call is timed (CPU
time, ``time.process_time``): every solve of
:meth:`clio_reach.jump.solver.JumpSolver.solve`, labelled by the pipeline step that asked for it
(:mod:`clio_reach.jump.pipeline`: quick start, screen, fine miss, hard start, hole filling), by
solver (fatrop's option set or IPOPT) and by outcome, and every replay
(:func:`clio_reach.jump.planner.replay_and_verify`).  What the table does not count is Python
(the pipeline, the store, the chains).  The reachable rows go to ``--keys`` (one ``mu x y z`` a
line, and for a graph the lift-off point first), to compare two trees' verdicts row for row.

Usage (cached NLP libraries, ``CLIO_REACH_CACHE`` set):
    python benchmarks/bench_stages.py --ropes            # the two-rope wall sweep (985 targets)
    python benchmarks/bench_stages.py --ropes --small    # a 143-target part of it
    python benchmarks/bench_stages.py --config configs/paper.toml
    python benchmarks/bench_stages.py --graph CONFIG     # a jump graph (benchmarks/graph-plane-one-rope.toml: ~200 s)
Another checkout's code (a baseline worktree): ``PYTHONPATH=DIR python benchmarks/bench_stages.py
...`` (this script's folder comes first on the path, then DIR, then the installed package), and
``diff`` the two ``--keys`` files.  The CPU times move with the machine's load (~2x at load 8 on
2 cores); the solves and iterations do not.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import re
import signal
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

STAGES = ("_quick_starts", "_screen", "_fine_stages", "_hard_starts", "_fill_from", "plan")


class WorkerDied(RuntimeError):
    """The forked worker of an :class:`InlinePool` ended without a result (its message names its
    exit code as loky's does, so the sweep's client judges it as a loky worker's death)."""


class InlinePool:
    """A worker pool of one: one forked child of this process runs the tasks, one at a time,
    as a sweep's worker does (under the task's hard limits: a fatrop solve past its CPU limit ends
    the child, not the benchmark, and the client re-runs its task with IPOPT), and hands back
    each task's result with the calls it timed (appended to ``records``).  Forked, the child runs
    this process's instrumented code; it keeps its planners from task to task, as a worker
    does, and serves every pool of the run (a graph opens one a node); a new one is forked after
    a death.  :meth:`shutdown` ends it, so that its CPU time is the children's."""

    breaks_all = False
    depth = 1
    conn = child = None   # the one child of the run, shared by its pools

    def __init__(self, records: list):
        self.records = records

    def slots(self) -> int:
        return 1

    def _start(self):
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        InlinePool.conn, theirs = ctx.Pipe()
        InlinePool.child = ctx.Process(target=self._serve, args=(theirs, self.records), daemon=True)
        InlinePool.child.start()
        theirs.close()

    @staticmethod
    def _serve(conn, records):
        from clio_reach.sweeps.workers import run_task

        InlinePool.conn.close()   # this process's copy of the other end
        while True:
            try:
                args = conn.recv()
            except EOFError:
                return
            if args is None:
                return
            del records[:]
            try:
                out = (True, run_task(*args))
            except Exception as exc:  # noqa: BLE001 - handed to the client as a worker's would be
                out = (False, exc)
            conn.send((*out, list(records)))

    def submit(self, *args):
        if self.child is None or not self.child.is_alive():
            self._start()
        f = cf.Future()
        try:
            self.conn.send(args)
            ok, value, calls = self.conn.recv()
        except (EOFError, OSError):
            self.child.join()
            code = self.child.exitcode
            name = signal.Signals(-code).name if code is not None and code < 0 else "EXIT"
            InlinePool.conn.close()
            InlinePool.child = None
            f.set_exception(WorkerDied(f"the worker died: the exit codes of the workers are {{{name}({code})}}"))
            return f
        self.records.extend(calls)
        (f.set_result if ok else f.set_exception)(value)
        return f

    @classmethod
    def shutdown(cls):
        if cls.child is not None:
            cls.conn.send(None)
            cls.conn.close()
            cls.child.join()
            cls.child = None

    @staticmethod
    def wait(futures, timeout):
        return {f for f in futures if f.done()}

    @staticmethod
    def is_crash(exc) -> bool:
        return isinstance(exc, WorkerDied)

    def stop(self, futures):
        pass


def _stage() -> str:
    f = sys._getframe(2)
    while f is not None:
        if f.f_code.co_name in STAGES:
            return f.f_code.co_name.strip("_")
        f = f.f_back
    return "other"


def instrument(records: list):
    """Wrap the solver's solve and the replay: each call appends (kind, key, cpu s, iterations)."""
    from clio_reach.jump import planner, solver

    solve0, replay0 = solver.JumpSolver.solve, planner.replay_and_verify

    def solve(self, pvec, mode, w0, lam_x0=None, lam_g0=None, max_iter=None, precise=False, **kw):
        warm = lam_x0 is not None and lam_g0 is not None
        far = not self.landing_needed(pvec)
        start = None if kw.get("ipopt") else self.fatrop_start(mode, warm, max_iter, far)
        t0 = time.process_time()
        s = solve0(self, pvec, mode, w0, lam_x0, lam_g0, max_iter, precise, **kw)
        dt = time.process_time() - t0
        name = f"fatrop:{start}" if start is not None else f"ipopt:{'warm' if warm else 'cold'}"
        if start == "guess" and not s.success:
            name = "fatrop:guess>ipopt"
        n = "fine" if self.tr.n_w > 200 else "screen"
        key = (_stage(), n, mode, name, f"cap {max_iter}" if max_iter else "", "ok" if s.success else "FAILED")
        import numpy as np

        dual = float(np.linalg.norm(np.asarray(lam_g0)[self.tr.g_terminal])) if lam_g0 is not None else None
        records.append(("solve", key, dt, max(s.iterations, 0), tuple(round(float(c), 4) for c in pvec[3:6]), dual))
        return s

    def replay(*a, **k):
        t0 = time.process_time()
        out = replay0(*a, **k)
        records.append(("replay", ("replay",), time.process_time() - t0, 0, None, None))
        return out

    solver.JumpSolver.solve = solve
    planner.replay_and_verify = replay


@contextlib.contextmanager
def inline_pool(records: list):
    """The sweep's and the graph's pool replaced by an :class:`InlinePool` (its calls timed into
    ``records``): in ``clio_reach.sweeps.workers`` (the graph takes it from there at each build)
    and in ``clio_reach.sweeps.dispatch``, which binds it at its import (so whatever was imported
    first)."""
    from clio_reach.sweeps import dispatch, workers

    olds = {m: m._pool for m in (workers, dispatch)}

    @contextlib.contextmanager
    def pool(backend, scheduler, jobs):
        yield InlinePool(records)

    for m in olds:
        m._pool = pool
    try:
        yield
    finally:
        InlinePool.shutdown()
        for m, old in olds.items():
            m._pool = old


def table(records: list, wall_s: float, cpu_s: float, targets: int) -> str:
    agg = defaultdict(lambda: [0, 0.0, 0])
    for kind, key, dt, it, *_ in records:
        a = agg[key]
        a[0] += 1
        a[1] += dt
        a[2] += it
    native = sum(a[1] for a in agg.values())
    solves = sum(a[0] for k, a in agg.items() if k != ("replay",))
    lines = [f"wall {wall_s:.2f} s, CPU {cpu_s:.2f} s, {targets} rows, {solves} solves "
             f"({solves / max(targets, 1):.2f} a row), native calls {native:.2f} s, the rest {cpu_s - native:.2f} s",
             "", "| stage | NLP | mode | solver | cap | outcome | calls | CPU [s] | ms a call | iterations a call |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for key, (n, t, it) in sorted(agg.items(), key=lambda kv: -kv[1][1]):
        cols = list(key) + [""] * (6 - len(key))
        lines.append(f"| {' | '.join(cols)} | {n} | {t:.2f} | {1000 * t / n:.1f} | {it / n:.1f} |")
    return "\n".join(lines)


def sweep_config(args):
    from clio_reach.config import load_config, load_config_text

    if args.ropes:
        from bench_sweep import ROPES_GRID

        text = (ROOT / "configs" / "one-vs-two-ropes.toml").read_text()
        grid = ROPES_GRID if not args.small else ("y_m = { start = 0.0, stop = 6.0, step = 1.0 }",
                                                 "z_m = { start = -12.0, stop = -2.0, step = 1.0 }")
        text = re.sub(r"^y_m = .*$", grid[0], text, count=1, flags=re.M)
        text = re.sub(r"^z_m = .*$", grid[1], text, count=1, flags=re.M)
        from clio_reach.sweeps.study import variant_configs

        cfgs = [c for _, c in variant_configs(load_config_text(text, "one-vs-two-ropes"))]
        return next(c for c in cfgs if len(c.robot.ropes) == args.ropes_value)
    return load_config(args.config)


def _cpu_s() -> float:
    """This process's CPU time [s] and its ended children's (the forked worker's)."""
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ru.ru_utime + ru.ru_stime


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default=str(ROOT / "configs" / "paper.toml"))
    ap.add_argument("--ropes", action="store_true", help="the two-rope wall sweep of bench_sweep.py --ropes")
    ap.add_argument("--ropes-value", type=int, default=2, help="--ropes: the ropes of the study (1 or 2)")
    ap.add_argument("--small", action="store_true", help="--ropes: the 1 m grid of one-vs-two-ropes.toml")
    ap.add_argument("--graph", default=None, help="a config with a [graph]: build its jump graph")
    ap.add_argument("--keys", default=None, help="write the reachable rows here")
    ap.add_argument("--dump", default=None, help="write every timed call (and the rows' verdicts) here, as JSON")
    a = ap.parse_args()
    from clio_reach.sweeps.store import load_results

    records: list = []
    instrument(records)
    with tempfile.TemporaryDirectory() as d, inline_pool(records):
        out = Path(d) / "out"
        t0, c0 = time.perf_counter(), _cpu_s()
        if a.graph:
            from clio_reach.config import load_config
            from clio_reach.sweeps.graph import build_graph

            rep = build_graph(load_config(a.graph), out, jobs=1)
            print(f"graph: {rep.planned} edges planned of {rep.pairs} pairs, {rep.solves} solves "
                  f"({rep.solves / max(rep.planned, 1):.2f} an edge), {rep.edges} verified")
        else:
            from clio_reach.sweeps.runner import run_sweep

            run_sweep(sweep_config(a), out, jobs=1, progress=False, echo=lambda *x, **k: None)
        InlinePool.shutdown()   # its CPU time is now the children's
        wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
        df = load_results(out)
        df = df[~df["mirrored"].astype(bool)] if "mirrored" in df else df
        reach = df[df["status"] == "reachable"]
        print(table(records, wall, cpu, len(df)))
        print(f"\nreachable: {len(reach)} of {len(df)} rows; verdicts: "
              + ", ".join(f"{k} {v}" for k, v in df["status"].value_counts().items()))
        if a.dump:
            import json

            Path(a.dump).write_text(json.dumps({"calls": records, "rows": [
                [float(r.x_m), float(r.y_m), float(r.z_m), str(r.status), str(r.warm_start), int(r.attempts or 0)]
                for r in df.itertuples()]}))
        if a.keys:
            cols = (["p0_x_m", "p0_y_m", "p0_z_m"] if a.graph else []) + ["mu", "x_m", "y_m", "z_m"]
            keys = sorted(" ".join(f"{float(getattr(r, c)):.6f}" for c in cols) for r in reach.itertuples())
            Path(a.keys).write_text("\n".join(keys) + "\n")


if __name__ == "__main__":
    main()
