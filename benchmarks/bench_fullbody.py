"""Full-body check of the paper's jumps: the 12 m jump around the pillar and Table III's four.

Plans every jump (scene: wall + pillar, mu = 0.7, Table I robot), runs it open loop on the 9-DoF
MuJoCo model and on the simplified model, and prints one row per (jump, impulse model, leg
alignment): landing error against the target, in % of the jump length |l_f - l_0|, and against
the simplified replay.  Goal (issue 6): <= 2 % open loop.

    python benchmarks/bench_fullbody.py                       # dirac and gaussian plans, N = 30
    python benchmarks/bench_fullbody.py --models dirac --alignments paper,com --figures out/
"""

from __future__ import annotations

import argparse
import json
import time
import tomllib
from pathlib import Path

FACTS = Path(__file__).resolve().parents[1] / "tests" / "data" / "paper-facts.toml"  # a copy of ../shared/reference/paper-facts.toml

FIRST = ("first (12 m)", (0.24, 0.0, -8.0), (3.0, 3.0, -20.0))
TABLE_III = [
    ("exp1", (0.24, 0.0, -8.0), (2.60, 2.73, -20.46)),
    ("exp2", (0.24, 0.0, -8.0), (2.50, 0.05, -20.46)),
    ("exp3", (0.24, 0.0, -8.0), (0.55, -0.8, -17.76)),
    ("exp4", (0.63, 2.35, -7.5), (1.73, 3.8, -20.46)),
]


def jumps():
    """The five jumps (from paper-facts.toml when it is there)."""
    if FACTS.exists():
        f = tomllib.loads(FACTS.read_text())
        first = ("first (12 m)", tuple(f["first_experiment"]["p0_m"]), tuple(f["first_experiment"]["target_m"]))
        return [first] + [(e["name"], tuple(e["p0_m"]), tuple(e["target_m"])) for e in f["table_III"]]
    return [FIRST] + TABLE_III


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-intervals", type=int, default=30, help="N of the OCP (default 30)")
    ap.add_argument("--models", default="dirac,gaussian", help="impulse models to plan with")
    ap.add_argument("--alignments", default="paper", help="leg alignments: paper, com")
    ap.add_argument("--mu", type=float, default=0.7)
    ap.add_argument("--figures", default=None, help="directory for one validation figure per (model, alignment)")
    ap.add_argument("--json", default=None, help="write the rows to this JSON file")
    args = ap.parse_args(argv)

    from clio_reach.fullbody import ControllerSettings, paper_scene, validate_plan, validation_figure
    from clio_reach.jump.ocp import OCPSettings
    from clio_reach.jump.planner import Planner

    scene = paper_scene()
    rows, figs = [], {}
    hdr = (f"{'jump':<13} {'model':<8} {'align':<5} {'tf[s]':>6} {'Fun[N]':>7} {'Fut[N]':>7} {'jump[m]':>7} "
           f"{'simp[m]':>8} {'full[m]':>8} {'full[%]':>7} {'vs simp[m]':>10} {'plan[s]':>7} {'run[s]':>6}  status")
    print(hdr)
    print("-" * len(hdr))
    for model in args.models.split(","):
        planner = Planner(scene, settings=OCPSettings(n_intervals=args.n_intervals, impulse_model=model))
        for name, p0, pf in jumps():
            t0 = time.perf_counter()
            plan = planner.plan(p0, pf, args.mu).as_dict()
            t_plan = time.perf_counter() - t0
            if plan["status"] != "verified":
                print(f"{name:<13} {model:<8} {'-':<5} plan {plan['status']}: {plan['reason']}")
                rows.append({"jump": name, "impulse_model": model, "plan_status": plan["status"],
                             "reason": plan["reason"]})
                continue
            for align in args.alignments.split(","):
                t0 = time.perf_counter()
                v = validate_plan(plan, scene=scene, settings=ControllerSettings(alignment=align), name=name)
                t_run = time.perf_counter() - t0
                d = v.as_dict()
                ok = "ok" if d["error_pct"] <= 2.0 else "ABOVE 2 %"
                print(f"{name:<13} {model:<8} {align:<5} {plan['tf_s']:6.3f} {plan['fun_N']:7.1f} {plan['fut_N']:7.1f} "
                      f"{d['jump_length_m']:7.2f} {d['simplified_error_m']:8.1e} {d['landing_error_m']:8.4f} "
                      f"{d['error_pct']:7.3f} {d['error_vs_simplified_m']:10.4f} {t_plan:7.2f} {t_run:6.2f}  {ok}")
                rows.append({"jump": name, "impulse_model": model, "plan_status": plan["status"],
                             "plan_time_s": t_plan, "run_time_s": t_run, **d})
                figs.setdefault((model, align), []).append(v)
    if args.figures:
        out = Path(args.figures)
        out.mkdir(parents=True, exist_ok=True)
        for (model, align), vals in figs.items():
            fig = validation_figure(vals, title=f"{model} plans (N = {args.n_intervals}), {align} leg alignment, "
                                                f"mu = {args.mu:g}")
            path = out / f"fullbody_{model}_{align}.png"
            fig.savefig(path, dpi=130)
            print(f"figure: {path}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
