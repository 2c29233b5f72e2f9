"""The authors' stored two-rope jump (issue 33) posed as data, configs/two-ropes-authors.toml, against
their solution (tests/data/authors-two-rope-jump.toml: a copy of the reference beside the checkout,
test_matlab2.mat of mfocchi/climbingrobot_matlab_optimization); and the keys it takes,
ocp.terminal_tol_m and weights.w_dFr (docs/authors-two-rope-jump.md)."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest
from click.testing import CliRunner

from clio_reach.cli import main
from clio_reach.config import load_config, make_planner
from clio_reach.jump.planner import replay_and_verify
from clio_reach.jump.simulate import replay_plan

from .conftest import ROOT

CONFIG = ROOT / "configs" / "two-ropes-authors.toml"
REF = tomllib.loads((ROOT / "tests" / "data" / "authors-two-rope-jump.toml").read_text())
THEIR_SLACK_M = 0.02  # their constraints.m: fixed_slack = 0.02, |p(tf) - pf| <= fixed_slack


@pytest.fixture(scope="module")
def cfg():
    return load_config(CONFIG)


def their_plan() -> dict:
    """Their stored plan as a plan dict (solve --json's keys): the 29 acting knots of each rope
    (the 30th acts on no interval), the push in the world frame, the box pulse on [0, Tth]."""
    s, pb = REF["solution"], REF["problem"]
    fr = [s["fr_left_N"][:-1], s["fr_right_N"][:-1]]
    return {"p0_m": pb["p0_m"], "target_m": pb["pf_m"], "normal": [1.0, 0.0, 0.0], "tangent": [0.0, 1.0, 0.0],
            "fun_N": s["fleg_N"][0], "fut_N": s["fleg_N"][1], "fub_N": s["fleg_N"][2], "tf_s": s["tf_s"],
            "fr_N": fr[0], "fr_ropes_N": fr, "impulse_model": "box", "push_frame": "surface"}


def push_world_N(plan) -> np.ndarray:
    n, t = np.asarray(plan.normal, float), np.asarray(plan.tangent, float)
    return plan.fun_N * n + plan.fut_N * t + plan.fub_N * np.cross(n, t)


def sum_diff_fr_N(fr) -> float:
    """Their cost: sum(diff(Fr)) per rope, summed [N]."""
    return float(np.sum(np.diff(np.asarray(fr, float), axis=1)))


def plan_and_replay(c):
    e = c.experiments[0]
    plan = make_planner(c).plan(e.p0_m, e.target_m, c.sweep.mu[0])
    rep = replay_plan(plan.as_dict(), c.scene, c.robot, plan.thresholds_m, integrator="scipy")
    return plan, rep


@pytest.fixture(scope="module")
def ours(cfg):
    return plan_and_replay(cfg)


def test_the_config_poses_their_jump(cfg):
    pb = REF["problem"]
    e = cfg.experiments[0]
    r = cfg.robot
    assert [list(a.position_m) for a in r.ropes] == pb["anchors_m"]
    assert r.mass_kg == pb["mass_kg"] and r.fu_max_N == pb["fleg_max_N"] and r.tth_s == pb["tth_s"]
    assert all((a.fr_min_N, a.fr_max_N) == (pb["fr_min_N"], pb["fr_max_N"]) for a in r.ropes)
    assert list(e.p0_m) == pb["p0_m"] and list(e.target_m) == pb["pf_m"] and cfg.sweep.mu[0] == pb["mu"]
    assert cfg.ocp.n_intervals == pb["n_knots"] and (r.push, cfg.ocp.impulse_model) == ("3d", "box")
    assert cfg.ocp.terminal_tol_m == THEIR_SLACK_M and cfg.ocp.mid_jump_clearance_m == 1.0
    w = cfg.weights
    assert (w.w_t, w.w_E, w.w_Fr, w.w_dFr) == (0.0, 0.0, 0.0, 1.0)


def test_their_plan_lands_3_cm_off_on_an_exact_replay_and_is_not_verified(cfg):
    """Their coarse single shooting (RK4, 4 steps per knot) lands within their 2 cm slack; the
    plan's exact replay lands 3.2 cm from pf (the reference's DOP853 figure), 1.2 cm outside
    the ball: clio-reach's rule does not verify it."""
    plan = their_plan()
    rep = replay_plan(plan, cfg.scene, cfg.robot, integrator="scipy")
    miss = float(np.linalg.norm(rep.x[-1, 0:3] - REF["problem"]["pf_m"]))
    assert miss == pytest.approx(0.0322, abs=5e-4)
    assert rep.winch_energy_J == pytest.approx(252.3, abs=0.1) and rep.kf_J == pytest.approx(40.6, abs=0.1)
    assert rep.mid_wall_distance_m == pytest.approx(1.01, abs=0.01)
    _, status, why = replay_and_verify(plan, cfg.scene, cfg.robot, cfg.checks, cfg.ocp, np.zeros(1))
    assert status == "unverified" and "land" in why, why


def test_clio_reach_plans_their_jump_and_the_replay_verifies(cfg, ours):
    plan, rep = ours
    pf = np.asarray(REF["problem"]["pf_m"], float)
    tol, verify_tol = cfg.ocp.terminal_tol_m, cfg.checks.verify_tol_m
    assert plan.status == "verified", plan.reason
    assert np.linalg.norm(plan.path_m[-1] - pf) <= tol + 1e-6         # the plan lands in the ball
    assert np.linalg.norm(rep.x[-1, 0:3] - pf) <= tol + verify_tol      # and so does the exact replay
    assert np.linalg.norm(rep.x[-1, 0:3] - plan.path_m[-1]) <= 1e-3    # the transcription's own error
    assert rep.mid_wall_distance_m >= cfg.ocp.mid_jump_clearance_m - cfg.checks.violation_tol_m
    assert np.linalg.norm(push_world_N(plan)) <= cfg.robot.fu_max_N + 1e-6
    # their cost's optimum: each rope's last winch force at -Fr_max, its first at -Fr_min, as theirs
    best = -sum(a.fr_max_N - a.fr_min_N for a in cfg.robot.ropes)
    assert sum_diff_fr_N(plan.fr_N) == pytest.approx(best, abs=1e-3)
    assert REF["solution"]["cost"] == pytest.approx(best)
    # the cost leaves tf free between the box pulse's bound and the landing: IPOPT's optimum
    # (about 1.86 s) lies within half their tf of theirs (1.368 s); see the tie-broken test below
    tf_them = REF["solution"]["tf_s"]
    assert cfg.ocp.tf_min_s <= plan.tf_s <= 1.5 * tf_them
    assert rep.winch_energy_J == pytest.approx(252.3, rel=0.3)


def test_the_fastest_of_their_optima_is_near_theirs(cfg):
    """Their cost with a small weight on tf (w_t = 1e-3 1/s, a tie-break): the same optimal
    value of their cost; tf and |F_leg| within 10 % of theirs (the push has its own interval, so
    tf is free below N*Tth), the winch energy within 30 %.  K(tf) is not theirs: this plan lands
    faster (about 76 J against their 41 J; docs/authors-two-rope-jump.md)."""
    c = dataclasses.replace(cfg, weights=dataclasses.replace(cfg.weights, w_t=1e-3))
    plan, rep = plan_and_replay(c)
    assert plan.status == "verified", plan.reason
    assert sum_diff_fr_N(plan.fr_N) == pytest.approx(REF["solution"]["cost"], abs=1e-3)
    them = replay_plan(their_plan(), cfg.scene, cfg.robot, integrator="scipy")
    assert plan.tf_s == pytest.approx(REF["solution"]["tf_s"], rel=0.1)
    assert np.linalg.norm(push_world_N(plan)) == pytest.approx(np.linalg.norm(REF["solution"]["fleg_N"]), rel=0.1)
    assert rep.winch_energy_J == pytest.approx(them.winch_energy_J, rel=0.3)
    assert them.kf_J < rep.kf_J < 3 * them.kf_J
    assert rep.mid_wall_distance_m >= c.ocp.mid_jump_clearance_m - c.checks.violation_tol_m


# --- the keys -------------------------------------------------------------------------------------


def test_the_terminal_tolerance_bounds_the_distance_row(cfg):
    js = make_planner(cfg).solver
    g, tol = js.tr.g_terminal, cfg.ocp.terminal_tol_m
    lbg, ubg = js.bounds_g("hard")
    assert np.all(lbg[g] == -np.inf) and np.all(ubg[g] == np.inf)
    assert lbg[g.stop] == -np.inf and ubg[g.stop] == pytest.approx(tol**2)
    lbg, ubg = js.bounds_g("miss")      # the miss distance: no terminal row
    assert np.all(lbg[g.start:g.stop + 1] == -np.inf) and np.all(ubg[g.start:g.stop + 1] == np.inf)
    w = np.zeros(js.tr.n_w)
    pf = np.asarray(cfg.experiments[0].target_m, float)
    for d, miss in ((0.015, 0.0), (0.05, 0.03)):  # the planned miss: the distance from the ball
        w[js.tr.idx_states[-1, 0:3]] = pf + [0.0, d, 0.0]
        assert js.miss_m(w, pf) == pytest.approx(miss)


def test_w_dFr_is_the_sum_of_the_winch_force_differences(cfg):
    js = make_planner(cfg).solver
    e = cfg.experiments[0]
    pvec = js.parameters(np.array(e.p0_m), np.array(e.target_m), 0.8, [1, 0, 0], [0, 1, 0], np.zeros(1), "hard")
    f = js.tr.nlp["f"]
    import casadi as ca

    fn = ca.Function("f", [js.tr.nlp["x"], js.tr.nlp["p"]], [f])
    rng = np.random.default_rng(3)
    for _ in range(3):
        w = rng.uniform(-1.0, 0.0, js.tr.n_w)
        fr = w[js.tr.idx_fr] * js.tr.force_scale_fr[:, None]
        assert float(fn(w, pvec)) == pytest.approx(cfg.weights.w_dFr * sum_diff_fr_N(fr), rel=1e-12, abs=1e-9)


def test_w_dFr_keeps_the_stage_wise_layout(cfg):
    """Its two terms are each of one stage (the first and the last control interval), so that
    fatrop can solve the NLP: stage_layout raises NotStageWise on a term coupling two stages."""
    from clio_reach.jump.stages import stage_layout

    tr = make_planner(cfg).solver.tr
    stage_layout(tr)
    off = make_planner(dataclasses.replace(cfg, weights=dataclasses.replace(cfg.weights, w_dFr=0.0))).solver.tr
    assert len(tr.cost_terms) == len(off.cost_terms) + 2


def test_the_keys_at_zero_are_todays_config():
    base = load_config(ROOT / "configs" / "two-ropes.toml")
    text = (ROOT / "configs" / "two-ropes.toml").read_text()
    text = text.replace("[ocp]\n", "[ocp]\nterminal_tol_m = 0.0\n").replace("[checks]\n", "[weights]\nw_dFr = 0.0\n\n[checks]\n")
    from clio_reach.config import load_config_text

    given = load_config_text(text, "two-ropes")
    assert (given.ocp, given.weights) == (base.ocp, base.weights)
    assert given.result_hash() == base.result_hash() and given.legacy_result_hash() == base.legacy_result_hash()


@pytest.mark.parametrize("section, key, value, allowed", [
    ("ocp", "terminal_tol_m", "-0.01", ">= 0"), ("ocp", "terminal_tol_m", "20.0", "<= 10 [m]"),
    ("ocp", "terminal_tol_m", '"2 cm"', "a number"), ("weights", "w_dFr", "-1.0", ">= 0"),
    ("weights", "w_dFr", "true", "a number")])
def test_a_bad_value_of_a_key_is_one_line_exit_2(tmp_path, section, key, value, allowed):
    text = CONFIG.read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith(f"{key} =")]
    text = "\n".join(lines).replace(f"[{section}]", f"[{section}]\n{key} = {value}", 1)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    result = CliRunner().invoke(main, ["solve", "--config", str(p), "--experiment", "authors_two_rope_jump"])
    assert result.exit_code == 2, result.output
    out = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(out) == 1 and f"{section}.{key}" in out[0] and allowed in out[0], result.output
    assert "Traceback" not in result.output


def test_their_lift_off_needs_the_leg_to_reach_half_a_metre(tmp_path):
    """p0 is 0.5 m out of the wall: without robot.leg.reach_m = 0.5 (the default reach is
    0.4 m) the lift-off point is refused, naming it."""
    p = tmp_path / "short-leg.toml"
    p.write_text("\n".join(ln for ln in CONFIG.read_text().splitlines() if not ln.startswith("reach_m")))
    result = CliRunner().invoke(main, ["solve", "--config", str(p), "--experiment", "authors_two_rope_jump"])
    assert result.exit_code == 2, result.output
    out = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(out) == 1 and "jump.p0_m" in out[0] and "leg_reach_m = 0.4" in out[0], result.output
