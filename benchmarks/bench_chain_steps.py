"""Warm-started chain steps (issue 16): predictor x IPOPT warm-start options, and the NLP variants.

Prints two tables, each measured in one run (CPU time, so that the load of a shared machine
moves the figures less than wall time; the iterations do not move with it):

1. chain steps of configs/paper.toml along two spines (Z steps of 1 m at Y = 0) and two branches
   (Y steps of 0.25 m): every target planned cold for reference, then re-solved warm from the
   previous target's verified plan by each predictor -- the plan itself ("plain"), the secant
   through the two plans before (as ``ChainState.predict``), the tangent of the solution path
   (``JumpSolver.path_tangent``) -- and each warm option set; per row: steps, IPOPT
   iterations, CPU per step (solve; the predictor's own cost in its column), and how many
   steps end verified with the reference's tf (to 1e-5 s);
2. the full NLP against its far variant (no landing rows) on the same cold plans: rows,
   iterations and CPU per iteration.

``--quick``: one spine and one branch.

On the whole default sweep (4428 targets, 2 jobs, same reachable set as main in every variant,
IPOPT iterations): 47 529 main with the full NLP; 43 708 with the far NLP (3e9ce64: 43 359);
43 369 with the tangent where no secant exists (kept, sweeps/chains.py); 45 941 with the
tangent first (it fails on 7 % of the steps, which then go to the screening) and 47 126 with
the secant after a failed tangent.

Measured and not kept (issue 16, one chain step of 1 m along Z from (0.754, 1, -12), CasADi
3.8.2, CPU on the shared machine): IPOPT warm 9 iterations, 12.7 ms.  ``sqpmethod`` with the
exact Hessian converges in 3 iterations, to the same plan (|w - w_IPOPT| <= 7e-7), but each QP
is slow: qrqp 13.5 s, proxqp 3.9 s for the 3 iterations; qpOASES (sparse or dense) and daqp stop
at "Search_Direction_Becomes_Too_Small" after 1 iteration, OSQP rejects the indefinite
Hessian; with ``convexify_strategy = "regularize"`` every QP solver ran to the 30-iteration cap
(0.3-57 s) short of the plan ("eigen-clip" failed to build); HPIPM and fatrop need the NLP in
stage-wise order (states and controls of each interval together; ours keeps tf, the push and
the Fr block first): structure detection refused it.  IPOPT stays, with the tangent and the
precise warm options of table 1.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from clio_reach.config import load_config, make_planner

ROOT = Path(__file__).resolve().parents[1]
WARM_OPTIONS = {"warm_mu_init 1e-3, push 1e-6 (the default)": None, "precise: mu_init 1e-7, push 1e-9": True}


def chains(quick: bool):
    out = [[np.array([0.754, 0.0, z]) for z in np.arange(-9.0, -20.0, -1.0)],
           [np.array([0.754, y, -14.0]) for y in np.arange(0.0, 3.0, 0.25)]]
    if not quick:
        out += [[np.array([1.508, 0.0, z]) for z in np.arange(-9.0, -24.0, -1.0)],
                [np.array([1.508, y, -18.0]) for y in np.arange(0.0, 4.0, 0.25)]]
    return out


def bench_steps(cfg, planner, quick: bool):
    js = planner.solver
    p0 = np.asarray(cfg.p0_m, float)
    frame = planner.frame(p0)

    def pv(pf):
        return js.parameters(p0, pf, 0.7, frame.normal, frame.tangent, planner.thresholds(p0, pf), "hard")

    pa = chains(quick)[0][0]  # build the tangent's functions (once per NLP, ~0.6 s) before timing
    a = planner.plan(p0, pa, 0.7)
    js.path_tangent(pv(pa), (a.solution.w, a.solution.lam_x, a.solution.lam_g), pv(pa))
    tot = {}
    for chain in chains(quick):
        hist = []  # (target, verified solution) of the chain so far
        for pf in chain:
            ref = planner.plan(p0, pf, 0.7)
            if hist and ref.verified and hist[-1][1] is not None:
                pa, sa = hist[-1]
                starts = {"plain": (lambda: (sa.w, sa.lam_x, sa.lam_g))}
                if len(hist) >= 2 and hist[-2][1] is not None:
                    pb, sb = hist[-2]
                    r = min(np.linalg.norm(pf - pa) / max(np.linalg.norm(pa - pb), 1e-9), 2.0)
                    starts["secant"] = lambda: (sa.w + r * (sa.w - sb.w), sa.lam_x, sa.lam_g)
                starts["tangent"] = lambda: js.path_tangent(pv(pa), (sa.w, sa.lam_x, sa.lam_g), pv(pf))
                for label, make in starts.items():
                    c0 = time.process_time()
                    start = make()
                    t_pred = time.process_time() - c0
                    if start is None:
                        continue
                    for opt, precise in WARM_OPTIONS.items():
                        c0 = time.process_time()
                        s = js.solve(pv(pf), "hard", *start, precise=bool(precise))
                        t = time.process_time() - c0
                        plan = planner.finish(p0, pf, 0.7, frame, planner.thresholds(p0, pf), s, "hard", 0, 0, 1, label)
                        a = tot.setdefault((label, opt), [0, 0, 0.0, 0.0, 0])
                        a[0] += 1
                        a[1] += max(s.iterations, 0)
                        a[2] += t
                        a[3] += t_pred
                        a[4] += plan.verified and abs(plan.tf_s - ref.tf_s) < 1e-5
            hist.append((pf, ref.solution if ref.verified else None))
    print("\n## Warm chain steps of configs/paper.toml (mu = 0.7): predictor x warm-start options\n")
    print("| predictor | IPOPT warm options | steps | iterations | iterations per step | CPU per solve [ms] "
          "| CPU of the predictor [ms] | verified, same tf |")
    print("|---|---|---|---|---|---|---|---|")
    for (label, opt), (n, it, t, tp, ok) in tot.items():
        print(f"| {label} | {opt} | {n} | {it} | {it / n:.1f} | {1e3 * t / n:.1f} | {1e3 * tp / n:.1f} | {ok} |")


def bench_variants(cfg, planner, quick: bool):
    js = planner.solver
    p0 = np.asarray(cfg.p0_m, float)
    targets = [c[len(c) // 2] for c in chains(quick)]
    rows = []
    for name, force in (("full (landing rows)", True), ("far variant", False)):
        js.landing_needed = (lambda p: True) if force else type(js).landing_needed.__get__(js)
        its, cpu = 0, 0.0
        for pf in targets:
            c0 = time.process_time()
            plan = planner.plan(p0, pf, 0.7)
            cpu += time.process_time() - c0
            its += plan.iterations
        n_g = js.tr.n_g if force else js.far_transcription().n_g
        rows.append((name, n_g, its, cpu))
    del js.landing_needed
    print(f"\n## The NLP variants on {len(targets)} cold plans of configs/paper.toml (replay included)\n")
    print("| NLP | rows | iterations | CPU [s] | CPU per iteration [ms] |")
    print("|---|---|---|---|---|")
    for name, n_g, its, cpu in rows:
        print(f"| {name} | {n_g} | {its} | {cpu:.2f} | {1e3 * cpu / max(its, 1):.2f} |")
    print(f"\nfull / far CPU per iteration: {(rows[0][3] / rows[0][2]) / (rows[1][3] / rows[1][2]):.2f}x")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    cfg = load_config(ROOT / "configs" / "paper.toml")
    cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=False))  # interpreted, as before
    planner = make_planner(cfg)
    bench_steps(cfg, planner, args.quick)
    bench_variants(cfg, make_planner(cfg), args.quick)


if __name__ == "__main__":
    main()
