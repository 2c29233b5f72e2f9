"""The push in its own control interval (issue 33): for a pulse on [0, Tth] (box, gaussian) the
first control interval is exactly [0, Tth] and the N others share [Tth, tf], so tf is no longer
held at N Tth (1.5 s for configs/two-ropes.toml); a plan carries its grid (``t_controls_s``), the
replays, the guesses, the warm starts and the full-body controller follow it, and a plan without
it (made before) replays on N equal intervals of [0, tf] as it did."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from click.testing import CliRunner

from clio_reach.config import load_config, make_planner
from clio_reach.jump.fast_replay import segments
from clio_reach.jump.ocp import control_times_s, n_controls
from clio_reach.jump.plan_check import check_plan, plan_controls_s
from clio_reach.jump.simulate import replay_plan, rollout, verify

from .conftest import ROOT

OLD_PLAN = ROOT / "tests" / "data" / "two_ropes_plan_before_push_stage.json"


@pytest.fixture(scope="module")
def cfg():
    return load_config(ROOT / "configs" / "two-ropes.toml")


@pytest.fixture(scope="module")
def planner(cfg):
    return make_planner(cfg)


@pytest.fixture(scope="module")
def short_jump(cfg, planner):
    """A short two-rope jump whose old plan sat at tf = N Tth = 1.5 s (tests/data's old plan)."""
    return planner.plan(cfg.p0_m, (0.24, 2.0, -6.0), 0.8)


def test_the_grid_is_the_push_and_n_equal_intervals_after_it():
    t = control_times_s("box", 4, 0.05, 1.05)
    assert t.tolist() == [0.0, 0.05, 0.3, 0.55, 0.8, 1.05]
    assert control_times_s("gaussian", 4, 0.05, 1.05).tolist() == t.tolist()
    for pulse in ("dirac", "gaussian_fraction"):  # no push interval of its own: N equal intervals, as before
        assert control_times_s(pulse, 4, 0.05, 1.0).tolist() == np.linspace(0.0, 1.0, 5).tolist()
    assert [n_controls(p, 30) for p in ("box", "gaussian", "dirac", "gaussian_fraction")] == [31, 31, 30, 30]
    # the replay's segments: the push is segment 0 (control 0, push on), then the N intervals
    segs = segments(t, "box", 0.05)
    assert [(a, b, k, on) for a, b, k, on in segs][:2] == [(0.0, 0.05, 0, True), (0.05, 0.3, 1, False)]
    assert [s[2] for s in segs] == [0, 1, 2, 3, 4] and not any(s[3] for s in segs[1:])


def test_the_nlp_grid_is_the_plan_grid(cfg, planner):
    tr = planner.solver.tr
    assert tr.idx_fr.shape == (2, 31)
    for tf in (0.4, 1.5, 3.0):
        ends = np.asarray(tr.node_time(tf)).ravel()[tr.boundary_nodes]
        np.testing.assert_allclose(ends, tr.control_times_s(tf), rtol=0, atol=1e-12)
        assert tr.control_times_s(tf)[1] == cfg.robot.tth_s


def test_a_box_jump_below_n_tth_is_planned_and_its_replay_verifies(cfg, short_jump):
    plan = short_jump
    assert plan.status == "verified", plan.reason
    n_tth = cfg.ocp.n_intervals * cfg.robot.tth_s
    assert plan.tf_s < n_tth - 0.3, f"tf = {plan.tf_s} s: the bound N Tth = {n_tth} s still holds it"
    d = plan.as_dict()
    assert len(d["t_controls_s"]) == 32 and d["t_controls_s"][:2] == [0.0, cfg.robot.tth_s]
    assert d["t_controls_s"][-1] == d["tf_s"] and len(d["fr_N"]) == 31
    d = json.loads(json.dumps(d))  # as `solve --json` writes it
    for integrator in ("auto", "scipy"):
        rep = replay_plan(d, cfg.scene, cfg.robot, plan.thresholds_m, integrator=integrator)
        ok, why = verify(rep, cfg.checks.verify_tol_m, anchor_margin_m=cfg.ocp.anchor_margin_m,
                         l_min_m=cfg.ocp.l_min_m)
        assert ok, (integrator, why)
        assert rep.final_error_m < 1e-4
    # the grid is the plan's: replayed on N + 1 equal intervals instead, the same controls land
    # 1.8 cm off (measured), the right grid 2e-7 m
    wrong = dict(d, t_controls_s=[])
    assert replay_plan(wrong, cfg.scene, cfg.robot, plan.thresholds_m).final_error_m > 3e-3


def test_a_plan_made_before_replays_on_its_equal_grid_and_verifies(cfg):
    """tests/data's plan was made by the code before the push had its own interval (branch ocp,
    `clio-reach solve --config configs/two-ropes.toml --target 0.24 2.0 -6.0 --json`): 30
    controls on N equal intervals of [0, tf], the push inside the first, tf held at 1.5 s."""
    old = json.loads(OLD_PLAN.read_text())
    assert "t_controls_s" not in old and len(old["fr_N"]) == 30 and old["tf_s"] == pytest.approx(1.5)
    np.testing.assert_array_equal(plan_controls_s(old), np.linspace(0.0, old["tf_s"], 31))
    check_plan(old)
    rep = replay_plan(old, cfg.scene, cfg.robot, old["thresholds_m"])
    ok, why = verify(rep, cfg.checks.verify_tol_m, anchor_margin_m=cfg.ocp.anchor_margin_m, l_min_m=cfg.ocp.l_min_m)
    assert ok, why
    assert rep.final_error_m == pytest.approx(old["final_error_m"], abs=1e-6)  # as the old code replayed it
    # the equal grid given explicitly is the same replay, to the bit
    same = replay_plan(dict(old, t_controls_s=np.linspace(0.0, old["tf_s"], 31).tolist()), cfg.scene, cfg.robot,
                       old["thresholds_m"])
    np.testing.assert_array_equal(same.x, rep.x)


def test_rollout_follows_the_grid_it_is_given(cfg):
    p0, params = np.asarray(cfg.p0_m, float), cfg.robot
    fr = np.array([[-90.0, -10.0, -50.0], [-10.0, -90.0, -50.0]])
    push = np.array([200.0, 50.0, 0.0])
    kw = dict(stop_at_wall=False)
    t_eq, y_eq, _ = rollout(p0, push, fr, 0.9, params, "box", **kw)
    t_ex, y_ex, _ = rollout(p0, push, fr, 0.9, params, "box", t_controls_s=np.linspace(0.0, 0.9, 4), **kw)
    np.testing.assert_array_equal(y_eq, y_ex)
    t_ps, y_ps, _ = rollout(p0, push, fr, 0.9, params, "box", t_controls_s=[0.0, 0.05, 0.475, 0.9], **kw)
    assert 0.05 in t_ps and not np.allclose(y_ps[-1, 0:3], y_eq[-1, 0:3], atol=1e-3)


def test_the_plan_check_refuses_a_grid_that_does_not_fit(cfg):
    from clio_reach.errors import InputError

    old = json.loads(OLD_PLAN.read_text())
    good = np.linspace(0.0, old["tf_s"], 31).tolist()
    assert check_plan(dict(old, t_controls_s=good))["t_controls_s"].tolist() == good
    for bad in (good[:-1], good[::-1], [0.0] + good[2:] + [old["tf_s"] + 0.5], "0 0.1"):
        with pytest.raises(InputError) as exc:
            check_plan(dict(old, t_controls_s=bad))
        assert exc.value.field.startswith("plan.t_controls_s")


def test_the_full_body_controller_follows_the_plan_grid():
    from clio_reach.fullbody.controller import fr_at

    plan = {"fr_N": [-1.0, -2.0, -3.0], "tf_s": 1.05, "t_controls_s": [0.0, 0.05, 0.55, 1.05]}
    assert [fr_at(plan, t) for t in (-0.1, 0.0, 0.049, 0.05, 0.3, 0.56, 1.05, 2.0)] == \
        [-1.0, -1.0, -1.0, -2.0, -2.0, -3.0, -3.0, -3.0]
    old = {"fr_N": [-1.0, -2.0, -3.0], "tf_s": 1.05}   # before: three equal intervals
    assert [fr_at(old, t) for t in (0.049, 0.3, 0.36, 0.71)] == [-1.0, -1.0, -2.0, -3.0]


def test_a_warm_start_moves_between_grids_push_to_push(cfg, planner, short_jump):
    from clio_reach.jump.pipeline import resample

    screen_cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, n_intervals=10))
    screen = make_planner(screen_cfg)
    w = resample(planner, screen, short_jump.solution.w)
    u, src = screen.solver.unpack(w), planner.solver.unpack(short_jump.solution.w)
    assert u["fr_N"].shape == (2, 11) and u["tf_s"] == src["tf_s"]
    np.testing.assert_array_equal(u["fr_N"][:, 0], src["fr_N"][:, 0])   # the push's winch forces
    # each screen interval takes the fine interval at its middle
    mids = 0.5 * (u["t_controls_s"][1:] + u["t_controls_s"][:-1])
    k = np.searchsorted(src["t_controls_s"], mids, side="right") - 1
    np.testing.assert_array_equal(u["fr_N"], src["fr_N"][:, k])


def test_tf_min_is_bounded_by_the_push_not_by_n_tth(small_config):
    from clio_reach.cli import main

    ok = small_config("").read_text().replace("[ocp]\n", '[ocp]\nimpulse_model = "box"\ntf_min_s = 0.3\n')
    p = small_config(name="box.toml")
    p.write_text(ok)
    assert load_config(p).ocp.tf_min_s == 0.3   # refused before: N Tth = 30 x 0.025 s = 0.75 s
    p.write_text(ok.replace("tf_min_s = 0.3", "tf_min_s = 0.02"))
    result = CliRunner().invoke(main, ["solve", "--config", str(p), "--target", "0.754", "0.0", "-14.0"])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "ocp.tf_min_s" in lines[0] and "tth_s" in lines[0], result.output


def test_the_result_hash_of_a_push_interval_config_changed():
    """Rows of the two grids must not mix in one dataset: a box or gaussian config's result hash
    is not the one it had, even with the tf_min_s it had (tests/data/config_hashes.json holds
    every shipped config's: the dirac and gaussian_fraction ones unchanged)."""
    base = load_config(ROOT / "configs" / "two-ropes.toml")
    same_tf = dataclasses.replace(base, ocp=dataclasses.replace(base.ocp, tf_min_s=1.5))
    assert same_tf.result_hash() != "cb7be6f486f108ae"   # two-ropes.toml's hash before, tf_min_s = 1.5
    assert base.ocp.tf_min_s < 1.5
