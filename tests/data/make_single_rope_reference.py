"""Writes single_rope_reference.csv: the single-rope regression data of tests/test_robot_regression.py.

Made with the code of main at commit 3e9ce64 (before the robot became a list of anchors), re-made
after the landing rule (h-wall: 19 more constraint rows per NLP, the landing points; the same
statuses; verified plans: tf to 1.4e-9 s, energies to 1e-6 J, up to 4 iterations more or less),
and re-made when targets farther than the landing radius from every plane got the NLP without the
landing rows (h-solver, solver.JumpSolver's far variant: every verified plan is 3e9ce64's again, its
iterations included; n_g stays the full NLP's):
``.venv/bin/python tests/data/make_single_rope_reference.py``.  configs/paper.toml with N = 12,
mu = 0.7, lift-off (0.24, 0, -8) m, six targets, for both transcriptions and both impulse
models of that day; one row per (transcription, impulse model, target) with the plan's numbers
and the NLP's sizes.  Rerunning it on later code must give the same file to rounding.
"""

import csv
import dataclasses
from pathlib import Path

from clio_reach.config import load_config, make_planner

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
TARGETS = [(0.754, 0.5, -12.0), (1.131, 1.5, -15.0), (0.377, 2.0, -10.0), (1.508, 0.0, -20.0),
           (0.754, 3.0, -18.0), (2.262, 4.5, -9.0)]
CASES = [("shooting", "dirac"), ("collocation", "dirac"), ("shooting", "gaussian")]
COLUMNS = ["transcription", "impulse_model", "x_m", "y_m", "z_m", "status", "n_w", "n_g", "iterations",
           "tf_s", "fun_N", "fut_N", "kf_J", "winch_energy_J", "winch_motor_J", "winch_brake_J",
           "winch_effort", "final_error_m", "miss_distance_m", "fr_N"]


def rows(targets=TARGETS):
    base = load_config(ROOT / "configs" / "paper.toml")
    for transcription, impulse in CASES:
        # no time cap on a solve (ocp.max_cpu_time_s, 5 s by default): when it was IPOPT's wall
        # clock, on a loaded machine the unreachable target's long solves hit it and stopped early
        cfg = dataclasses.replace(base, ocp=dataclasses.replace(
            base.ocp, n_intervals=12, transcription=transcription, impulse_model=impulse, max_cpu_time_s=1e6))
        planner = make_planner(cfg)
        tr = planner.solver.tr
        for pf in targets:
            d = planner.plan(cfg.p0_m, pf, 0.7).as_dict()
            yield {"transcription": transcription, "impulse_model": impulse, "x_m": pf[0], "y_m": pf[1],
                   "z_m": pf[2], "status": d["status"], "n_w": tr.n_w, "n_g": tr.n_g,
                   "iterations": d["iterations"], **{k: repr(float(d[k])) for k in COLUMNS[9:19]},
                   "fr_N": ";".join(repr(float(f)) for f in d["fr_N"])}


if __name__ == "__main__":
    with open(HERE / "single_rope_reference.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, COLUMNS)
        w.writeheader()
        for r in rows():
            w.writerow(r)
            print(r["transcription"], r["impulse_model"], r["x_m"], r["y_m"], r["z_m"], r["status"], r["tf_s"])
