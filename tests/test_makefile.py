"""The Makefile's dependency logic: a sweep re-runs only when its config or the package version
changed, a code change redraws, a drawing-code change re-solves nothing.

The dry-run tests work in a copy of the Makefile's inputs (configs, the package's file names,
pyproject) with stamped results whose modification times are set by hand; `make -n` prints what
would run and runs nothing.  One real, small run draws one jump figure with the installed
package (one `solve --json`, ~2 s)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
MAKE = shutil.which("make")
pytestmark = pytest.mark.skipif(MAKE is None, reason="make is not installed")

EXPERIMENTS = ("first", "exp1", "exp2", "exp3", "exp4")
FIGURES = ["validation.png", "targets.png", *[f"jump-{e}.png" for e in EXPERIMENTS], "reachable-map-paper.png",
           "miss-map-paper.png", "slices-paper.png", "side-paper.png", "volume-paper.png",
           "friction-study.png", "reachable-map-friction-study.png", "reachable-outlines-friction-study.png",
           "mu-threshold-friction-study.png", "wall-map-rock-wall.png", "wall-3d-rock-wall.png", "anchor-spacing.png",
           "wall-map-one-rope.png", "wall-map-two-ropes.png",
           "wall-map-rock-wall-two-ropes.png", "wall-3d-rock-wall-two-ropes.png", "reach-by-jumps.png"]


def _version() -> str:
    return re.search(r'^__version__ = "(.*)"', (ROOT / "clio_reach" / "__init__.py").read_text(), re.M).group(1)


def _set_time(path: Path, t: float) -> None:
    os.utime(path, (t, t))


@pytest.fixture
def tree(tmp_path):
    return make_tree(tmp_path)


def make_tree(tmp_path: Path) -> Path:
    """A copy of the Makefile's inputs with every result up to date: sources at t0, the venv
    stamp at t0 + 10, sweeps at t0 + 20, plans at t0 + 30, figures at t0 + 40."""
    t0 = 1_700_000_000.0
    shutil.copy(ROOT / "Makefile", tmp_path / "Makefile")
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    shutil.copytree(ROOT / "configs", tmp_path / "configs")
    srcs = []
    for p in [*ROOT.glob("clio_reach/*.py"), *ROOT.glob("clio_reach/*/*.py")]:
        q = tmp_path / p.relative_to(ROOT)
        q.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(p, q)
        srcs.append(q)
    for p in [tmp_path / "pyproject.toml", *tmp_path.glob("configs/*.toml"), *srcs]:
        _set_time(p, t0)
    venv = tmp_path / ".venv"
    venv.mkdir()
    (venv / ".installed").touch()
    _set_time(venv / ".installed", t0 + 10)
    v = _version()
    for name in ("paper", "friction-study", "rock-wall", "one-vs-two-ropes", "anchor-spacing", "rock-wall-two-ropes",
                 "routes-paper", "routes-two-ropes"):
        d = tmp_path / "results" / name
        d.mkdir(parents=True)
        (d / f".done-{v}").touch()
        _set_time(d / f".done-{v}", t0 + 20)
    (tmp_path / "results" / "plans").mkdir()
    for e in EXPERIMENTS:
        p = tmp_path / "results" / "plans" / f"{e}.json"
        p.write_text("{}")
        _set_time(p, t0 + 30)
    (tmp_path / "results" / "figures").mkdir()
    for f in FIGURES:
        p = tmp_path / "results" / "figures" / f
        p.touch()
        _set_time(p, t0 + 40)
    return tmp_path


def _make(tree: Path, *args, dry=True, check=True) -> subprocess.CompletedProcess:
    cmd = [MAKE, "--no-print-directory", "-C", str(tree), *(["-n"] if dry else []), *args]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if check:
        assert res.returncode == 0, res.stdout + res.stderr
    return res


def _touch(path: Path, t: float = 1_700_000_100.0) -> None:
    _set_time(path, t)


def test_everything_up_to_date(tree):
    assert _make(tree, "-q", "figures", dry=False, check=False).returncode == 0
    assert "clio-reach" not in _make(tree, "figures").stdout


def test_a_config_change_reruns_only_its_sweep(tree):
    _touch(tree / "configs" / "paper.toml")
    out = _make(tree, "figures").stdout
    assert "sweep --config configs/paper.toml" in out and "sweep_flag('configs/paper.toml', 'results/paper')" in out
    assert "configs/friction-study.toml" not in out
    assert "plot map results/paper --mu 0.7" in out
    assert "solve" not in out and "plot friction" not in out and "plot jump" not in out


def test_a_version_change_reruns_both_sweeps(tree):
    init = tree / "clio_reach" / "__init__.py"
    init.write_text(init.read_text().replace(f'"{_version()}"', '"99.0.0"'))
    _touch(init)
    out = _make(tree, "figures").stdout
    assert "sweep --config configs/paper.toml" in out and "sweep --config configs/friction-study.toml" in out
    assert "touch results/paper/.done-99.0.0" in out and "rm -f results/friction-study/.done-*" in out


def test_drawing_code_change_redraws_without_solving(tree):
    _touch(tree / "clio_reach" / "report" / "plots.py")
    out = _make(tree, "figures").stdout
    assert "clio-reach sweep" not in out and "clio-reach solve" not in out
    for e in EXPERIMENTS:
        assert f"plot jump results/plans/{e}.json" in out
    assert "plot friction results/friction-study -o results/figures/friction-study.png" in out
    assert "plot map results/friction-study -o results/figures/reachable-map-friction-study.png" in out
    assert "--overlay" in out and "plot map results/paper --mu 0.7" in out
    assert "validate --full-body results/plans/first.json" in out and "--figure results/figures/validation.png" in out
    assert ("clio-reach plot targets results/plans/exp1.json results/plans/exp2.json results/plans/exp3.json "
            "results/plans/exp4.json") in out


def test_the_anchor_spacing_study_reruns_only_its_sweep_and_redraws_its_figure(tree):
    _touch(tree / "configs" / "anchor-spacing.toml")
    out = _make(tree, "figures").stdout
    assert "sweep --config configs/anchor-spacing.toml" in out and "configs/one-vs-two-ropes.toml" not in out
    assert "plot study results/anchor-spacing --reference $(ls -d results/one-vs-two-ropes/ropes_1 " in out
    assert '--reference-label "single rope" -o results/figures/anchor-spacing.png' in out
    assert "plot wall" not in out and "plot map" not in out


def test_solver_code_change_resolves_plans_but_reruns_no_sweep(tree):
    _touch(tree / "clio_reach" / "jump" / "ocp.py")
    out = _make(tree, "figures").stdout
    assert "clio-reach sweep" not in out
    assert out.count("clio-reach solve --config configs/experiments.toml --json --experiment") == len(EXPERIMENTS)


def test_a_new_venv_reruns_nothing(tree):
    _touch(tree / "pyproject.toml")
    out = _make(tree, "figures").stdout
    assert "pip install" in out  # the venv is brought up to date ...
    assert "clio-reach" not in out  # ... and no result depends on it


def test_nightly_passes_thresholds_and_date(tree):
    out = _make(tree, "nightly").stdout
    assert "clio-reach nightly --config configs/friction-study.toml" in out
    assert "--out results/friction-study --reports results/nightly" in out
    assert "--max-lost 0" in out and "--max-slowdown-pct 25" in out and "--sweep daily" in out
    assert f"--stamp results/friction-study/.done-{_version()}" in out and "--date" not in out
    out = _make(tree, "nightly", "NIGHTLY_MAX_LOST=5", "NIGHTLY_MAX_SLOWDOWN_PCT=40", "NIGHTLY_DATE=2025-01-02",
                "NIGHTLY_SWEEP=resume").stdout
    assert "--max-lost 5" in out and "--max-slowdown-pct 40" in out and "--date 2025-01-02" in out
    assert "--sweep resume" in out


def test_real_jump_figure_is_drawn_then_only_redrawn(tree):
    """A real run with the installed package: solve + draw, then nothing, then a redraw only."""
    (tree / "results" / "plans" / "exp2.json").unlink()
    (tree / "results" / "figures" / "jump-exp2.png").unlink()
    args = ["results/figures/jump-exp2.png", f"BIN={BIN}"]
    first = _make(tree, *args, dry=False)
    assert "clio-reach solve" in first.stdout and "plot jump" in first.stdout
    plan = tree / "results" / "plans" / "exp2.json"
    fig = tree / "results" / "figures" / "jump-exp2.png"
    assert plan.stat().st_size > 1000 and fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert '"status": "verified"' in plan.read_text()
    assert _make(tree, "-q", *args, dry=False, check=False).returncode == 0
    plan_mtime = plan.stat().st_mtime_ns
    fig_bytes = fig.read_bytes()
    os.utime(tree / "clio_reach" / "cli" / "plot.py", None)  # now: newer than the plan and the figure
    again = _make(tree, *args, dry=False)
    assert "clio-reach solve" not in again.stdout and "plot jump" in again.stdout
    assert plan.stat().st_mtime_ns == plan_mtime
    assert fig.read_bytes() == fig_bytes  # same plan, same figure


def test_real_nightly_of_a_tiny_study_and_its_exit_code(tree):
    """`make nightly` for real, with a tiny friction study: two clean nights, then a night whose
    previous report claims more reachable targets: make fails and says why."""
    from .test_nightly import TINY

    (tree / "configs" / "friction-study.toml").write_text(TINY.replace('name = "tiny"', 'name = "friction-study"'))
    stamp = tree / "results" / "friction-study" / f".done-{_version()}"
    stamp.unlink()
    shutil.rmtree(tree / "results" / "friction-study")
    common = [f"BIN={BIN}", "JOBS=1"]
    r1 = _make(tree, "nightly", "NIGHTLY_DATE=2025-04-01", *common, dry=False)
    assert "no previous report" in r1.stdout
    nightly = tree / "results" / "nightly"
    for f in ("report.md", "summary.md", "summary.csv", "targets.csv", "friction.png", "map.png", "sweep.json"):
        assert (nightly / "2025-04-01" / f).stat().st_size > 0, f
    assert stamp.is_file()
    r2 = _make(tree, "nightly", "NIGHTLY_DATE=2025-04-02", *common, dry=False)
    assert "since 2025-04-01: 0 lost, 0 gained" in r2.stdout
    assert "too few to judge" in r2.stdout  # a tiny study's solve times are noise, not a verdict
    # pretend the previous night reached every target: tonight loses the unreached ones
    prev = nightly / "2025-04-02" / "targets.csv"
    t = prev.read_text().splitlines()
    n_unreached = sum(1 for line in t[1:] if ",reachable," not in line)
    assert n_unreached > 0
    prev.write_text("\n".join([t[0]] + [re.sub(r",(unreachable|solver_failed|timeout|error),", ",reachable,", x) for x in t[1:]]) + "\n")
    r3 = _make(tree, "nightly", "NIGHTLY_DATE=2025-04-03", "NIGHTLY_SWEEP=resume", *common, dry=False, check=False)
    assert r3.returncode != 0
    assert f"REGRESSION: {n_unreached} target(s) lost since 2025-04-02" in r3.stderr
    report = (nightly / "2025-04-03" / "report.md").read_text()
    assert "**REGRESSION**" in report and f"Targets that became unreachable ({n_unreached})" in report
    # a threshold above the loss: the same night passes
    r4 = _make(tree, "nightly", "NIGHTLY_DATE=2025-04-03", "NIGHTLY_SWEEP=resume", f"NIGHTLY_MAX_LOST={n_unreached}",
               *common, dry=False)
    assert "REGRESSION" not in r4.stderr


def test_the_rock_wall_maps_follow_their_sweep(tree):
    _touch(tree / "configs" / "rock-wall.toml")
    out = _make(tree, "figures").stdout
    assert "sweep --config configs/rock-wall.toml" in out and "configs/paper.toml" not in out
    assert "plot wall results/rock-wall --misses -o results/figures/wall-map-rock-wall.png" in out
    assert "plot wall results/rock-wall --view 3d -o results/figures/wall-3d-rock-wall.png" in out
    assert "rock-wall-two-ropes" not in out


def test_the_two_rope_rock_wall_maps_follow_their_sweep(tree):
    _touch(tree / "configs" / "rock-wall-two-ropes.toml")
    out = _make(tree, "figures").stdout
    assert "sweep --config configs/rock-wall-two-ropes.toml" in out and "configs/rock-wall.toml" not in out
    for view, name in (("--misses", "wall-map"), ("--view 3d", "wall-3d")):
        assert (f"plot wall results/rock-wall-two-ropes {view} -o results/figures/{name}-rock-wall-two-ropes.png"
                in out)


def test_the_k_jump_figure_follows_its_graphs(tree):
    _touch(tree / "configs" / "routes-paper.toml")
    out = _make(tree, "figures").stdout
    assert "graph --config configs/routes-paper.toml --jobs 2 --out results/routes-paper" in out
    assert "configs/routes-two-ropes.toml" not in out and "sweep --config" not in out
    assert ("plot reach results/routes-paper results/routes-two-ropes --from -1 -9 --from 0 -12" in out
            and "-o results/figures/reach-by-jumps.png" in out)
