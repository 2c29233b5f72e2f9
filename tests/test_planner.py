"""The jump planner on the paper's jumps: solved, verified, bounds respected, CLI round trip."""

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from clio_reach.config import load_config, make_planner
from clio_reach.jump.simulate import replay_plan

from .conftest import ROOT


@pytest.fixture(scope="module")
def experiments():
    cfg = load_config(ROOT / "configs" / "experiments.toml")
    return cfg, make_planner(cfg)


@pytest.fixture(scope="module")
def plans(experiments):
    cfg, planner = experiments
    return {e.name: planner.plan(e.p0_m, e.target_m, 0.7) for e in cfg.experiments}


def test_the_five_paper_jumps_are_verified(plans):
    for name, plan in plans.items():
        assert plan.status == "verified", (name, plan.reason)
        assert plan.replay.final_error_m <= 1e-3, name


def test_every_plan_respects_friction_cone_and_bounds(plans, experiments):
    cfg, _ = experiments
    for name, plan in plans.items():
        assert plan.fun_N >= -1e-9
        assert abs(plan.fut_N) <= 0.7 * plan.fun_N + 1e-6, name
        assert math.hypot(plan.fun_N, plan.fut_N) <= cfg.robot.fu_max_N + 1e-6
        assert np.all(plan.fr_N <= 1e-9) and np.all(plan.fr_N >= -cfg.robot.fr_max_N - 1e-9)
        assert cfg.ocp.tf_min_s - 1e-9 <= plan.tf_s <= cfg.ocp.tf_max_s + 1e-9
        assert plan.replay.min_clearance_m >= -1e-3 and plan.replay.max_z_m <= 1e-3


@pytest.mark.parametrize("name", ["exp2", "exp3", "exp4"])
def test_tf_within_15_percent_of_table_III(plans, facts, name):
    ref = {e["name"]: e for e in facts["table_III"]}[name]
    assert plans[name].tf_s == pytest.approx(ref["tf_s"], rel=0.15)


@pytest.mark.xfail(strict=True, reason="exp1 needs the full push (|Fu| = 1000 N at the friction "
                   "limit) in this model and lands at tf = 3.79 s; Table III reports 3.12 s with "
                   "|Fu| = 373 N, which this model cannot reach (see issue 2's closing note)")
def test_tf_of_exp1_within_15_percent_of_table_III(plans, facts):
    ref = {e["name"]: e for e in facts["table_III"]}["exp1"]
    assert plans["exp1"].tf_s == pytest.approx(ref["tf_s"], rel=0.15)


def test_shooting_and_collocation_plan_the_same_jumps(plans, experiments):
    """The two transcriptions of the same OCP find the same optimum on the paper's jumps."""
    cfg, _ = experiments
    other = "collocation" if cfg.ocp.transcription == "shooting" else "shooting"
    alt = make_planner(dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, transcription=other, degree=2)))
    for e in cfg.experiments:
        a, b = plans[e.name], alt.plan(e.p0_m, e.target_m, 0.7)
        assert a.verified and b.verified, (e.name, a.reason, b.reason)
        assert a.tf_s == pytest.approx(b.tf_s, rel=1e-3), e.name
        assert a.replay.winch_energy_J == pytest.approx(b.replay.winch_energy_J, rel=1e-2), e.name
        assert a.fun_N == pytest.approx(b.fun_N, rel=1e-3, abs=1e-2), e.name


def test_more_rk4_steps_per_interval_replay_closer(experiments):
    """Shooting's model error is RK4's: two steps per interval land ~16x closer on the replay."""
    cfg, _ = experiments
    errs = []
    for m in (1, 2):
        c = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, transcription="shooting", substeps=m))
        plan = make_planner(c).plan(cfg.p0_m, [2.6, 2.73, -20.46], 0.7)
        assert plan.verified, plan.reason
        errs.append(plan.replay.final_error_m)
    assert errs[1] < errs[0] / 4, errs


def test_cold_solve_from_the_linearised_guess_converges(experiments):
    cfg, planner = experiments
    e = {x.name: x for x in cfg.experiments}["exp2"]
    plan = planner.plan(e.p0_m, e.target_m, 0.7, try_cold=True)
    assert plan.warm_start == "cold" and plan.attempts == 1 and plan.verified


def test_warm_start_with_duals_takes_fewer_iterations(experiments):
    cfg, planner = experiments
    p0 = cfg.p0_m
    # the neighbour on the free side of Exp. 2: (2.5, 0.3, -20.46) lies 11 cm inside the pillar,
    # which the landing rule only lets the path enter within the landing radius: another jump
    base = planner.plan(p0, [2.5, 0.05, -20.46], 0.7)
    warm = planner.plan(p0, [2.5, -0.2, -20.46], 0.7, warm=base.solution, try_cold=False)
    cold = planner.plan(p0, [2.5, -0.2, -20.46], 0.7)
    assert warm.verified and cold.verified
    assert warm.iterations < cold.iterations
    assert warm.tf_s == pytest.approx(cold.tf_s, rel=1e-4)


def test_solve_json_round_trips_through_the_replay(tmp_path):
    cmd = [sys.executable, "-m", "clio_reach.cli", "solve", "--config", str(ROOT / "configs" / "experiments.toml"),
           "--target", "2.5", "0.05", "-20.46", "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    for key in ("status", "solver_status", "tf_s", "fun_N", "fut_N", "kf_J", "winch_energy_J",
                "winch_motor_J", "winch_brake_J", "winch_effort", "final_error_m", "iterations",
                "solve_time_s", "p0_m", "target_m", "mu", "normal", "tangent", "impulse_model",
                "tth_s", "mass_kg", "fr_N"):
        assert key in d
    assert d["status"] == "verified"
    cfg = load_config(ROOT / "configs" / "experiments.toml")
    rep = replay_plan(d, cfg.scene, cfg.robot)
    assert rep.final_error_m == pytest.approx(d["final_error_m"], abs=1e-6)
    assert rep.final_error_m < 1e-3
    assert rep.winch_energy_J == pytest.approx(d["winch_energy_J"], rel=1e-6)


def test_gaussian_impulse_model_plans_verify():
    cfg = load_config(ROOT / "configs" / "experiments.toml")
    cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, impulse_model="gaussian", n_intervals=15))
    plan = make_planner(cfg).plan(cfg.p0_m, [2.5, 0.05, -20.46], 0.7)
    assert plan.verified, plan.reason
    assert plan.impulse_model == "gaussian"


def test_bad_solve_input_exits_2_without_traceback(tmp_path):
    cmd = [sys.executable, "-m", "clio_reach.cli", "solve", "--config", str(ROOT / "configs" / "paper.toml"),
           "--target", "-1", "0", "-12"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert out.returncode == 2
    assert "behind the wall" in out.stderr and "Traceback" not in out.stderr


def test_planned_path_of_a_shooting_plan_follows_the_replay_between_nodes(plans, experiments):
    """The planned path between the 31 nodes of a shooting plan (cubic Hermite on the nodes'
    positions and velocities) stays within 1 mm of the replay, also where Fr switches."""
    from clio_reach.fullbody.validate import planned_path

    cfg, _ = experiments
    assert cfg.ocp.transcription == "shooting"
    d = plans["first"].as_dict()
    path = planned_path(d)
    rep = plans["first"].replay
    err = np.linalg.norm(path(rep.t_s) - rep.x[:, 0:3], axis=1)
    assert err.max() < 1e-3, err.max()


def test_far_variant_is_the_full_nlp_without_the_landing_rows():
    """Targets farther than the landing radius from every plane solve the far variant of the NLP
    (solver.JumpSolver): its rows are the full NLP's far rows, with the same values there (the
    relaxation is zero that far from every surface), and a far target's plan is that of the
    full NLP, its multipliers in the full layout."""
    import casadi as ca

    cfg = load_config(ROOT / "configs" / "paper.toml")
    planner = make_planner(cfg)
    js = planner.solver
    full, far = js.tr, js.far_transcription()
    assert far.n_g == int(full.far_rows.sum()) < full.n_g and far.n_w == full.n_w
    assert np.array_equal(far.lbg_base, full.lbg_base[full.far_rows])
    p0, pf = np.asarray(cfg.p0_m), np.array([0.754, 1.0, -12.0])
    frame = planner.frame(p0)
    pvec = js.parameters(p0, pf, 0.7, frame.normal, frame.tangent, planner.thresholds(p0, pf), "hard")
    assert not js.landing_needed(pvec)
    rng = np.random.default_rng(1)
    x = rng.normal(size=full.n_w)
    g_full = ca.Function("g", [full.nlp["x"], full.nlp["p"]], [full.nlp["g"]])(x, pvec)
    g_far = ca.Function("g", [far.nlp["x"], far.nlp["p"]], [far.nlp["g"]])(x, pvec)
    assert np.allclose(np.asarray(g_full).ravel()[full.far_rows], np.asarray(g_far).ravel(), atol=1e-12)
    near = pvec.copy()
    near[3] = 0.25  # 0.25 m from the wall: within the landing radius
    assert js.landing_needed(near)
    plan = planner.plan(p0, pf, 0.7)
    assert plan.verified and plan.solution.lam_g.shape == (full.n_g,)
    assert np.all(plan.solution.lam_g[~full.far_rows] == 0.0)
    js.landing_needed = lambda p: True  # the full NLP for the same target: the same plan
    ref = planner.plan(p0, pf, 0.7)
    assert ref.verified and ref.tf_s == pytest.approx(plan.tf_s, rel=1e-6)


def test_the_tangent_of_the_solution_path_predicts_the_next_plan():
    """JumpSolver.path_tangent (the KKT sensitivity wrt the target): for a target moved by 2 cm
    its predicted plan lies much closer to the re-solved one than the old plan does (first
    order: the error is second order in the step), and a chain step of 1 m from the tangent
    with the precise warm options converges in fewer iterations than from the plan itself."""
    cfg = load_config(ROOT / "configs" / "paper.toml")
    planner = make_planner(cfg)
    js = planner.solver
    p0 = np.asarray(cfg.p0_m)
    frame = planner.frame(p0)

    def pv(pf):
        return js.parameters(p0, pf, 0.7, frame.normal, frame.tangent, planner.thresholds(p0, pf), "hard")

    pa = np.array([0.754, 0.0, -14.0])
    a = planner.plan(p0, pa, 0.7)
    assert a.verified
    start = (a.solution.w, a.solution.lam_x, a.solution.lam_g)
    for step, factor in ((np.array([0.0, 0.0, -0.02]), 0.1), (np.array([0.0, 0.0, -1.0]), None)):
        pred = js.path_tangent(pv(pa), start, pv(pa + step))
        assert pred is not None and pred[0].shape == a.solution.w.shape and pred[2].shape == a.solution.lam_g.shape
        if factor is not None:
            b = planner.plan(p0, pa + step, 0.7, warm=a.solution, try_cold=False)
            assert b.verified
            assert np.linalg.norm(pred[0] - b.solution.w) < factor * np.linalg.norm(a.solution.w - b.solution.w)
        else:
            plain = js.solve(pv(pa + step), "hard", *start)
            tangent = js.solve(pv(pa + step), "hard", *pred, precise=True)
            assert plain.success and tangent.success
            assert tangent.iterations < plain.iterations
            assert float(tangent.w[js.tr.idx_tf]) == pytest.approx(float(plain.w[js.tr.idx_tf]), rel=1e-6)


def test_the_kkt_tangent_is_exact_on_a_regular_system_and_none_on_a_singular_one():
    """jump/sensitivity.tangent on two small NLPs: min x^2 + y^2 s.t. x + y = p has the path
    x = y = p/2 (tangent dp/2 each, multiplier -p, so dlam = -dp); with f = 0 the KKT system
    [[0, 0, 1], [0, 0, 1], [1, 1, 0]] is singular: no tangent.  (The BLAS errors that scipy's
    SuperLU printed on the singular systems of wall sweeps are checked by benchmarks/bench_sweep.py
    --ropes' output: 0 lines now, 45 before.)"""
    import casadi as ca

    from clio_reach.jump.sensitivity import kkt_functions, tangent

    w, p = ca.SX.sym("w", 2), ca.SX.sym("p", 1)
    inf = np.full(2, np.inf)
    args = dict(lbg=np.zeros(1), ubg=np.zeros(1), lbw=-inf, ubw=inf)
    regular = kkt_functions({"x": w, "p": p, "f": ca.sumsqr(w), "g": w[0] + w[1] - p})
    dw, dlam_g, dlam_x = tangent(regular, np.array([0.5, 0.5]), np.array([1.0]), np.array([-1.0]),
                                 np.zeros(2), np.array([0.2]), **args)
    assert np.allclose(dw, [0.1, 0.1], atol=1e-12) and np.allclose(dlam_g, [-0.2], atol=1e-12)
    assert np.allclose(dlam_x, 0.0)
    singular = kkt_functions({"x": w, "p": p, "f": 0 * w[0], "g": w[0] + w[1] - p})
    assert tangent(singular, np.array([0.5, 0.5]), np.array([1.0]), np.array([0.0]), np.zeros(2),
                   np.array([0.2]), **args) is None


def test_every_option_set_is_built_once_and_reused():
    """JumpSolver builds an IPOPT solver per option set once (ece8254 stored them under the NLP's
    cache key instead, so every solve built its solver again: ~35 ms each, more than a warm
    solve's iterations)."""
    cfg = load_config(ROOT / "configs" / "paper.toml")
    cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver="ipopt"))   # IPOPT's option sets
    planner = make_planner(cfg)
    js = planner.solver
    p0, pf = np.asarray(cfg.p0_m), np.array([0.754, 1.0, -12.0])
    frame = planner.frame(p0)
    pvec = js.parameters(p0, pf, 0.7, frame.normal, frame.tangent, planner.thresholds(p0, pf), "hard")
    w0 = dict(planner.cold_starts(p0, pf, frame, 0.7))["cold"]()
    first = js.solve(pvec, "hard", w0)
    built = dict(js._solvers)
    assert None not in built and (False, None, True, False) in built
    again = js.solve(pvec, "hard", w0)
    warm = js.solve(pvec, "hard", first.w, first.lam_x, first.lam_g, max_iter=40)
    assert again.iterations == first.iterations and warm.success
    assert js._solvers[(False, None, True, False)] is built[(False, None, True, False)]
    assert js.solver(True, 40, True) is js._solvers[(True, 40, True, False)]
    assert len(js._solvers) == len(built) + 1      # the warm option set, nothing else
