"""Plans of the new pulses and of K ropes pass `validate` and `plot jump`; `plot jump` draws
every anchor and every rope's Fr_k(t); a plan replayed with a robot of another rope count is
refused (exit 2) rather than reported metres off."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from clio_reach.cli import main
from clio_reach.config import load_config_text, make_planner
from clio_reach.jump.plan_check import check_plan
from clio_reach.report.plot_jump import plot_jump

from .conftest import ROOT


def two_rope_text(pulse="box"):
    """configs/two-ropes.toml at N = 12."""
    text = (ROOT / "configs" / "two-ropes.toml").read_text()
    for old, new in (("n_intervals = 30", "n_intervals = 12"), ('pulse = "box"', f'pulse = "{pulse}"')):
        assert old in text, old
        text = text.replace(old, new)
    return text


@pytest.fixture(scope="module", params=["box", "gaussian_fraction"])
def plan_files(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(request.param)
    text = two_rope_text(request.param)
    cfg = load_config_text(text, "two-ropes-small")
    plan = make_planner(cfg).plan(cfg.p0_m, (0.24, 4.0, -4.0), 0.8)
    assert plan.status == "verified", plan.reason
    (d / "cfg.toml").write_text(text)
    (d / "plan.json").write_text(json.dumps(plan.as_dict()))
    return cfg, d, plan.as_dict()


def test_plans_of_the_new_pulses_and_two_ropes_pass_validate(plan_files):
    cfg, d, plan = plan_files
    p = check_plan(plan, need_path=True, need_jump=True)
    assert p["impulse_model"] == cfg.ocp.impulse_model and len(p["fr_ropes_N"]) == 2
    res = CliRunner().invoke(main, ["validate", str(d / "plan.json"), "--config", str(d / "cfg.toml"), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["simplified_error_m"] <= 1e-3


def test_a_two_rope_plan_with_a_one_rope_robot_exits_2(plan_files):
    _, d, _ = plan_files
    for argv in (["validate", str(d / "plan.json")], ["plot", "jump", str(d / "plan.json"), "-o", str(d / "x.png")]):
        res = CliRunner().invoke(main, argv)
        assert res.exit_code == 2, res.output
        assert "--config" in res.output and "2 rope(s)" in res.output and "Traceback" not in res.output


def test_plot_jump_draws_every_anchor_and_every_rope_force(plan_files):
    cfg, d, plan = plan_files
    fig = plot_jump(plan, scene=cfg.scene, params=cfg.robot)
    ax3 = next(a for a in fig.axes if a.get_gid() == "trajectory")
    anchors = next(ln for ln in ax3.get_lines() if ln.get_gid() == "anchor")
    assert np.allclose(np.array(anchors.get_data_3d()).T, [[0, 0, 0], [0, 5, 0]])
    axf = next(a for a in fig.axes if a.get_gid() == "winch_force")
    stairs = {p.get_gid(): p for p in axf.patches}
    assert set(stairs) >= {"fr", "fr:1"}
    for k, gid in enumerate(("fr", "fr:1")):
        assert np.allclose(stairs[gid].get_data().values, plan["fr_ropes_N"][k])
    axr = next(a for a in fig.axes if a.get_gid() == "rope_length")
    lengths = {ln.get_gid(): ln.get_ydata() for ln in axr.get_lines()}
    # each rope's length starts at |p0 - a_k|
    for gid, a in (("rope_l", (0.0, 0.0, 0.0)), ("rope_l:1", (0.0, 5.0, 0.0))):
        assert lengths[gid][0] == pytest.approx(np.linalg.norm(np.subtract(plan["p0_m"], a)), abs=1e-6)
    res = CliRunner().invoke(main, ["plot", "jump", str(d / "plan.json"), "--config", str(d / "cfg.toml"),
                                    "-o", str(d / "jump.png")])
    assert res.exit_code == 0, res.output
    assert (d / "jump.png").stat().st_size > 0
