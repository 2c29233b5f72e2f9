"""The compile of a first run (issue 32): what a large sweep's client compiles before its workers
start, from an empty NLP cache, timed.

A sweep of more than COMPILE_FIRST_ROWS rows (configs/paper.toml: 2268) compiles its missing
fatrop libraries first (:func:`clio_reach.sweeps.runner.compile_nlps` with ``first=True``; IPOPT's
go to a detached process, not timed here).  Per round, in a fresh process and a fresh cache
folder: the wall time of that call, its CPU time (user + sys, this process and the compilers it
waited for), the libraries it built and their sizes; with ``--against DIR`` (a git worktree of
another commit, run with ``PYTHONPATH=DIR``), the same by that tree, interleaved ``--rounds``
times.  The load average before and after each round is printed: on a shared machine the CPU
time is the steadier figure.

    .venv/bin/python benchmarks/bench_compile.py [--config configs/paper.toml] [--jobs 2]
        [--rounds 3] [--against /work/wt/base-d8cab5f]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def one_round(config: str, jobs: int) -> dict:
    """compile_nlps of ``config``'s sweep as a large sweep's client runs it, in this process
    (its cache: ``$CLIO_REACH_CACHE``, empty)."""
    import resource
    import time

    from clio_reach.config import load_config
    from clio_reach.jump import compiled
    from clio_reach.sweeps import runner

    cfg = load_config(config)
    cache = compiled.cache_dir()
    started = []
    compiled.in_background = lambda job, keep_fd=None: started.append(job) or True   # IPOPT's: not timed
    runner.in_background = compiled.in_background
    before = [resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    t0 = time.perf_counter()
    n = runner.compile_nlps(cfg, jobs=jobs, first=True)
    wall = time.perf_counter() - t0
    after = [resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    cpu = [a.ru_utime + a.ru_stime - b.ru_utime - b.ru_stime for a, b in zip(after, before)]
    sizes = sorted((p.stat().st_size for p in cache.glob("*.so")), reverse=True)
    return {"wall_s": wall, "cpu_s": sum(cpu), "cc_cpu_s": cpu[1], "libraries": n, "sizes": sizes}


def _round_in(tree: Path | None, config: str, jobs: int) -> dict:
    env = dict(os.environ)
    env.pop("CLIO_REACH_NO_COMPILE", None)
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    with tempfile.TemporaryDirectory(prefix="bench-compile-") as cache:
        env["CLIO_REACH_CACHE"] = cache
        load = os.getloadavg()[0]
        run = subprocess.run([sys.executable, __file__, "--one", "--config", config, "--jobs", str(jobs)],
                             capture_output=True, text=True, env=env, cwd=tree or ROOT)
        if run.returncode != 0:
            raise SystemExit(run.stderr)
        result = json.loads(run.stdout.strip().splitlines()[-1])
        result["load"] = (load, os.getloadavg()[0])
        return result


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default="configs/paper.toml")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--against", type=Path, default=None, help="a worktree of another commit, timed too")
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one_round(args.config, args.jobs)))
        return
    trees = {"this tree": None, **({str(args.against): args.against.resolve()} if args.against else {})}
    print(f"{'tree':<32} {'wall [s]':>9} {'CPU [s]':>8} {'of it cc [s]':>12} {'libraries':>9}  sizes [MB]  load")
    for _ in range(args.rounds):
        for label, tree in trees.items():
            r = _round_in(tree, args.config, args.jobs)
            sizes = " ".join(f"{s / 1e6:.2f}" for s in r["sizes"])
            print(f"{label:<32} {r['wall_s']:>9.1f} {r['cpu_s']:>8.1f} {r['cc_cpu_s']:>12.1f} {r['libraries']:>9d}"
                  f"  {sizes}  {r['load'][0]:.1f} -> {r['load'][1]:.1f}", flush=True)


if __name__ == "__main__":
    main()
