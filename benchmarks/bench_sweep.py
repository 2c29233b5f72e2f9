"""Sweep benchmark (issue 3): the default sweep with 1 and with N workers, in one run.

Prints per run: wall time, targets per second, reachable, share of warm-started solves, holes
closed by the hole-filling pass, and the parallel efficiency T1 / (N * TN).
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

from clio_reach.config import load_config
from clio_reach.runner import run_sweep

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default=str(ROOT / "configs" / "paper.toml"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--mu", type=float, default=None)
    a = ap.parse_args()
    cfg = load_config(a.config)
    if a.mu is not None:
        cfg = dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, mu=(a.mu,)))
    rows = []
    for jobs in sorted({1, a.jobs}):
        with tempfile.TemporaryDirectory() as d:
            rep = run_sweep(cfg, Path(d) / "out", jobs=jobs, progress=False)
        solved = sum(r.solved_now for r in rep.per_mu)
        warm = sum(r.warm_started for r in rep.per_mu)
        rows.append((jobs, rep.wall_time_s, solved, sum(r.reachable for r in rep.per_mu),
                     100.0 * warm / max(solved, 1), sum(r.holes_closed for r in rep.per_mu)))
    t1 = rows[0][1]
    print(f"\n## Sweep of {cfg.name} ({len(cfg.sweep.grid)} grid targets, mu = {list(cfg.sweep.mu)})\n")
    print("| jobs | wall [s] | targets solved | targets/s | reachable rows | warm-started [%] | holes closed | parallel efficiency |")
    print("|---|---|---|---|---|---|---|---|")
    for jobs, t, solved, reach, warm, holes in rows:
        print(f"| {jobs} | {t:.1f} | {solved} | {solved / t:.1f} | {reach} | {warm:.1f} | {holes} | {100 * t1 / (jobs * t):.0f} % |")


if __name__ == "__main__":
    main()
