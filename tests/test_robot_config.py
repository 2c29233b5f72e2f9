"""The robot in TOML: [[robot.anchors]] and [robot.leg], the flat single-anchor shorthand, and
bad input (exit 2, one line naming the field, the value and what is allowed)."""

import pytest
from click.testing import CliRunner

from clio_reach.cli import main
from clio_reach.config import load_config, load_config_text
from clio_reach.errors import InputError
from clio_reach.physics.model import Anchor

from .conftest import ROOT

JUMP = '\n[jump]\np0_m = [0.24, 2.5, -6.0]\n'
TWO = '''
[[robot.anchors]]
position_m = [0.0, 0.0, 0.0]
fr_min_N = 10.0
fr_max_N = 90.0
[[robot.anchors]]
position_m = [0.0, 5.0, 0.0]
fr_max_N = 90.0
'''


def test_the_flat_shorthand_is_one_anchor_at_the_origin():
    cfg = load_config(ROOT / "configs" / "paper.toml")
    assert cfg.robot.anchors == () and cfg.robot.ropes == (Anchor((0.0, 0.0, 0.0), 0.0, 200.0),)
    assert (cfg.robot.push, cfg.robot.push_frame, cfg.robot.foot_offset_m) == ("2d", "surface", 0.0)


def test_the_same_robot_in_both_spellings_has_one_hash():
    flat = load_config_text('[robot]\nfr_max_N = 150.0\nfu_max_N = 800.0\n' + JUMP)
    table = load_config_text('[robot]\n[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\nfr_max_N = 150.0\n'
                             '[robot.leg]\nfu_max_N = 800.0\n' + JUMP)
    assert flat.robot.ropes == table.robot.ropes
    assert (flat.robot.fu_max_N, table.robot.fu_max_N) == (800.0, 800.0)


def test_anchors_and_leg_are_read():
    cfg = load_config_text('[robot]\n' + TWO + '[robot.leg]\npush = "3d"\nframe = "surface"\npulse = "box"\n'
                           'tth_s = 0.05\n[ocp]\ntf_min_s = 1.5\n' + JUMP)
    assert cfg.robot.ropes == (Anchor((0.0, 0.0, 0.0), 10.0, 90.0), Anchor((0.0, 5.0, 0.0), 0.0, 90.0))
    assert (cfg.robot.push, cfg.ocp.impulse_model, cfg.robot.tth_s) == ("3d", "box", 0.05)


@pytest.mark.parametrize("text, field, allowed", [
    ('[robot]\n[[robot.anchors]]\nposition_m = [0.0, 0.0]\n', "robot.anchors[0].position_m", "3 numbers"),
    ('[robot]\n[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\nfr_min_N = 90.0\nfr_max_N = 90.0\n',
     "robot.anchors[0].fr_min_N", "< fr_max_N"),
    ('[robot]\n[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\nfr_max_N = -5.0\n', "robot.anchors[0].fr_max_N", ">= 0.01"),
    ('[robot]\n[[robot.anchors]]\nfr_max_N = 50.0\n', "robot.anchors[0].position_m", "position"),
    ('[robot]\n[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\nfr_mx_N = 5.0\n', "robot.anchors[0].fr_mx_N", "fr_max_N"),
    ('[robot]\nfr_max_N = 100.0\n' + TWO, "robot.fr_max_N", "no flat fr_max_N"),
    ('[robot]\nanchors = []\n', "robot.anchors", "non-empty"),
    ('[robot]\n[robot.leg]\npulse = "square"\n', "robot.leg.pulse", "'box'"),
    ('[robot]\n[robot.leg]\npush = "4d"\n', "robot.push", "'3d'"),
    ('[robot]\n[robot.leg]\nframe = "wall"\n', "robot.push_frame", "'rope'"),
    ('[robot]\n[robot.leg]\nfoot_offset_m = -0.3\n', "robot.foot_offset_m", ">= 0"),
    ('[robot]\n[robot.leg]\nthrust = 3\n', "robot.leg.thrust", "pulse"),
    ('[robot]\nfu_max_N = 500.0\n[robot.leg]\nfu_max_N = 600.0\n', "robot.fu_max_N", "one of"),
    ('[robot]\n[robot.leg]\npulse = "box"\n[ocp]\nimpulse_model = "dirac"\n', "ocp.impulse_model", "robot.leg.pulse"),
    ('[robot]\n[robot.leg]\npulse = "box"\ntth_s = 0.3\n', "ocp.tf_min_s", "box pulse"),   # tf_min_s = 0.3 s: not above Tth
    ('[weights]\nkinetic = "fake"\n', "weights.kinetic", "'authors'"),
])
def test_bad_robot_input_names_field_value_and_allowed(text, field, allowed):
    with pytest.raises(InputError) as exc:
        load_config_text(text + JUMP)
    assert exc.value.field == field
    assert allowed in exc.value.allowed


def test_a_lift_off_above_an_anchor_or_under_the_rope_frames_pole_is_refused():
    with pytest.raises(InputError) as exc:
        load_config_text('[robot]\n[[robot.anchors]]\nposition_m = [0.0, 0.0, -7.0]\n' + JUMP)
    assert exc.value.field == "jump.p0_m" and "below the anchors" in exc.value.allowed
    with pytest.raises(InputError) as exc:
        load_config_text('[robot]\n[robot.leg]\nframe = "rope"\n[jump]\np0_m = [0.0, 0.0, -8.0]\n')
    assert "vertical through the first anchor" in exc.value.allowed


def test_the_cli_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[robot]\n[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\nfr_min_N = 95.0\nfr_max_N = 90.0\n' + JUMP)
    r = CliRunner().invoke(main, ["solve", "--config", str(bad), "--target", "0.5", "2.5", "-9"])
    assert r.exit_code == 2
    out = r.output.strip()
    assert "robot.anchors[0].fr_min_N" in out and "95" in out and "Traceback" not in out
