"""The support matrix of docs/support.md, run: every combination of solver x transcription x
pulse x push frame x ropes x surface gets a 3-target sweep through the real sweep
(:func:`clio_reach.sweeps.run.run`, the engine of ``clio-reach sweep`` and ``clio_reach.sweep``),
and each of its targets a verdict (reachable, unreachable or solver_failed: never an error or a
timeout); every refused value of these axes is refused by ``clio-reach sweep`` with exit 2 and one
line naming the field, nothing written.  docs/support.md lists exactly these combinations.

Kept cheap: 6 control intervals (4 for the screen), three targets on the wall 2 m below
the lift-off point, 0.25 m apart (the chain's warm step from one to the next converges; at 0.5 m
it stopped at its 40-iteration cap and each target was screened cold again: 0.69 s of CPU a
combination against 0.35 s, 64 of them run side by side), replays verified to 0.6 m (what N = 6 resolves: with a gaussian pulse the
replays land 0.33-0.57 m off, and at 0.2 m those 84 targets were retried 5.6 starts each to end
solver_failed; at 0.6 m the matrix solves 18 % fewer times), one job, interpreted NLPs (the
suite compiles nothing).  In the ``sweep``
group (tests/conftest.py): ``make test`` runs it, ``make test-fast`` does not.
"""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from clio_reach.jump.ocp import IMPULSE_MODELS, SOLVERS, TRANSCRIPTIONS
from clio_reach.physics.leg import PUSH_FRAMES
from clio_reach.status import REACHABLE, SOLVER_FAILED, UNREACHABLE

ROOT = Path(__file__).resolve().parents[1]
SUPPORT_MD = ROOT / "docs" / "support.md"

ROPES = (1, 2)
SURFACES = ("plane", "pillar", "heightmap")
ANCHORS = {1: '[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\nfr_max_N = 200.0\n',
           2: '[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\nfr_max_N = 200.0\n'
              '[[robot.anchors]]\nposition_m = [0.0, 3.0, 0.0]\nfr_max_N = 200.0\n'}
SCENES = {"plane": "",
          "pillar": '[[scene.obstacles]]\nkind = "half_cone"\nname = "pillar"\napex_m = [0.0, 4.0, 0.0]\n'
                    'radius_per_depth = 0.1411\n',
          "heightmap": '[scene.wall]\nkind = "heightmap"\n[scene.wall.generate]\ny_range_m = [-3.0, 3.0]\n'
                       'z_range_m = [-14.0, -2.0]\nspacing_m = 0.5\ndepth_m = 0.3\nseed = 12\n'}
COMBOS = list(itertools.product(SOLVERS, TRANSCRIPTIONS, IMPULSE_MODELS, PUSH_FRAMES, ROPES, SURFACES))
VERDICTS = {REACHABLE, UNREACHABLE, SOLVER_FAILED}


def matrix_config(solver, transcription, pulse, frame, ropes, surface) -> str:
    """The config of one combination: the paper's robot (one rope, or a second anchor 3 m along
    Y), its push in the given frame and pulse, on the plane wall, beside a pillar or on a
    generated rough wall; three targets on the wall (Y = -0.25, 0, 0.25 m at Z = -10 m, unmirrored)."""
    return f'''name = "matrix"
[robot]
mass_kg = 5.0
{ANCHORS[ropes]}[robot.leg]
frame = "{frame}"
pulse = "{pulse}"
fu_max_N = 1000.0
tth_s = 0.025
[ocp]
n_intervals = 6
transcription = "{transcription}"
degree = 2
solver = "{solver}"
compiled = false
tf_min_s = 0.3
thrust_intervals = 2
[checks]
verify_tol_m = 0.6
{SCENES[surface]}[jump]
p0_on_wall = {{ y_m = 0.0, z_m = -8.0, standoff_m = 0.24 }}
[sweep]
mu = [0.7]
mirror = "no"
screen_intervals = 4
target_time_limit_s = 600.0
[sweep.surface_grid]
y_m = [0.0, 0.25]
z_m = [-10.0]
standoff_m = 0.24
'''


@pytest.mark.parametrize("combo", COMBOS, ids=["-".join(map(str, c)) for c in COMBOS])
def test_every_supported_combination_sweeps_three_targets_to_verdicts(combo, tmp_path):
    from clio_reach.config import load_config_text
    from clio_reach.sweeps.run import run
    from clio_reach.sweeps.store import load_results

    cfg = load_config_text(matrix_config(*combo), "matrix")
    run(cfg, tmp_path / "out", jobs=1)
    df = load_results(tmp_path / "out")
    assert len(df) == 3 and sorted(df["y_m"].round(6)) == [-0.25, 0.0, 0.25], df[["y_m", "z_m", "status"]]
    assert set(df["status"]) <= VERDICTS, df[["y_m", "status", "reason"]].to_string()


# values of the matrix's axes that are refused, as (what, the config's change, the field named)
REFUSED = {
    "solver snopt": (('solver = "', 'solver = "snopt"\n#'), "ocp.solver"),
    "transcription pseudospectral": (('transcription = "', 'transcription = "pseudospectral"\n#'),
                                     "ocp.transcription"),
    "pulse square": (('pulse = "', 'pulse = "square"\n#'), "robot.leg.pulse"),
    "frame wall": (('frame = "', 'frame = "wall"\n#'), "robot.leg.frame"),
    "no rope": (("[[robot.anchors]]\n", "anchors = []\n#"), "robot.anchors"),
    "surface sphere": (("[jump]\n", '[scene.wall]\nkind = "sphere"\n[jump]\n'), "scene.wall.kind"),
    "box pulse not longer than Tth": (("tf_min_s = 0.3", "tf_min_s = 0.02"), "ocp.tf_min_s"),
    "rope frame above the first anchor's vertical": (
        ("p0_on_wall = { y_m = 0.0, z_m = -8.0, standoff_m = 0.24 }", "p0_m = [0.0, 0.0, -8.0]"), "jump.p0_m"),
}
REFUSED_BASE = {"box pulse not longer than Tth": ("ipopt", "shooting", "box", "surface", 1, "plane"),
                "rope frame above the first anchor's vertical": ("ipopt", "shooting", "dirac", "rope", 1, "plane")}


@pytest.mark.parametrize("what", sorted(REFUSED))
def test_every_refused_combination_exits_2_naming_the_field(what, tmp_path):
    from clio_reach.cli import main

    (old, new), field = REFUSED[what]
    text = matrix_config(*REFUSED_BASE.get(what, COMBOS[0]))
    assert old in text
    cfg = tmp_path / "refused.toml"
    cfg.write_text(text.replace(old, new, 1))
    r = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(tmp_path / "out"), "--jobs", "1"])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("clio-reach: error: ") and field in lines[0], r.stderr
    assert "Traceback" not in r.output and not (tmp_path / "out").exists()


def _documented() -> tuple[set, set]:
    """(the supported combinations, the refused rows' first cells) of docs/support.md."""
    supported, refused = set(), set()
    section = ""
    for line in SUPPORT_MD.read_text(encoding="utf-8").splitlines():
        if line.startswith("## "):
            section = line
        cells = [c.strip() for c in line.strip().strip("|").split("|")] if line.startswith("| `") else []
        if cells and "Supported" in section:
            solver, transcription, pulse = (c.strip("`") for c in cells[:3])
            for header, cell in zip(("surface-1", "surface-2", "rope-1", "rope-2"), cells[3:7]):
                frame, ropes = header.split("-")
                for surface in re.findall(r"`(\w+)`", cell):
                    supported.add((solver, transcription, pulse, frame, int(ropes), surface))
        elif cells and "Refused" in section:
            refused.add(cells[0].strip("`"))
    return supported, refused


def test_docs_support_md_lists_exactly_the_combinations_run_here():
    supported, refused = _documented()
    assert supported == set(COMBOS)
    assert refused == set(REFUSED)
