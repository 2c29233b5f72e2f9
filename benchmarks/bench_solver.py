"""Planner benchmark (issue 2): the paper's five jumps, cold and warm, and a Table II analogue.

Prints these tables:
0. (``--against DIR``) the single-rope speed check: cold plans of the paper's jumps with this
   code and with the checkout DIR (e.g. a git worktree of the previous main) in the same run, and their ratio;
0b. Table III under the authors' model (configs/experiments-authors.toml): the config's plans
   (tf free, the impulse cap), and without the cap the optimum near Table III's tf (+-10 %) and
   the one IPOPT finds from the pendulum guess, against Table III;
1. per jump: cold plan wall time (median of repeats, from the linearised-pendulum guess; the
   IPOPT time alone beside it, the rest being the replay), warm plan times (from the verified
   plans of the neighbours 0.25 m away along Z and along Y, duals included), iterations, replay
   error, tf against Table III; for the config's transcription and for the other one;
1b. (``--solvers``) table 1 again for the config with ``[ocp] compiled = true``, with IPOPT and
   with fatrop for the warm starts (``solver = "fatrop"``, as the friction study sweeps): the
   compiled libraries are built or loaded first, outside the timings;
2. Table II analogue: for several N, solve time, |e_f| and |e_f|/(l_f - l_0) of both our
   transcriptions and, in the same run, of a baseline like the paper's (RK4 multiple shooting,
   one step per interval, N = 500).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
import tomllib
from pathlib import Path

import casadi as ca
import numpy as np

from clio_reach.config import load_config, make_planner
from clio_reach.physics.model import cartesian_rhs
from clio_reach.jump.planner import jump_length_m
from clio_reach.jump.simulate import replay_plan

ROOT = Path(__file__).resolve().parents[1]
FACTS = ROOT / "tests" / "data" / "paper-facts.toml"  # a copy of ../shared/reference/paper-facts.toml


def _interpreted(cfg):
    """``cfg`` with ``[ocp] compiled = false``: the interpreted tables stay interpreted whatever the
    NLP cache holds (a config's default, "cached", would load its libraries)."""
    return dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=False))


def timed_plan(planner, p0, pf, mu, warm=None, repeats=3):
    """(median plan wall time [s], median IPOPT time [s], the last plan) over ``repeats``."""
    times, solver_times, plan = [], [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan = planner.plan(p0, pf, mu, warm=warm, try_cold=warm is None)
        times.append(time.perf_counter() - t0)
        solver_times.append(plan.solve_time_s)
    return statistics.median(times), statistics.median(solver_times), plan


def transcription_label(ocp) -> str:
    if ocp.transcription == "shooting":
        return f"RK4 multiple shooting, {ocp.substeps} step(s) per interval"
    return f"Legendre collocation, degree {ocp.degree}"


def with_transcription(cfg, transcription, **kw):
    return dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, transcription=transcription, **kw))


def jumps_table(cfg, planner, facts):
    """One row per paper jump; returns the medians (cold plan, cold IPOPT, warm plan, warm IPOPT) [s]."""
    ref = {e["name"]: e for e in facts.get("table_III", [])}
    print(f"\n## The paper's jumps: {transcription_label(cfg.ocp)}, N = {cfg.ocp.n_intervals}, "
          f"{cfg.ocp.impulse_model} impulse\n")
    print("| jump | status | cold plan [ms] | cold IPOPT [ms] | cold iters | warm from | warm plan [ms] | warm IPOPT [ms] "
          "| warm iters | replay |e_f| [m] | tf [s] | tf paper [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    colds, warms = [], []  # (plan, IPOPT) [s]: one per jump, one per warm start
    for e in cfg.experiments:
        tc, sc, plan = timed_plan(planner, e.p0_m, e.target_m, 0.7)
        colds.append((tc, sc))
        # warm starts from the plans of the two neighbours 0.25 m away along Z (as along the
        # sweep's spines) and along Y towards p0 (as along its branches); a neighbour whose
        # plan failed is no warm start, and a verified plan 0.25 m further along is used instead
        warm = []
        for axis in (2, 1):
            sign = 1.0 if axis == 2 else (-1.0 if e.target_m[axis] > 0 else 1.0)
            for d in (0.25, -0.25, 0.5, -0.5):
                pn = np.asarray(e.target_m, float).copy()
                pn[axis] += sign * d
                nplan = planner.plan(e.p0_m, pn, 0.7)
                if nplan.verified:
                    break
            tw, sw, wplan = timed_plan(planner, e.p0_m, e.target_m, 0.7, warm=nplan.solution)
            warm.append((tw, sw, wplan, "ZY"[2 - axis] + f"{pn[axis] - e.target_m[axis]:+.2f}"))
        r = ref.get(e.name, {})
        for k, (tw, sw, wplan, lab) in enumerate(warm):
            warms.append((tw, sw))
            head = (f"| {e.name} | {plan.status} | {1e3 * tc:.1f} | {1e3 * sc:.1f} | {plan.iterations} | " if k == 0
                    else "| | | | | | ")
            tail = (f"{plan.replay.final_error_m if plan.replay else float('nan'):.2e} | "
                    f"{plan.tf_s:.2f} | {r.get('tf_s', float('nan'))} |") if k == 0 else "| | |"
            print(head + f"{lab} | {1e3 * tw:.1f} | {1e3 * sw:.1f} | {wplan.iterations} ({wplan.status}) | " + tail)
    med = [statistics.median(c) for c in (*zip(*colds), *zip(*warms))]
    print(f"\nmedians: cold plan {1e3 * med[0]:.1f} ms (IPOPT {1e3 * med[1]:.1f} ms), "
          f"warm plan {1e3 * med[2]:.1f} ms (IPOPT {1e3 * med[3]:.1f} ms); a plan is the IPOPT solve(s) "
          f"plus the replay that verifies it")
    return med


def rk4_shooting_baseline(cfg, p0, pf, mu, N=500):
    """The paper-like baseline: RK4 multiple shooting, one RK4 step per interval, same cost."""
    prm, w = cfg.robot, cfg.weights
    m = prm.mass_kg
    X = ca.MX.sym("X", 6)
    U = ca.MX.sym("U")
    H = ca.MX.sym("H")
    f = lambda x, u: ca.vertcat(*cartesian_rhs(x, u, prm, sqrt=ca.sqrt))  # noqa: E731
    k1 = f(X, U); k2 = f(X + H / 2 * k1, U); k3 = f(X + H / 2 * k2, U); k4 = f(X + H * k3, U)  # noqa: E702
    ldot = ca.dot(X[0:3], X[3:6]) / ca.norm_2(X[0:3])
    step = ca.Function("step", [X, U, H], [X + H / 6 * (k1 + 2 * k2 + 2 * k3 + k4), H * (U * ldot) ** 2])
    opti = ca.Opti()
    tf = opti.variable()
    fr = opti.variable(N)
    fun, fut = opti.variable(), opti.variable()
    xs = opti.variable(6, N + 1)
    n, t = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    opti.subject_to(xs[:, 0] == ca.vertcat(ca.DM(p0), (fun * n + fut * t) * prm.tth_s / m))
    F = step.map(N)
    nxt, eff = F(xs[:, :-1], fr.T, tf / N)
    opti.subject_to(xs[:, 1:] == nxt)
    opti.subject_to(opti.bounded(-prm.fr_max_N, fr, 0))
    opti.subject_to(opti.bounded(cfg.ocp.tf_min_s, tf, cfg.ocp.tf_max_s))
    opti.subject_to(fun >= 0)
    opti.subject_to(fut <= mu * fun)
    opti.subject_to(-fut <= mu * fun)
    opti.subject_to(fun**2 + fut**2 <= prm.fu_max_N**2)
    opti.subject_to(xs[0, 1:] >= 0)
    opti.subject_to(xs[2, 1:] <= 0)
    opti.subject_to(xs[0:3, -1] == ca.DM(pf))
    opti.minimize(w.w_t * tf + w.w_E * 0.5 * m * ca.sumsqr(xs[3:6, -1]) + w.w_Fr * ca.sum2(eff))
    tg = np.pi * np.sqrt(np.linalg.norm(p0) / prm.g_mps2)
    opti.set_initial(tf, tg)
    s = np.linspace(0, 1, N + 1)
    path = np.outer(np.asarray(p0), 1 - s) + np.outer(np.asarray(pf), s)
    path[0] += 0.3 * np.linalg.norm(np.asarray(pf) - p0) * np.sin(np.pi * s)
    opti.set_initial(xs[0:3, :], path)
    opti.set_initial(fr, -m * prm.g_mps2)
    opti.set_initial(fun, 200.0)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 500})
    t0 = time.perf_counter()
    sol = opti.solve()
    dt = time.perf_counter() - t0
    plan = {"p0_m": list(p0), "target_m": list(pf), "normal": list(n), "tangent": list(t),
            "fun_N": float(sol.value(fun)), "fut_N": float(sol.value(fut)), "tf_s": float(sol.value(tf)),
            "fr_N": list(np.atleast_1d(sol.value(fr))), "impulse_model": "dirac"}
    return dt, plan


def table_ii(cfg, Ns, baseline_N, target):
    p0 = cfg.p0_m
    print(f"\n## Table II analogue: jump {p0} -> {target}\n")
    print("| method | N | solve [s] | |e_f| [m] | |e_f|/(l_f-l_0) [%] |")
    print("|---|---|---|---|---|")
    L = jump_length_m(p0, target)
    ours = None
    for transcription in ("shooting", "collocation"):
        for N in Ns:
            c = with_transcription(cfg, transcription, n_intervals=N)
            pl = make_planner(c)
            t, _, plan = timed_plan(pl, p0, target, 0.7)
            e = plan.replay.final_error_m if plan.replay else float("nan")
            print(f"| {transcription_label(c.ocp)} | {N} | {t:.3f} | {e:.2e} | {100 * e / L:.2e} |")
            if N == cfg.ocp.n_intervals and transcription == cfg.ocp.transcription:
                ours = t
    try:
        tb, bplan = rk4_shooting_baseline(cfg, p0, target, 0.7, baseline_N)
        rep = replay_plan(bplan, cfg.scene, cfg.robot)
        print(f"| RK4 multiple shooting (baseline) | {baseline_N} | {tb:.3f} | {rep.final_error_m:.2e} | "
              f"{100 * rep.final_error_m / L:.2e} |")
        if ours:
            print(f"\nspeed ratio baseline / ours (N = {cfg.ocp.n_intervals}): {tb / ours:.1f}x")
    except RuntimeError as exc:
        print(f"| RK4 multiple shooting (baseline) | {baseline_N} | failed: {exc} | | |")
    print("\npaper (PINS, Table II): N = 250/500/1000/2000 -> 0.850/1.472/2.648/5.063 s, "
          "|e_f| = 0.0937/0.0525/0.0238/0.0180 m")


SPEED_SNIPPET = r"""
import dataclasses, json, sys, time
import numpy as np
from clio_reach.config import load_config, make_planner
cfg = load_config(sys.argv[1])
repeats, mode = int(sys.argv[2]), sys.argv[3]
fields = {f.name for f in dataclasses.fields(cfg.ocp)}
cold_ocp = warm_ocp = cfg.ocp
if "compiled" in fields:  # a tree without compiled NLPs runs interpreted in either mode
    cold_ocp = warm_ocp = dataclasses.replace(cfg.ocp, compiled=(mode == "fastest"))
if mode == "fastest" and "solver" in fields:  # warm starts with fatrop, as the friction study sweeps
    warm_ocp = dataclasses.replace(cold_ocp, solver="fatrop")
cold = make_planner(dataclasses.replace(cfg, ocp=cold_ocp))
warm = cold if warm_ocp is cold_ocp else make_planner(dataclasses.replace(cfg, ocp=warm_ocp))

def fastest(planner, e, start=None):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan = planner.plan(e.p0_m, e.target_m, 0.7, warm=start, try_cold=start is None)
        times.append(time.perf_counter() - t0)
    return min(times), plan

out = {}
for e in cfg.experiments:
    cold.plan(e.p0_m, e.target_m, 0.7)  # warm-up: first-call costs, a library compiled or loaded
    tc, plan = fastest(cold, e)
    for d in (0.25, -0.25, 0.5, -0.5):  # the neighbour along Z whose plan is the warm start
        pn = np.asarray(e.target_m, float) + np.array([0.0, 0.0, d])
        nplan = cold.plan(e.p0_m, pn, 0.7)
        if nplan.verified:
            break
    warm.plan(e.p0_m, e.target_m, 0.7, warm=nplan.solution, try_cold=False)  # warm-up
    tw, wplan = fastest(warm, e, nplan.solution)
    out[e.name] = [tc, plan.iterations, plan.tf_s, plan.status, tw, wplan.iterations, wplan.status]
print(json.dumps(out))
"""

SPEED_MODES = {
    "interpreted": "both trees interpreted, IPOPT",
    "fastest": "this tree as fast as it plans: compiled IPOPT cold, compiled fatrop warm; the "
               "baseline as it runs",
}


def speed_against(baseline_dir: Path, config: Path, repeats: int = 5, mode: str = "interpreted"):
    """Cold and warm plans of ``config``'s jumps with this code and with the checkout
    ``baseline_dir``, interleaved in one run (each in its own process, the package taken from its
    tree).  A warm plan starts from the plan of the neighbour 0.25 m away along Z (0.5 m when
    that one fails).  ``mode``: a key of SPEED_MODES.  The fastest of the repeats is compared:
    on a shared machine it is the least disturbed figure."""
    import json
    import os
    import subprocess
    import sys

    config = config.resolve()
    # a config of this tree is read from each tree's copy: the baseline plans the same jumps
    # under its own model and settings (e.g. 3e9ce64 knows no landing radius)
    rel = config.relative_to(ROOT) if config.is_relative_to(ROOT) else None

    def run(src: Path):
        env = dict(os.environ, PYTHONPATH=str(src))
        path = src / rel if rel is not None else config
        r = subprocess.run([sys.executable, "-c", SPEED_SNIPPET, str(path), str(repeats), mode], env=env,
                           capture_output=True, text=True, check=True, cwd=src)
        return json.loads(r.stdout.strip().splitlines()[-1])

    rounds = [(run(ROOT), run(baseline_dir)) for _ in range(3)]  # interleaved: ours, base, ours, ...
    print(f"\n## Single-rope speed: this tree against {baseline_dir} ({config.name}, {SPEED_MODES[mode]}; "
          f"fastest of {repeats} x 3 rounds)\n")
    print("| jump | cold ours [ms] | cold baseline [ms] | speed-up | iterations ours / baseline "
          "| warm ours [ms] | warm baseline [ms] | speed-up | iterations ours / baseline |")
    print("|---|---|---|---|---|---|---|---|---|")
    cold, warm = [], []
    for name in rounds[0][0]:
        ours_c, base_c = (min(r[k][name][0] for r in rounds) for k in (0, 1))
        ours_w, base_w = (min(r[k][name][4] for r in rounds) for k in (0, 1))
        cold.append((ours_c, base_c))
        warm.append((ours_w, base_w))
        o, b = rounds[0][0][name], rounds[0][1][name]
        print(f"| {name} | {1e3 * ours_c:.1f} | {1e3 * base_c:.1f} | {base_c / ours_c:.2f}x | {o[1]} / {b[1]} "
              f"| {1e3 * ours_w:.1f} | {1e3 * base_w:.1f} | {base_w / ours_w:.2f}x "
              f"| {o[5]} ({o[6]}) / {b[5]} ({b[6]}) |")
    for label, pairs in (("cold", cold), ("warm", warm)):
        ours, base = (statistics.median(v) for v in zip(*pairs))
        print(f"\n{label}: median plan {1e3 * ours:.1f} ms against {1e3 * base:.1f} ms, "
              f"speed-up of the medians {base / ours:.2f}x")


def authors_table(path: Path):
    """Table III under the authors' model: the config's plan (tf free, impulse cap), and without
    the cap the optimum near Table III's tf and the pendulum guess's, with their costs J."""
    import tomllib as _t

    from clio_reach.jump.simulate import plan_impulse_N_s

    facts = {e["name"]: e for e in _t.loads((ROOT / "tests" / "data" / "authors_table_III.toml").read_text())["exp"]}
    cfg = _interpreted(load_config(path))
    uncapped = dataclasses.replace(cfg, robot=dataclasses.replace(cfg.robot, impulse_max_Ns=0.0))
    config_pl, free = make_planner(cfg), make_planner(uncapped)
    print(f"\n## Table III under the authors' model ({path.name}, impulse cap {cfg.robot.impulse_max_Ns:g} N s)\n")
    print("| exp | plan | status | tf [s] | tf Table III [s] | dtf | peak Fun / Fut [N] | Table III [N] "
          "| impulse [N s] | Kf [J] | J | plan [ms] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for e in cfg.experiments:
        ref = facts[e.name]
        local = make_planner(dataclasses.replace(uncapped, ocp=dataclasses.replace(
            cfg.ocp, tf_min_s=0.9 * ref["tf_s"], tf_max_s=1.1 * ref["tf_s"])))
        for label, pl in (("the config's, tf free", config_pl), ("no cap, tf within 10 % of Table III", local),
                          ("no cap, tf free", free)):
            t0 = time.perf_counter()
            p = pl.plan(e.p0_m, e.target_m, 0.7)
            dt = time.perf_counter() - t0
            kf = p.replay.kf_J if p.replay else float("nan")
            imp = float(np.linalg.norm(plan_impulse_N_s(p.as_dict(), cfg.robot)))
            print(f"| {e.name} | {label} | {p.status} | {p.tf_s:.4f} | {ref['tf_s']} | {p.tf_s / ref['tf_s'] - 1:+.2%} "
                  f"| {p.fun_N:.1f} / {p.fut_N:.1f} | {ref['fun_peak_N']} / {ref['fut_peak_N']} | {imp:.1f} | {kf:.1f} "
                  f"| {p.solution.objective:.4f} | {1e3 * dt:.0f} |")


def replay_table(cfg, planner, repeats: int = 7):
    """The replay that verifies a plan, per paper jump: scipy's RK45 (``integrator="scipy"``,
    the replay of commit 3e9ce64) against the compiled RK4 (:mod:`clio_reach.jump.fast_replay`),
    interleaved in this run (median of ``repeats``), and how far apart their landing points are."""
    print(f"\n## The replay of the paper's jumps: scipy RK45 vs compiled RK4 (median of {repeats}, interleaved)\n")
    print("| jump | scipy [ms] | compiled [ms] | ratio | landing diff [m] | cold plan [ms] | replay share, scipy -> compiled |")
    print("|---|---|---|---|---|---|---|")
    ratios = []
    for e in cfg.experiments:
        t_plan, _, plan = timed_plan(planner, e.p0_m, e.target_m, 0.7)
        if plan.replay is None:
            continue
        d = plan.as_dict()
        args = (cfg.scene, cfg.robot, plan.thresholds_m)
        kw = {"landing_radius_m": planner.checks.landing_radius_m}
        slow, fast = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            rs = replay_plan(d, *args, integrator="scipy", **kw)
            t1 = time.perf_counter()
            rf = replay_plan(d, *args, **kw)
            t2 = time.perf_counter()
            slow.append(t1 - t0)
            fast.append(t2 - t1)
        ts, tc = statistics.median(slow), statistics.median(fast)
        ratios.append(ts / tc)
        diff = float(np.linalg.norm(rs.x[-1, 0:3] - rf.x[-1, 0:3]))
        # the cold plan was timed with the compiled replay; with scipy's it would take ts - tc more
        print(f"| {e.name} | {1e3 * ts:.2f} | {1e3 * tc:.2f} | {ts / tc:.1f}x | {diff:.1e} | {1e3 * t_plan:.1f} | "
              f"{100 * ts / (t_plan - tc + ts):.0f} % -> {100 * tc / t_plan:.0f} % |")
    print(f"\nmedian ratio scipy / compiled: {statistics.median(ratios):.1f}x")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer N values")
    ap.add_argument("--against", type=Path, default=None,
                    help="a checkout (e.g. a git worktree of the previous main) to time the single-rope plans against, in the same run")
    ap.add_argument("--against-mode", choices=sorted(SPEED_MODES), default="interpreted",
                    help="how --against runs this tree: "
                         + "; ".join(f"{k}: {v}" for k, v in SPEED_MODES.items()))
    ap.add_argument("--against-only", action="store_true", help="only the --against table")
    ap.add_argument("--authors", default=str(ROOT / "configs" / "experiments-authors.toml"))
    ap.add_argument("--experiments", default=str(ROOT / "configs" / "experiments.toml"))
    ap.add_argument("--plain", default=str(ROOT / "configs" / "paper.toml"))
    ap.add_argument("--solvers", action="store_true",
                    help="the paper's jumps also with compiled IPOPT and compiled fatrop (table 1b)")
    a = ap.parse_args()
    facts = tomllib.loads(FACTS.read_text()) if FACTS.exists() else {}
    if a.against is not None:
        speed_against(a.against, Path(a.experiments), mode=a.against_mode)
        if a.against_only:
            return
    authors_table(Path(a.authors))
    cfg = _interpreted(load_config(a.experiments))
    plain = _interpreted(load_config(a.plain))
    other = "collocation" if cfg.ocp.transcription == "shooting" else "shooting"
    alt = with_transcription(cfg, other, degree=plain.ocp.degree)
    meds = {c.ocp.transcription: jumps_table(c, make_planner(c), facts) for c in (cfg, alt)}
    if a.solvers:
        for solver in ("ipopt", "fatrop"):
            c = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver=solver, compiled=True))
            pl = make_planner(c)
            pl.plan(c.experiments[0].p0_m, c.experiments[0].target_m, 0.7)  # compiles or loads, untimed
            if solver == "fatrop":
                for far in (False, True):
                    if pl.solver.layout(far) is not None:
                        pl.solver.fatrop_solver("warm", None, far)
            print(f"\n### {solver}, compiled (table 1b)")
            jumps_table(c, pl, facts)
    replay_table(cfg, make_planner(cfg))
    a_, b_ = meds[cfg.ocp.transcription], meds[other]
    print(f"\n## {transcription_label(cfg.ocp)} (the config's) against {transcription_label(alt.ocp)}, same run\n")
    print("| median | " + " | ".join(("cold plan", "cold IPOPT", "warm plan", "warm IPOPT")) + " |")
    print("|---|---|---|---|---|")
    print(f"| {cfg.ocp.transcription} [ms] | " + " | ".join(f"{1e3 * v:.1f}" for v in a_) + " |")
    print(f"| {other} [ms] | " + " | ".join(f"{1e3 * v:.1f}" for v in b_) + " |")
    print("| speed-up | " + " | ".join(f"{y / x:.2f}x" for x, y in zip(a_, b_)) + " |")
    print("\ngoals (issue 2): cold <= 50 ms, warm <= 20 ms per jump, replay error <= 1 mm")
    table_ii(plain, [10, 20, 30, 60] if not a.quick else [30], 500, [2.5, 0.05, -20.46])


if __name__ == "__main__":
    main()
