"""Full-body check (clio_reach.fullbody): the MJCF model, drops against the simplified model, one
short planned jump, the validate command's JSON path and its input errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import click  # noqa: E402
from click.testing import CliRunner  # noqa: E402

from clio_reach.errors import InputError  # noqa: E402
from clio_reach.fullbody import (JOINTS, ControllerSettings, FullBodyParams, build_mjcf,  # noqa: E402
                                 load_model, model_summary, paper_scene, plan_from_row, run_plan,
                                 validate_plan, validation_figure)
from clio_reach.cli.fullbody import validate  # noqa: E402
from clio_reach.fullbody.controller import check_plan  # noqa: E402
from clio_reach.physics.model import RobotParams  # noqa: E402
from clio_reach.physics.scene import Scene  # noqa: E402
from clio_reach.jump.simulate import rollout  # noqa: E402

EXP2 = ([0.24, 0.0, -8.0], [2.50, 0.05, -20.46])     # Table III, experiment 2 (short, ~1.6 s)
EXP4 = ([0.63, 2.35, -7.5], [1.73, 3.8, -20.46])     # lift-off from the pillar's flank


@pytest.fixture(scope="module")
def plans():
    from clio_reach.jump.ocp import OCPSettings
    from clio_reach.jump.planner import CheckSettings, Planner

    out = {}
    # the pillar clearance of configs/experiments.toml: Exp. 2 lands on the pillar, and with 12
    # intervals a 5 cm clearance outside the landing radius replays 8 mm short of it
    checks = CheckSettings(obstacle_clearance_m=0.0)
    pl = Planner(paper_scene(), settings=OCPSettings(n_intervals=12), checks=checks)
    out["exp2"] = pl.plan(*EXP2, 0.7).as_dict()
    plg = Planner(paper_scene(), settings=OCPSettings(n_intervals=12, impulse_model="gaussian"), checks=checks)
    out["exp4_gaussian"] = plg.plan(*EXP4, 0.7).as_dict()
    for k, v in out.items():
        assert v["status"] == "verified", (k, v["reason"])
    return out


# --- the model --------------------------------------------------------------------------------------


def test_model_loads_with_the_configured_mass_leg_and_joints():
    fb = FullBodyParams()
    assert fb.total_mass_kg == pytest.approx(5.0, abs=1e-12)
    m = load_model(fb, 0.7, paper_scene())
    s = model_summary(m)
    assert s["mass_kg"] == pytest.approx(5.0, abs=1e-9)
    assert s["leg_length_m"] == pytest.approx(0.32, abs=1e-12)
    assert [n for n, _ in s["joints"]] == list(JOINTS)
    assert [t for _, t in s["joints"]] == ["hinge", "hinge", "slide", "hinge", "hinge", "hinge",
                                            "hinge", "hinge", "slide"]
    assert s["nq"] == s["nv"] == 9
    assert s["actuators"] == ["rope", "hip_pitch", "hip_roll", "knee"]
    # the wall has the friction mu, the pillar is a mesh; the passive base joints are damped
    assert m.geom_friction[m.geom("wall").id][0] == pytest.approx(0.7)
    assert m.geom_type[m.geom("pillar").id] == mujoco.mjtGeom.mjGEOM_MESH
    for j in ("base_yaw", "base_pitch", "base_roll"):
        assert m.dof_damping[m.joint(j).dofadr[0]] == pytest.approx(fb.base_damping_Nms)
    for j in ("anchor_pitch", "anchor_roll", "rope"):
        assert m.dof_damping[m.joint(j).dofadr[0]] == 0.0


def test_model_follows_its_dataclass():
    fb = FullBodyParams(base_mass_kg=3.0, shank_mass_kg=0.5, leg_length_m=0.4)
    s = model_summary(load_model(fb, 0.3, Scene()))
    assert s["mass_kg"] == pytest.approx(fb.total_mass_kg) and fb.total_mass_kg == pytest.approx(3.801)
    assert s["leg_length_m"] == pytest.approx(0.4)
    assert "pillar" not in build_mjcf(fb, 0.3, Scene())
    scaled = FullBodyParams().with_total_mass(7.5)
    assert scaled.total_mass_kg == pytest.approx(7.5)
    with pytest.raises(InputError):
        build_mjcf(FullBodyParams(base_mass_kg=-1.0))
    with pytest.raises(InputError):
        build_mjcf(FullBodyParams(), mu=float("nan"))


# --- drops against the simplified model --------------------------------------------------------------


def _drop_plan(p0, fr, tf):
    return dict(p0_m=p0, target_m=p0, normal=[1.0, 0.0, 0.0], tangent=[0.0, 1.0, 0.0], fun_N=0.0,
                fut_N=0.0, fr_N=fr, tf_s=tf, tth_s=0.025, mass_kg=5.0, impulse_model="dirac")


@pytest.mark.parametrize("p0, fr_N, tf_s, tol_m", [
    ([0.24, 0.0, -8.0], [0.0] * 4, 1.0, 3e-3),          # zero push, zero Fr: the rope pays out
    ([2.0, 1.0, -8.0], [-5.0 * 9.81] * 4, 2.0, 5e-3),   # the rope holding the weight: a swing
])
def test_zero_push_drop_swings_like_the_simplified_model(p0, fr_N, tf_s, tol_m):
    run = run_plan(_drop_plan(p0, fr_N, tf_s), Scene(), free_start=True)
    t, y, _ = rollout(np.asarray(p0, float), np.zeros(3), fr_N, tf_s, RobotParams(), "dirac", stop_at_wall=False)
    ref = np.stack([np.interp(run.t_s, t, y[:, i]) for i in range(3)], axis=1)
    assert run.t_s[-1] == pytest.approx(tf_s)
    assert np.linalg.norm(run.com_m - ref, axis=1).max() < tol_m
    assert np.linalg.norm(y[-1, 0:3] - p0) > 1.0   # it did move


# --- planned jumps -------------------------------------------------------------------------------------


def test_short_planned_jump_lands_within_two_percent(plans):
    v = validate_plan(plans["exp2"], name="exp2")
    d = v.as_dict()
    assert d["jump_length_m"] == pytest.approx(np.linalg.norm(np.subtract(EXP2[1], EXP2[0])))
    assert d["error_pct"] < 2.0
    assert d["landing_error_m"] < 0.05          # measured: 1.8 cm of a 12.6 m jump
    assert d["error_vs_simplified_m"] < 0.05
    assert d["simplified_error_m"] < 0.01
    assert d["impulse_error_pct"] < 1.0          # the leg delivers the planned push
    assert d["start_offset_m"] < 2e-3 and d["start_speed_mps"] < 1e-2
    assert not d["foothold"] and d["lift_off_surface"] == "wall"
    assert d["hip_pitch_deg"] == pytest.approx(-90.0)
    assert d["hip_roll_deg"] == pytest.approx(math.degrees(math.atan2(plans["exp2"]["fut_N"], plans["exp2"]["fun_N"])))
    assert v.t_s[0] == 0.0 and v.t_s[-1] == pytest.approx(plans["exp2"]["tf_s"])
    assert v.error_t_m.shape == v.t_s.shape and v.simplified_error_t_m.size > 0
    fig = validation_figure([v])
    assert len(fig.axes) == 2
    assert tuple(fig.get_size_inches()) == pytest.approx((3.5, 4.2))   # one column, as the other figures
    (bound,) = [ln for ln in fig.axes[1].lines if ln.get_gid() == "error_bound"]
    assert bound.get_ydata()[0] == pytest.approx(5.0 / 100.0 * v.jump_length_m * 1e2)   # the paper's 5 % [cm]


def test_gaussian_jump_from_the_pillar_lands_within_two_percent(plans):
    v = validate_plan(plans["exp4_gaussian"], name="exp4", settings=ControllerSettings(alignment="com"))
    d = v.as_dict()
    assert d["foothold"] and d["lift_off_surface"] == "pillar"
    assert d["thrust_profile"] == "gaussian"
    assert d["leg_push_angle_deg"] < 1e-6        # the leg lies along the push
    assert d["error_pct"] < 2.0


# --- inputs ----------------------------------------------------------------------------------------------


def test_plan_checks_and_scene_mismatch(plans):
    bad = dict(plans["exp2"])
    del bad["fr_N"]
    with pytest.raises(InputError, match="fr_N"):
        check_plan(bad)
    with pytest.raises(InputError, match="tf_s"):
        check_plan({**plans["exp2"], "tf_s": -1.0})
    with pytest.raises(InputError, match="p0_m"):   # 0.6 m from the wall: the leg does not reach
        run_plan({**plans["exp2"], "p0_m": [0.6, -3.0, -8.0]}, paper_scene())
    with pytest.raises(InputError, match="scene"):  # a pillar lift-off validated on the bare wall
        run_plan(plans["exp4_gaussian"], Scene())


def test_plan_from_a_dataset_row(plans):
    pd = pytest.importorskip("pandas")
    p = plans["exp2"]
    row = pd.Series({"x_m": p["target_m"][0], "y_m": p["target_m"][1], "z_m": p["target_m"][2],
                     "status": "reachable", "mu": 0.7, "fun_N": p["fun_N"], "fut_N": p["fut_N"],
                     "tf_s": p["tf_s"], "fr_N": np.asarray(p["fr_N"]), "p0_m": p["p0_m"],
                     "normal": p["normal"], "tangent": p["tangent"], "impulse_model": "dirac"})
    q = check_plan(plan_from_row(row))
    for k in ("p0_m", "target_m", "normal", "tangent", "fr_N"):
        assert np.allclose(q[k], p[k])
    assert q["tth_s"] == RobotParams().tth_s and q["mass_kg"] == RobotParams().mass_kg


def _group():
    from clio_reach.cli import Main

    @click.group(cls=Main)
    def g():
        pass

    g.add_command(validate)
    return g


def test_validate_command_json_and_figure(plans, tmp_path):
    f = tmp_path / "plan.json"
    f.write_text(json.dumps(plans["exp2"]))
    fig = tmp_path / "val.png"
    r = CliRunner().invoke(_group(), ["validate", "--full-body", str(f), "--json", "--figure", str(fig)])
    assert r.exit_code == 0, r.output
    lines = [json.loads(x) for x in r.output.splitlines() if x.strip()]
    assert len(lines) == 1
    d = lines[0]
    for k in ("landing_error_m", "jump_length_m", "error_pct", "error_vs_simplified_m"):
        assert math.isfinite(d[k])
    assert d["error_pct"] < 2.0
    assert fig.stat().st_size > 10_000
    r = CliRunner().invoke(_group(), ["validate", str(f)])   # simplified model only: a table
    assert r.exit_code == 0 and "simplified" in r.output


@pytest.mark.parametrize("args", [
    ["validate", "--full-body", "no-such-plan.json"],
    ["validate", "--full-body", "PLAN", "--mu", "-1"],
    ["validate", "--full-body", "PLAN", "--sample", "0"],
])
def test_validate_command_bad_input_exits_2(plans, tmp_path, args):
    f = tmp_path / "plan.json"
    f.write_text(json.dumps(plans["exp2"]))
    args = [str(f) if a == "PLAN" else a for a in args]
    r = CliRunner().invoke(_group(), args)
    assert r.exit_code == 2, r.output
    assert "error" in r.output


def test_validate_command_rejects_a_bad_plan_file(tmp_path):
    f = tmp_path / "plan.json"
    f.write_text(json.dumps({"p0_m": [0.24, 0, -8]}))
    r = CliRunner().invoke(_group(), ["validate", "--full-body", str(f)])
    assert r.exit_code == 2 and "missing" in r.output
    f.write_text("{not json")
    r = CliRunner().invoke(_group(), ["validate", "--full-body", str(f)])
    assert r.exit_code == 2


def test_validate_command_on_a_sweep_dataset(plans, tmp_path):
    store = pytest.importorskip("clio_reach.sweeps.store")
    from pathlib import Path

    toml = (Path(__file__).resolve().parents[1] / "configs" / "experiments.toml").read_text()
    p = plans["exp2"]
    keep = ("tf_s", "fun_N", "fut_N", "fr_N", "impulse_model", "tth_s", "mass_kg", "p0_m", "normal", "tangent")
    rows = [{"mu": 0.7, "x_m": p["target_m"][0], "y_m": p["target_m"][1], "z_m": p["target_m"][2],
             "status": "reachable", **{k: p[k] for k in keep}},
            {"mu": 0.7, "x_m": 1.0, "y_m": 0.0, "z_m": -30.0, "status": "unreachable"},
            {"mu": 0.5, "x_m": 1.0, "y_m": 0.0, "z_m": -30.0, "status": "reachable", **{k: p[k] for k in keep}}]
    s = store.SweepStore(tmp_path / "ds", "hash0", toml, "experiments")
    with s.lock():
        s.append(rows)
    r = CliRunner().invoke(_group(), ["validate", "--full-body", str(tmp_path / "ds"), "--mu", "0.7",
                                      "--sample", "20", "--json"])
    assert r.exit_code == 0, r.output
    lines = [json.loads(x) for x in r.output.splitlines() if x.strip()]
    assert len(lines) == 1                      # the one reachable row at mu = 0.7
    assert lines[0]["target_m"] == pytest.approx(p["target_m"])
    assert lines[0]["error_pct"] < 2.0 and lines[0]["reference"] == "simplified replay"
    r = CliRunner().invoke(_group(), ["validate", "--full-body", str(tmp_path / "ds"), "--mu", "0.9"])
    assert r.exit_code == 2 and "no reachable rows" in r.output


# --- the push model: one, physics.leg's, in the leg of the full body too -------------------------------

EXP_UP = ([0.24, 0.0, -8.0], [2.50, 2.0, -16.0])     # a shorter jump across the wall


@pytest.fixture(scope="module")
def push_plans():
    """A 3-D push (Fun, Fut, Fub) in the lift-off frame (dirac) and one in the rope frame, turning
    with the rope (box pulse): both verified on the simplified model."""
    from clio_reach.jump.ocp import OCPSettings
    from clio_reach.jump.planner import CheckSettings, Planner

    out = {}
    # the rope-frame box jump goes farther than EXP_UP: since the box push has its own control
    # interval, EXP_UP's optimum pushes with Fub = 0.05 N only (-44 N on this one)
    for name, rp, pulse, jump in (("3d", RobotParams(push="3d"), "dirac", EXP_UP),
                                  ("rope", RobotParams(push="3d", push_frame="rope"), "box",
                                   (EXP_UP[0], [3.0, 2.0, -18.0]))):
        pl = Planner(paper_scene(), params=rp, settings=OCPSettings(n_intervals=12, impulse_model=pulse),
                     checks=CheckSettings(obstacle_clearance_m=0.0))
        plan = pl.plan(*jump, 0.7).as_dict()
        assert plan["status"] == "verified", (name, plan["reason"])
        out[name] = (rp, plan)
    return out


def test_the_legs_push_is_the_simplified_models(push_plans):
    """The controller's push F(p) is the replay's (jump.simulate.plan_push, physics.leg.push_world)
    at any centre of mass, in the rope frame too; its pulse is physics.leg's."""
    from clio_reach.fullbody.controller import plan_thrust
    from clio_reach.jump.simulate import plan_push
    from clio_reach.physics.leg import pulse_profile

    for rp, plan in push_plans.values():
        th = plan_thrust(check_plan(plan))
        push = plan_push(plan, rp)
        for p in (plan["p0_m"], [0.5, 0.3, -7.9], [1.0, -0.4, -8.2]):
            want = push(tuple(p)) if callable(push) else push
            assert th.force_N(p) == pytest.approx(np.asarray(want, float), abs=1e-9)
        for t in (0.0, 0.3 * th.tth_s, th.tth_s):
            assert th.profile(t) == float(pulse_profile("box", t, th.tth_s, th.tf_s))
        assert th.duration_s == th.tth_s


@pytest.mark.parametrize("name", ["3d", "rope"])
def test_a_3d_or_rope_frame_push_is_simulated(push_plans, name):
    """validate --full-body simulates these pushes (it does not refuse them): the leg delivers
    the planned impulse, its third component included, and the robot lands within 2 % of the
    jump (measured: 0.8 % and 1.0 %; impulse within 0.06 % and 2.7 %)."""
    rp, plan = push_plans[name]
    assert abs(plan["fub_N"]) > 1.0           # a push with a real third component
    assert plan["push_frame"] == ("rope" if name == "rope" else "surface")
    d = validate_plan(plan, params=rp, name=name).as_dict()
    assert d["impulse_error_pct"] < 3.0
    assert np.sign(d["impulse_Ns"][2]) == np.sign(d["planned_impulse_Ns"][2])
    assert d["error_pct"] < 2.0
    assert d["thrust_profile"] == "constant"


def test_validate_full_body_refuses_a_robot_not_hanging_from_the_origin(plans, tmp_path):
    """The 9-DoF model hangs from the origin: a robot anchored elsewhere is refused, exit 2, one
    line naming why (the simplified check still runs without --full-body)."""
    f = tmp_path / "plan.json"
    f.write_text(json.dumps(plans["exp2"]))
    cfg = tmp_path / "anchor.toml"
    cfg.write_text('name = "anchor"\n[robot]\nmass_kg = 5.0\ntth_s = 0.025\n'
                   '[[robot.anchors]]\nposition_m = [0.0, 0.5, 0.0]\nfr_max_N = 200.0\n'
                   '[[scene.obstacles]]\nkind = "half_cone"\nname = "pillar"\napex_m = [0.0, 1.5, 0.0]\n'
                   'radius_per_depth = 0.1411\n[jump]\np0_m = [0.24, 0.0, -8.0]\n[sweep]\nmu = [0.7]\n'
                   '[sweep.grid]\nx_m = [1.0]\ny_m = [0.0]\nz_m = [-12.0]\n')
    r = CliRunner().invoke(_group(), ["validate", "--full-body", str(f), "--config", str(cfg)])
    assert r.exit_code == 2, r.output
    assert "--full-body" in r.output and "anchored at" in r.output and "Traceback" not in r.output
