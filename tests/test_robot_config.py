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
    assert flat.robot == table.robot and flat.result_hash() == table.result_hash()
    assert flat.legacy_result_hash() == table.legacy_result_hash()
    taut = load_config_text('[robot]\n[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\nfr_min_N = 1.0\n' + JUMP)
    assert taut.robot.anchors and taut.result_hash() != flat.result_hash()  # Fr <= -1 N: another robot


# every flat key of the shorthand, its value, and the [robot.leg] / [[robot.anchors]] text that replaces it
FLAT = {"fu_max_N": ("800.0", "[robot.leg]\nfu_max_N = 800.0"), "tth_s": ("0.03", "[robot.leg]\ntth_s = 0.03"),
        "leg_reach_m": ("0.5", "[robot.leg]\nreach_m = 0.5"), "push": ('"3d"', '[robot.leg]\npush = "3d"'),
        "push_frame": ('"rope"', '[robot.leg]\nframe = "rope"'),
        "foot_offset_m": ("0.1", "[robot.leg]\nfoot_offset_m = 0.1"),
        "impulse_max_Ns": ("20.0", "[robot.leg]\nimpulse_max_Ns = 20.0"),
        "fr_max_N": ("150.0", "[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\nfr_max_N = 150.0")}
P0 = '\n[jump]\np0_m = [0.24, 2.5, -6.0]\n'


@pytest.mark.parametrize("key", sorted(FLAT))
def test_each_flat_key_parses_into_the_robot_its_replacement_gives(key):
    value, replacement = FLAT[key]
    old = load_config_text(f"[robot]\n{key} = {value}\n" + P0)
    new = load_config_text("[robot]\n" + replacement + "\n" + P0)
    assert old.robot == new.robot and old.result_hash() == new.result_hash()
    assert old.robot != load_config_text("[robot]\n" + P0).robot  # the key did change the robot


def test_a_flat_config_file_gets_one_deprecation_line_naming_the_replacements(tmp_path):
    from clio_reach.config import flat_robot_keys

    old = tmp_path / "old.toml"
    old.write_text('[robot]\nmass_kg = 5.0\nfu_max_N = 800.0\nfr_max_N = 150.0\ntth_s = 0.03\n'
                   '[ocp]\nimpulse_model = "dirac"\n' + JUMP)
    new = tmp_path / "new.toml"
    new.write_text('[robot]\nmass_kg = 5.0\n[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\nfr_max_N = 150.0\n'
                   '[robot.leg]\npulse = "dirac"\nfu_max_N = 800.0\ntth_s = 0.03\n' + JUMP)
    assert load_config(old).result_hash() == load_config(new).result_hash()
    runner = CliRunner()
    r = runner.invoke(main, ["solve", "--config", str(old), "--target", "9.0", "2.5", "-9.0"])  # too far: exit 2
    lines = [ln for ln in r.stderr.splitlines() if "deprecated" in ln]
    assert len(lines) == 1, r.stderr
    for replacement in ("robot.leg.fu_max_N", "[[robot.anchors]]", "robot.leg.tth_s", "robot.leg.pulse"):
        assert replacement in lines[0]
    assert "robot.mass_kg" not in lines[0] and str(old) in lines[0]
    r = runner.invoke(main, ["solve", "--config", str(new), "--target", "9.0", "2.5", "-9.0"])
    assert "deprecated" not in r.stderr
    assert flat_robot_keys({"robot": {"mass_kg": 5.0, "leg": {"fu_max_N": 1.0}}}) == []
    study = {"sweep": {"study": {"parameter": "robot.fu_max_N"}}}   # a study of a flat key
    assert flat_robot_keys(study) == ["robot.fu_max_N"]
    assert flat_robot_keys({"sweep": {"study": {"parameter": "robot.leg.fu_max_N"}}}) == []


@pytest.mark.parametrize("config", sorted(p.name for p in (ROOT / "configs").glob("*.toml")))
def test_every_shipped_config_writes_the_one_robot_syntax(config):
    import tomllib

    from clio_reach.config import flat_robot_keys

    data = tomllib.loads((ROOT / "configs" / config).read_text())
    assert flat_robot_keys(data) == []
    robot = data.get("robot", {})
    assert set(robot) <= {"mass_kg", "g_mps2", "anchors", "leg"}, sorted(robot)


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
    ('[robot]\n[robot.leg]\npush = "4d"\n', "robot.leg.push", "'3d'"),
    ('[robot]\n[robot.leg]\nframe = "wall"\n', "robot.leg.frame", "'rope'"),
    ('[robot]\n[robot.leg]\nfoot_offset_m = -0.3\n', "robot.leg.foot_offset_m", ">= 0"),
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


def test_a_dataset_stored_under_the_former_hash_resumes_with_one_line(tmp_path, monkeypatch, caplog):
    """A config that wrote the single rope as one [[robot.anchors]] table at the origin (as
    configs/paper-authors.toml did) had another hash than the flat shorthand of the same robot;
    the one syntax gives both one hash, and a dataset stored under the former one is read and
    resumed under it, with one line, nothing solved again."""
    from clio_reach.config import Config
    from clio_reach.sweeps.runner import run_sweep
    from clio_reach.sweeps.store import dataset_metadata, resolve_config_hash

    cfg = load_config_text('name = "former"\n[robot]\n[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\n'
                           '[ocp]\nn_intervals = 10\ntranscription = "shooting"\nsolver = "ipopt"\n[jump]\np0_m = [0.24, 0.0, -8.0]\n'
                           '[sweep]\nmu = [0.7]\nscreen_intervals = 4\nmirror = "no"\n'
                           '[sweep.grid]\nx_m = [0.754]\ny_m = [0.0]\nz_m = [-12.0]\n')
    assert cfg.robot.anchors == () and len(cfg.earlier_result_hashes()) == 2
    former = cfg.earlier_result_hashes()[0]
    out = tmp_path / "former"
    with monkeypatch.context() as m:  # clio-reach before the one syntax
        m.setattr(Config, "result_hash", lambda self: former)
        run_sweep(cfg, out, jobs=1, progress=False, echo=lambda *a: None)
    assert dataset_metadata(out)["config_hash"] == former != cfg.result_hash()
    caplog.clear()
    assert resolve_config_hash(out, cfg) == former
    lines = [r.getMessage() for r in caplog.records if "earlier clio-reach" in r.getMessage()]
    assert len(lines) == 1 and former in lines[0] and cfg.result_hash() in lines[0]
    again = run_sweep(cfg, out, jobs=1, progress=False, echo=lambda *a: None)
    assert sum(r.solved_now for r in again.per_mu) == 0
    other = load_config_text('[ocp]\nsolver = "ipopt"\n[robot]\n[[robot.anchors]]\nposition_m = [0.0, 1.0, 0.0]\n' + JUMP)
    assert other.earlier_result_hashes() == ()   # an anchor off the origin: no shorthand, no former hash
