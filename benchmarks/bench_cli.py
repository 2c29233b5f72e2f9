"""Command-line start-up benchmark (issue 32: `clio-reach solve` <= 0.8 s with an empty NLP
cache, <= 0.4 s with it filled; `--help` <= 0.3 s).

Times whole processes, as a user sees them: ``clio-reach --help`` and ``clio-reach solve`` of the
12 m jump (configs/experiments.toml, target (3, 3, -20) m), each run ``--repeats`` times; wall
and CPU time (user + sys of the child) per run, the median of each.  With ``--against DIR`` (a
git worktree of the baseline commit, e.g. 3e9ce64) the same commands of that checkout run
interleaved with this tree's in the same run, and the table gives the ratio.  Every process
gets ``$CLIO_REACH_CACHE``: an empty folder, a new one at every run (nothing compiled: the first
``solve`` on a fresh machine; the next run waits until the compiles it left have ended), and for
this tree also one that ``clio-reach compile --target`` filled before the timings (``solve``,
compiled NLP cached; its compile time is printed).

Then, for this tree only:
- where a fresh ``solve`` process spends its time, phase by phase (imports, config and NLP
  build, the first plan with IPOPT's derivative build, the same plan again, i.e. the solve and
  replay alone), medians over the repeats;
- ``python -X importtime``: the packages that cost most to import (cumulative, first level).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = "configs/experiments.toml"
TARGET = ("3", "3", "-20")
MAIN = "from clio_reach.cli import main; main()"

PHASES = r"""
import sys, time
t0 = time.perf_counter()
import numpy as np
import clio_reach.cli, clio_reach.config
from clio_reach.config import load_config, make_planner
t1 = time.perf_counter()
cfg = load_config(sys.argv[1])
planner = make_planner(cfg)
t2 = time.perf_counter()
target = np.array([float(v) for v in sys.argv[2:5]])
planner.plan(cfg.p0_m, target, 0.7)
t3 = time.perf_counter()
planner.plan(cfg.p0_m, target, 0.7)
t4 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3)
"""


def _run(argv, src: Path, cache: Path) -> tuple[float, float]:
    """(wall [s], CPU user + sys [s]) of one process of ``argv`` with the package of ``src``
    and the NLP cache ``cache``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=src, env=dict(os.environ, PYTHONPATH=str(src), CLIO_REACH_CACHE=str(cache)),
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _wait_compiles(cache: Path) -> None:
    """Wait until no detached compile holds a lock in ``cache`` (a first ``solve`` leaves its
    compiles running after it returns; the next run must not share the cores with them)."""
    import fcntl

    while True:
        busy = False
        for lock in cache.glob("*.lock"):
            with open(lock, "w") as f:
                try:
                    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    busy = True
        if not busy:
            return
        time.sleep(0.5)


SOLVE = [sys.executable, "-c", MAIN, "solve", "--config", CONFIG, "--target", *TARGET]
# command -> (argv, NLP cache: "empty" or "compiled", this tree only?)
COMMANDS = {
    "clio-reach --help": ([sys.executable, "-c", MAIN, "--help"], "empty", False),
    "clio-reach solve (12 m jump)": (SOLVE, "empty", False),
    "clio-reach solve (12 m jump), after clio-reach compile": (SOLVE, "compiled", True),
}
GOALS_S = {"clio-reach --help": 0.3, "clio-reach solve (12 m jump)": 0.8,   # issue 32's
           "clio-reach solve (12 m jump), after clio-reach compile": 0.4}


def bench_commands(trees: dict, repeats: int):
    import tempfile

    with tempfile.TemporaryDirectory(prefix="bench-cli-") as tmp:
        caches = {"empty": Path(tmp) / "empty", "compiled": Path(tmp) / "compiled"}
        caches["empty"].mkdir()
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", MAIN, "compile", "--config", CONFIG, "--target", *TARGET],
                       cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT), CLIO_REACH_CACHE=str(caches["compiled"])),
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        print(f"\n`clio-reach compile --config {CONFIG} --target {' '.join(TARGET)}` (this tree, once, "
              f"before the timings): {time.perf_counter() - t0:.1f} s wall")
        jobs = [(cmd, name) for cmd, (_, _, ours_only) in COMMANDS.items()
                for name in (list(trees)[:1] if ours_only else trees)]
        runs = {job: [] for job in jobs}
        for i in range(repeats):
            for cmd, name in jobs:   # interleaved: the same load for both trees
                argv, cache, _ = COMMANDS[cmd]
                folder = caches[cache]
                if cache == "empty":   # empty at every run (a first solve on a fresh machine)
                    folder = Path(tmp) / f"empty-{name}-{cmd[:14].replace(' ', '')}-{i}"
                    folder.mkdir()
                runs[(cmd, name)].append(_run(argv, trees[name], folder))
                _wait_compiles(folder)
    print(f"\n## Whole processes, median of {repeats} (interleaved)\n")
    print("| command | code | wall [s] | CPU [s] | goal (wall) |")
    print("|---|---|---|---|---|")
    for cmd, name in jobs:
        rs = runs[(cmd, name)]
        print(f"| {cmd} | {name} | {statistics.median(r[0] for r in rs):.3f} "
              f"| {statistics.median(r[1] for r in rs):.3f} | <= {GOALS_S[cmd]} s |")
    if len(trees) == 2:
        ours, base = list(trees)
        for cmd in [c for c in COMMANDS if not COMMANDS[c][2]]:
            w = statistics.median(r[0] for r in runs[(cmd, base)]) / statistics.median(r[0] for r in runs[(cmd, ours)])
            c = statistics.median(r[1] for r in runs[(cmd, base)]) / statistics.median(r[1] for r in runs[(cmd, ours)])
            print(f"\n{cmd}: {base} / {ours} = {w:.2f}x wall, {c:.2f}x CPU")


def bench_phases(repeats: int):
    rows = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, "-c", PHASES, CONFIG, *TARGET], cwd=ROOT, check=True,
                             env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True)
        rows.append([float(v) for v in out.stdout.split()[-4:]])
    med = [statistics.median(r[i] for r in rows) for i in range(4)]
    print(f"\n## A fresh `solve` process, phase by phase (this tree, median of {repeats}, wall)\n")
    print("| phase | [ms] |")
    print("|---|---|")
    names = ("imports (clio_reach.cli, clio_reach.config)", "config and NLP build (make_planner)",
             "first plan: IPOPT's derivatives, solve, replay", "the same plan again: solve and replay alone")
    for n, v in zip(names, med):
        print(f"| {n} | {1000 * v:.0f} |")
    print(f"| (first plan - second: the derivative build and first-call costs) | {1000 * (med[2] - med[3]):.0f} |")


def bench_importtime(top: int = 10):
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", MAIN, "solve", "--config", CONFIG,
                          "--target", *TARGET], cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                         capture_output=True, text=True)
    rows = []
    for line in out.stderr.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        _, cum, name = line.split("|")
        if cum.strip().isdigit() and name.startswith(" ") and not name.startswith("  "):
            rows.append((int(cum), name.strip()))   # first level: imported by the command itself
    print("\n## python -X importtime of `solve`: first-level imports, cumulative (this tree)\n")
    print("| module | [ms] |")
    print("|---|---|")
    for cum, name in sorted(rows, reverse=True)[:top]:
        print(f"| {name} | {cum / 1000:.0f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--against", type=Path, default=None,
                    help="a checkout of the baseline (e.g. git worktree add --detach /tmp/base3e9 3e9ce64)")
    args = ap.parse_args()
    trees = {"this tree": ROOT}
    if args.against is not None:
        trees[str(args.against)] = args.against.resolve()
    bench_commands(trees, args.repeats)
    import tempfile

    with tempfile.TemporaryDirectory(prefix="bench-cli-empty-") as empty:
        os.environ["CLIO_REACH_CACHE"] = empty   # the phases of an interpreted first solve
        bench_phases(args.repeats)
        bench_importtime()
        _wait_compiles(Path(empty))   # the compiles these first solves left write into it


if __name__ == "__main__":
    main()
