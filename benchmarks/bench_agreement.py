"""Solve/sweep agreement (issue 31.1): does ``clio-reach solve`` give a map's verdict?

On the paper grid at mu = 0.7 (configs/paper.toml, swept into ``--results``, or swept here into a
temporary folder), 100 targets are drawn (seed 0): half within one grid step of the frontier (a
grid neighbour has the other verdict, reachable against not), half from the rest; admissible,
+Y half (the -Y rows are their mirror images).  Each is planned twice as ``clio-reach solve``
plans it (:func:`clio_reach.sweeps.solve.solve_target`, IPOPT):

* ``solve --results``: warm-started from the dataset's nearest reachable plan, with the hole
  filling from its reachable grid neighbours, as its sweep did -- must agree on 100 of 100;
* ``solve`` (cold): no dataset -- expected to agree on at least 95.

Every disagreement is listed with the stored and the solved verdict, the miss distances and the
warm start, for its explanation (a warm chain reaching what a cold start cannot, say).

    .venv/bin/python benchmarks/bench_agreement.py [--results DIR] [--targets 100] [--jobs 2]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from clio_reach.config import load_config, one_jump_config
from clio_reach.status import EXCLUDED, REACHABLE
from clio_reach.sweeps.chains import target_planners
from clio_reach.sweeps.frontier import grid_rows
from clio_reach.sweeps.runner import run_sweep
from clio_reach.sweeps.solve import solve_target
from clio_reach.sweeps.store import load_results

MU = 0.7


def pick_targets(rows, n: int, seed: int = 0):
    """n targets of the +Y half: n/2 within one grid step of the frontier, n/2 from the rest."""
    xs, ys, zs = (np.unique(np.round(rows[c].to_numpy(float), 6)) for c in ("x_m", "y_m", "z_m"))
    steps = [float(np.diff(v).min()) if len(v) > 1 else 1.0 for v in (xs, ys, zs)]
    reach = {(round(r.x_m, 6), round(r.y_m, 6), round(r.z_m, 6)): r.status == REACHABLE
             for r in rows.itertuples() if r.status != EXCLUDED}
    near, far = [], []
    for k, ok in sorted(reach.items()):
        if k[1] < 0:
            continue
        nbrs = [tuple(round(k[j] + (s * d if j == i else 0.0), 6) for j in range(3))
                for i, s in enumerate(steps) for d in (-1, 1)]
        (near if any(reach.get(m, ok) != ok for m in nbrs) else far).append(k)
    rng = np.random.default_rng(seed)
    half = n // 2
    take = lambda pool, m: [pool[i] for i in sorted(rng.choice(len(pool), min(m, len(pool)), replace=False))]
    return take(near, half), take(far, n - half)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/paper.toml")
    ap.add_argument("--results", default=None, help="the config's swept dataset (default: swept here)")
    ap.add_argument("--targets", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    model = load_config(args.config)
    results = args.results
    if results is None:
        results = Path(tempfile.mkdtemp(prefix="bench-agreement-")) / "ds"
        t0 = time.perf_counter()
        run_sweep(model, results, jobs=args.jobs, progress=False, echo=lambda *a, **k: None)
        print(f"swept {args.config} into {results} in {time.perf_counter() - t0:.0f} s")
    rows = grid_rows(load_results(results, mu=MU))
    stored = {(round(r.x_m, 6), round(r.y_m, 6), round(r.z_m, 6)): r for r in rows.itertuples()}
    near, far = pick_targets(rows, args.targets)
    cfg = one_jump_config(model)
    planners = target_planners(cfg)
    table, disagree = {}, []
    for mode in ("results", "cold"):
        agree = {"near": 0, "far": 0}
        t0 = time.perf_counter()
        for group, keys in (("near", near), ("far", far)):
            for k in keys:
                plan = solve_target(cfg, cfg.p0_m, k, MU, results=results if mode == "results" else None,
                                    model=model, planners=planners)
                r = stored[k]
                if plan.verdict == r.status:
                    agree[group] += 1
                else:
                    disagree.append((mode, group, k, r.status, plan.verdict, r.miss_distance_m,
                                     plan.miss_distance_m, r.warm_start, plan.warm_start))
        table[mode] = (agree, time.perf_counter() - t0)
    print(f"\n{args.config}, mu = {MU}: {len(near)} targets within one grid step of the frontier, "
          f"{len(far)} others")
    print(f"{'solve':<18} {'near frontier':>14} {'others':>8} {'all':>8} {'wall [s]':>9}")
    for mode, (agree, wall) in table.items():
        name = "--results" if mode == "results" else "cold"
        print(f"{name:<18} {agree['near']:>8}/{len(near):<5} {agree['far']:>4}/{len(far):<3} "
              f"{agree['near'] + agree['far']:>4}/{len(near) + len(far):<3} {wall:>9.0f}")
    if disagree:
        print("\ndisagreements (solve, group, target [m], stored -> solved, stored miss / solved miss [m], "
              "stored warm start / solved warm start):")
    for mode, group, k, was, got, m_was, m_got, w_was, w_got in disagree:
        fmt = lambda m: "nan" if m is None or not math.isfinite(m) else f"{m:.4f}"
        print(f"  {mode:<7} {group:<4} ({k[0]:g}, {k[1]:g}, {k[2]:g})  {was} -> {got}  "
              f"{fmt(m_was)} / {fmt(m_got)}  {w_was} / {w_got}")


if __name__ == "__main__":
    main()
