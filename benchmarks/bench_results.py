"""Results-as-data benchmark (issue 14): a friction-study-sized dataset (8 mu x 4428 rows, as
configs/friction-study.toml stores them) made of synthetic rows -- no solving -- written as the
sweep writes it (one part file per 40 rows, then compacted), and read back, in one run:

* ``load_results(path)`` (every column, the plans' ``fr_N`` lists included: the baseline, what
  ``clio-reach summary`` read before it asked for its columns) against
  ``load_results(path, columns=summary.NEEDED_COLUMNS)`` + :func:`clio_reach.sweeps.summary.summarise`
  (what ``clio-reach summary`` does now);
* the size and file count before and after compaction.

``python benchmarks/bench_results.py [--mus 8] [--repeats 3]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from clio_reach.sweeps.store import SweepStore, load_results
from clio_reach.sweeps.summary import NEEDED_COLUMNS, summarise

XS = np.round(np.arange(0.377, 2.2621, 0.377), 6)
YS = np.round(np.arange(-5.0, 5.001, 0.25), 6)
ZS = np.arange(-25.0, -7.99, 1.0)


def rows_of(mu: float, rng) -> list:
    out = []
    for x in XS:
        for y in YS:
            for z in ZS:
                reach = abs(y) < 1.5 + mu + 0.2 * x and z < -8.5
                r = {"mu": mu, "x_m": float(x), "y_m": float(y), "z_m": float(z),
                     "status": "reachable" if reach else "unreachable", "solve_time_s": float(rng.gamma(2, 0.03)),
                     "mirrored": bool(y < 0), "miss_distance_m": 0.0 if reach else float(rng.uniform(0.02, 3))}
                if reach:
                    r.update(tf_s=float(rng.uniform(1, 3)), fun_N=float(rng.uniform(100, 300)),
                             fut_N=float(rng.uniform(-200, 200)), winch_energy_J=float(rng.uniform(1, 400)),
                             final_error_m=float(rng.uniform(0, 1e-3)), plan_source="hard",
                             fr_N=rng.uniform(-200, 0, 30).tolist(), iterations=int(rng.integers(5, 60)))
                out.append(r)
    return out


def folder_size(root: Path) -> tuple[int, int]:
    files = [Path(d) / f for d, _, fs in os.walk(root) for f in fs]
    return sum(f.stat().st_size for f in files), len(files)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mus", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    rng = np.random.default_rng(1)
    mus = [round(0.3 + 0.1 * i, 6) for i in range(a.mus)]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "study"
        store = SweepStore(root, "bench000000000000", "", "bench-results")
        with store.lock():
            for mu in mus:
                rows = rows_of(mu, rng)
                for i in range(0, len(rows), 40):
                    store.append(rows[i:i + 40])
            before = folder_size(root)
            for mu in mus:
                store.compact(mu)
        after = folder_size(root)
        t_full, t_summary = [], []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            n = len(load_results(root))
            t_full.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            table = summarise(load_results(root, columns=NEEDED_COLUMNS))
            t_summary.append(time.perf_counter() - t0)
        full, summ = statistics.median(t_full), statistics.median(t_summary)
        print(f"| dataset | rows | files | size [MB] |\n|---|---:|---:|---:|")
        print(f"| as written (one file per 40 rows) | {n} | {before[1]} | {before[0] / 1e6:.2f} |")
        print(f"| compacted | {n} | {after[1]} | {after[0] / 1e6:.2f} |")
        print(f"\n| read (median of {a.repeats}) | time [s] |\n|---|---:|")
        print(f"| load_results, every column (baseline) | {full:.3f} |")
        print(f"| load_results(columns=NEEDED_COLUMNS) + summarise | {summ:.3f} |")
        print(f"\nsummary / full load: {summ / full:.2f} ({len(table)} mu)")


if __name__ == "__main__":
    main()
