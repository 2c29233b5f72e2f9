"""Landing patches checked after the fact (issue 11): ``validate`` judges a patch plan against its
patch (simplified and full-body replays, plan files and dataset rows), ``solve --patch-m`` plans
one, and a patch of a robot with a foot offset is a set of foot points (the foot lands in it)."""

import json
import re

import numpy as np
import pytest
from click.testing import CliRunner

from clio_reach.cli import main
from clio_reach.config import load_config_text, make_planner
from clio_reach.physics.targets import foot_point, target_point

from .conftest import ROOT

P0 = [0.24, 0.0, -8.0]
TARGET = (0.24, 1.0, -10.0)   # on the wall plus the 0.24 m standoff; reached off its point


def _text(offset_m=0.0, pulse="gaussian"):
    """configs/paper.toml at N = 12, the gaussian thrust (a full-body landing within 1 % of the
    jump), targets on the wall with 0.5 m landing patches; ``offset_m``: robot.foot_offset_m."""
    text = (ROOT / "configs" / "paper.toml").read_text().replace("n_intervals = 30", "n_intervals = 12")
    assert 'pulse = "dirac"' in text and "[robot.leg]\n" in text
    text = text.replace('pulse = "dirac"', f'pulse = "{pulse}"').replace("[ocp]\n", "[ocp]\ntf_min_s = 0.5\n", 1)
    if offset_m:
        text = text.replace("[robot.leg]\n", f"[robot.leg]\nfoot_offset_m = {offset_m}\n", 1)
    grid = "[sweep.surface_grid]\ny_m = [0.5, 1.0]\nz_m = [-10.0, -12.0]\nstandoff_m = 0.24\npatch_m = 0.5\n"
    return re.sub(r"\[sweep.grid\].*", grid, text, flags=re.S)


@pytest.fixture(scope="module")
def patch_plan(tmp_path_factory):
    d = tmp_path_factory.mktemp("patch")
    (d / "cfg.toml").write_text(_text())
    res = CliRunner().invoke(main, ["solve", "--config", str(d / "cfg.toml"), "--target", *map(str, TARGET),
                                    "--json"])
    assert res.exit_code == 0, res.output
    plan = json.loads(res.output)
    (d / "plan.json").write_text(json.dumps(plan))
    return d, plan


def _validate(*argv):
    res = CliRunner().invoke(main, ["validate", *map(str, argv), "--json"])
    assert "Traceback" not in res.output
    return res, [json.loads(x) for x in res.output.splitlines() if x.startswith("{")]


def test_a_plan_landing_in_its_patch_off_its_point_validates_and_one_outside_fails(patch_plan):
    d, plan = patch_plan
    assert plan["status"] == "verified" and plan["patch"]["side_m"] == 0.5
    assert np.linalg.norm(np.subtract(plan["land_m"], TARGET)) > 0.3   # off the point ...
    res, (v,) = _validate(d / "plan.json", "--config", d / "cfg.toml")
    assert res.exit_code == 0, res.output                                # ... inside the patch
    assert v["simplified_status"] == "verified" and v["simplified_error_m"] <= 0.01
    assert v["simplified_point_error_m"] > 0.3
    # the same plan judged as a point target fails: 0.36 m from the point
    point = dict(plan, patch=None, patch_m=0.0)
    (d / "point.json").write_text(json.dumps(point))
    res, (v,) = _validate(d / "point.json", "--config", d / "cfg.toml")
    assert res.exit_code == 1 and v["simplified_status"] == "unverified" and v["simplified_error_m"] > 0.3
    # the patch moved 0.6 m along Y: the landing is outside it
    moved = dict(plan, target_m=[TARGET[0], TARGET[1] + 0.6, TARGET[2]])
    (d / "moved.json").write_text(json.dumps(moved))
    res, (v,) = _validate(d / "moved.json", "--config", d / "cfg.toml")
    assert res.exit_code == 1 and v["simplified_status"] == "unverified"
    edge = TARGET[1] + 0.6 - 0.25                 # the moved square's near edge along Y
    assert v["simplified_error_m"] == pytest.approx(edge - plan["land_m"][1], abs=0.01)


def test_the_full_body_landing_is_judged_against_the_patch(patch_plan):
    pytest.importorskip("mujoco")
    d, plan = patch_plan
    res, (v,) = _validate(d / "plan.json", "--config", d / "cfg.toml", "--full-body")
    assert res.exit_code == 0, res.output
    assert v["error_pct"] < 1.0 and v["landing_error_m"] < 0.02           # in the patch, to 2 cm
    assert 100 * v["landing_point_error_m"] / v["jump_length_m"] > 5.0   # the point's 5 % rule would fail
    moved = dict(plan, target_m=[TARGET[0], TARGET[1] + 0.6, TARGET[2]])
    (d / "moved.json").write_text(json.dumps(moved))
    res, (v,) = _validate(d / "moved.json", "--config", d / "cfg.toml", "--full-body")
    assert res.exit_code == 1 and v["landing_error_m"] > 0.3


def test_solve_patch_option_plans_a_point_or_a_patch_and_rejects_bad_values(patch_plan):
    d, plan = patch_plan
    res = CliRunner().invoke(main, ["solve", "--config", str(d / "cfg.toml"), "--target", *map(str, TARGET),
                                    "--patch-m", "0", "--json"])   # 0: the point, the config's patch aside
    point = json.loads(res.output)
    assert point["patch"] is None and point["patch_m"] == 0.0
    assert res.exit_code == 1 and point["status"] != "verified"   # the point is out of reach ...
    assert point["miss_distance_m"] > 0.05                         # ... its patch is not (the fixture)
    cfg = ROOT / "configs" / "paper.toml"   # a box grid: no patch of its own
    res = CliRunner().invoke(main, ["solve", "--config", str(cfg), "--target", *map(str, TARGET),
                                    "--patch-m", "0.5", "--foot-tol-m", "0.03", "--json"])
    p = json.loads(res.output)
    assert res.exit_code == 0 and p["patch"] == {"side_m": 0.5, "foot_tol_m": 0.03, "standoff_m": 0.24,
                                                 "surface": "wall"}
    for argv, field in ((["--patch-m", "-0.5"], "--patch-m"), (["--patch-m", "11"], "--patch-m"),
                        (["--patch-m", "0.5", "--foot-tol-m", "0"], "--foot-tol-m"),
                        (["--foot-tol-m", "0.05"], "--foot-tol-m"),
                        (["--patch-m", "0.5", "--target", "1.0", "1.0", "-10.0"], "--target")):
        target = [] if "--target" in argv else ["--target", *map(str, TARGET)]
        res = CliRunner().invoke(main, ["solve", "--config", str(cfg), *target, *argv])
        assert res.exit_code == 2, res.output
        lines = [x for x in res.output.splitlines() if x.strip()]
        assert len(lines) == 1 and field in lines[0] and "Traceback" not in res.output


def test_a_foot_offset_patch_lands_the_foot_in_the_patch_and_its_rows_validate(tmp_path):
    from clio_reach.sweeps.runner import run_sweep
    from clio_reach.sweeps.store import load_results

    text = _text(offset_m=0.32, pulse="dirac")
    cfg = load_config_text(text, "offset-patch")
    planner = make_planner(cfg)
    spec, tol = cfg.sweep.grid.patch(), cfg.checks.verify_tol_m
    pf = target_point(cfg, 0.24, 0.5, -10.0)           # a foot point
    plan = planner.plan(cfg.p0_m, pf, 0.7)
    assert plan.status == "verified", plan.reason
    foot = foot_point(cfg.robot, plan.replay.x[-1, 0:3])  # the replayed landing's foot point
    assert np.allclose(foot, plan.as_dict()["land_foot_m"])
    assert spec.distance_m(cfg.scene, pf, foot) <= tol    # ... lies in the patch:
    assert abs(foot[0] - 0.24) <= 0.02 + tol              # the foot within 2 cm of the wall plane
    assert abs(foot[1] - 0.5) <= 0.25 + tol and abs(foot[2] + 10.0) <= 0.25 + tol
    com = plan.replay.x[-1, 0:3]
    assert abs(com[0] - 0.24) > 0.05   # the CoM is not: the patch is the foot's, not the CoM's
    # a sweep's rows are keyed by foot points and store the foot landing; validate maps them to the
    # CoM the OCP planned and judges the foot against the patch
    (tmp_path / "cfg.toml").write_text(text)
    run_sweep(cfg, tmp_path / "out", jobs=1, progress=False)
    df = load_results(tmp_path / "out")
    reach = df[df["status"] == "reachable"]
    assert len(reach) >= 2
    assert ((reach["land_x_m"] - 0.24).abs() <= 0.02 + tol).all()
    assert ((reach["land_y_m"] - reach["y_m"]).abs() <= 0.25 + tol).all()
    res, vals = _validate(tmp_path / "out")
    assert res.exit_code == 0, res.output
    assert len(vals) == len(reach) and all(v["simplified_status"] == "verified" for v in vals)
    assert max(v["stored_landing_error_m"] for v in vals) < 1e-6   # the replay the sweep stored
    # the plan file of this robot needs its config: another foot offset judges another foot
    (tmp_path / "plan.json").write_text(json.dumps(plan.as_dict()))
    res = CliRunner().invoke(main, ["validate", str(tmp_path / "plan.json")])
    assert res.exit_code == 2 and "foot_offset_m" in res.output
    res, (v,) = _validate(tmp_path / "plan.json", "--config", tmp_path / "cfg.toml")
    assert res.exit_code == 0 and v["simplified_status"] == "verified", res.output


def test_the_reach_bound_radius_of_a_foot_offset_patch_covers_every_centre_of_mass():
    from clio_reach.physics.targets import com_point

    cfg = load_config_text(_text(offset_m=0.32, pulse="dirac"), "offset-patch")
    spec, rng = cfg.sweep.grid.patch(), np.random.default_rng(0)
    radius = spec.reach_radius_m(cfg.scene, cfg.robot)
    assert radius == pytest.approx(spec.reach_radius_m(cfg.scene) + 2 * np.sqrt(2) * 0.32)
    for y, z in ((0.5, -10.0), (0.05, -9.0), (3.0, -20.0)):
        qf = target_point(cfg, 0.24, y, z)
        e1, e2 = spec.axes(cfg.scene, qf)
        for a, b, s in rng.uniform([-0.25, -0.25, -0.02], [0.25, 0.25, 0.02], (200, 3)):
            q = spec.foot_landing(qf, e1, e2, (a, b, s))
            assert np.linalg.norm(com_point(cfg.robot, q) - com_point(cfg.robot, qf)) <= radius


def test_the_api_plans_a_patch_as_solve_does(patch_plan):
    """clio_reach.plan_jump(..., patch_m=S): the plan of `solve --patch-m` (the fixture's, from the
    config's grid patch), with the API's argument names in its errors."""
    import clio_reach
    from clio_reach.errors import InputError

    d, plan = patch_plan
    got = clio_reach.plan_jump(d / "cfg.toml", TARGET, patch_m=0.5).as_dict()
    assert got["status"] == "verified" and got["patch"] == plan["patch"]
    assert np.allclose(got["land_m"], plan["land_m"], atol=1e-9)
    cfg = ROOT / "configs" / "paper.toml"
    for kwargs, field in (({"patch_m": -1.0}, "patch_m"), ({"foot_tol_m": 0.05}, "foot_tol_m"),
                          ({"patch_m": 0.5, "target_m": [1.0, 1.0, -10.0]}, "target_m")):
        with pytest.raises(InputError) as e:
            clio_reach.plan_jump(cfg, **{"target_m": TARGET, **kwargs})
        assert e.value.field == field
