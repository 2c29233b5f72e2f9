"""Replay and reach-bound benchmark (issue 16): the compiled replay against scipy's on every
stored plan of a sweep, and the ballistic + winch envelope against the stored verdicts.

Prints two tables:

1. every stored plan of the sweep (reachable rows, mirrored ones included) replayed with
   scipy's RK45 (``integrator="scipy"``, the replay of commit 3e9ce64) and with the compiled
   RK4 of :mod:`clio_reach.jump.fast_replay` (``"auto"``), interleaved plan by plan in this run:
   CPU time per plan (process_time) of each and their ratio, how many plans the compiled path
   took (the others fell back to scipy: error estimate, or near the stopping surface), the
   largest differences of the landing point, final error, clearance and winch energy, and
   whether both verify the same plans.  Fails (exit 1) when a landing point moves by more
   than 1e-6 m or a verdict changes;
2. the reach bound over the sweep's whole grid: targets it excludes, how many of them the
   stored results call reachable (must be 0: exit 1 otherwise), the smallest margin between
   a stored miss distance and the bound (the bound is a lower bound), and its cost per target.

``--results DIR``: a dataset of the config's sweep (e.g. one made by the previous main);
without it the sweep is run first into a temporary folder with this code, ``--jobs`` workers.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from clio_reach.config import load_config
from clio_reach.fullbody.validate import plan_from_row
from clio_reach.jump.fast_replay import stays_clear
from clio_reach.jump.simulate import _dense_positions, _fast_samples, plan_push, replay_plan, verify
from clio_reach.physics.reach_bound import Envelope, miss_lower_bound_m
from clio_reach.physics.scene import Wall
from clio_reach.sweeps.store import load_results

ROOT = Path(__file__).resolve().parents[1]
LANDING_TOL_M = 1e-6


def took_fast_path(plan, cfg) -> bool:
    """Did replay_plan use the compiled integrator for this plan (the same test as its own)?"""
    p0 = np.asarray(plan["p0_m"], float)
    push = plan_push(plan, cfg.robot)
    fr = [list(plan["fr_N"])] + [list(r) for r in (plan.get("fr_ropes_N") or [])[1:]]
    out = _fast_samples(plan, p0, push, fr, cfg.robot, plan.get("impulse_model", "dirac"))
    wall = None if isinstance(cfg.scene.wall, Wall) else cfg.scene.wall
    return out is not None and stays_clear(_dense_positions(out[0], out[1][:, 0:6]), wall)


def replay_table(cfg, df) -> bool:
    rows = df[np.isfinite(df["tf_s"].astype(float))]
    plans = [plan_from_row(r, {"impulse_model": cfg.ocp.impulse_model}) for _, r in rows.iterrows()]
    thr = np.zeros(len(cfg.scene.surfaces))
    replay_plan(plans[0], cfg.scene, cfg.robot, thr)  # builds the compiled function once
    t_slow = t_fast = 0.0
    d_land, d_err, d_clear, d_energy, differ, fast_n = [], [], [], [], 0, 0
    for plan in plans:
        t0 = time.process_time()
        slow = replay_plan(plan, cfg.scene, cfg.robot, thr, landing_radius_m=cfg.checks.landing_radius_m,
                           integrator="scipy")
        t1 = time.process_time()
        fast = replay_plan(plan, cfg.scene, cfg.robot, thr, landing_radius_m=cfg.checks.landing_radius_m)
        t2 = time.process_time()
        t_slow += t1 - t0
        t_fast += t2 - t1
        fast_n += took_fast_path(plan, cfg)
        d_land.append(float(np.linalg.norm(fast.x[-1, 0:3] - slow.x[-1, 0:3])))
        d_err.append(abs(fast.final_error_m - slow.final_error_m))
        d_clear.append(abs(fast.min_clearance_m - slow.min_clearance_m)
                       if math.isfinite(slow.min_clearance_m) else 0.0)
        d_energy.append(abs(fast.winch_energy_J - slow.winch_energy_J))
        tol = cfg.checks.verify_tol_m, cfg.checks.violation_tol_m, cfg.ocp.mid_jump_clearance_m
        differ += verify(fast, *tol)[0] != verify(slow, *tol)[0]
    n = len(plans)
    print(f"\n## Replay of the {n} stored plans of {cfg.name}: scipy RK45 vs compiled RK4, interleaved\n")
    print("| replay | CPU per plan [ms] | plans on this path | max landing diff [m] | max final-error diff [m] "
          "| max clearance diff [m] | max energy diff [J] | verdicts that differ |")
    print("|---|---|---|---|---|---|---|---|")
    print(f"| scipy RK45 (3e9ce64) | {1e3 * t_slow / n:.2f} | {n} | – | – | – | – | – |")
    print(f"| compiled RK4 (auto) | {1e3 * t_fast / n:.2f} | {fast_n} (scipy: {n - fast_n}) | {max(d_land):.2e} "
          f"| {max(d_err):.2e} | {max(d_clear):.2e} | {max(d_energy):.2e} | {differ} |")
    print(f"\nspeed ratio scipy / compiled: {t_slow / max(t_fast, 1e-12):.1f}x CPU per replay_plan "
          f"(goal: landing points within {LANDING_TOL_M:g} m)")
    return max(d_land) <= LANDING_TOL_M and differ == 0


def bound_table(cfg, df) -> bool:
    env = Envelope.of(cfg.robot, cfg.ocp.impulse_model, cfg.ocp.tf_min_s, cfg.ocp.tf_max_s)
    p0 = np.asarray(cfg.p0_m, float)
    pts = df[["x_m", "y_m", "z_m"]].astype(float).to_numpy()
    t0 = time.process_time()
    b = np.array([miss_lower_bound_m(env, p0, p) for p in pts])
    dt = time.process_time() - t0
    out = b > cfg.checks.verify_tol_m
    status = df["status"].astype(str).to_numpy()
    miss = df["miss_distance_m"].astype(float).to_numpy()
    reached = int(np.sum(out & (status == "reachable")))
    solved = out & np.isfinite(miss) & (df["miss_source"].astype(str).to_numpy() != "bound")
    margin = float(np.min(miss[solved] - b[solved])) if solved.any() else math.nan
    print(f"\n## The reach bound over the {len(df)} rows of {cfg.name} (tf <= {cfg.ocp.tf_max_s:g} s)\n")
    print("| rows | excluded by the bound | of them reachable in the stored results | "
          "min (stored miss - bound) [m] | largest bound [m] | CPU per target [us] |")
    print("|---|---|---|---|---|---|")
    print(f"| {len(df)} | {int(out.sum())} | {reached} | {margin:.3g} | {float(b.max()):.3g} | {1e6 * dt / len(df):.1f} |")
    unreachable = int(np.sum(status == "unreachable"))
    print(f"\n{int(out.sum())} of the {unreachable} unreachable rows are excluded without a solve")
    return reached == 0 and not (margin < -1e-9)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default=str(ROOT / "configs" / "paper.toml"))
    ap.add_argument("--results", default=None, help="a dataset of the config's sweep (default: run it)")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    cfg = load_config(a.config)
    with tempfile.TemporaryDirectory() as d:
        out = Path(a.results) if a.results else Path(d) / "out"
        if not a.results:
            from clio_reach.sweeps.runner import run_sweep

            run_sweep(cfg, out, jobs=a.jobs, progress=False)
        df = load_results(out)
    ok = replay_table(cfg, df)
    ok = bound_table(cfg, df) and ok
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
