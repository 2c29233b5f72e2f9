"""Bad input: one clear line (field, value, what is allowed), exit code 2, no traceback, and
nothing written -- for every case of issue 5, through the CLI; plus a property test over random
valid-or-invalid configs."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from clio_reach.cli import main
from clio_reach.store import STATUSES, load_results

CLI = [str(Path(sys.executable).with_name("clio-reach"))]

# a valid, tiny sweep: one chain of two targets (+ the mirrored one)
BASE = {
    "name": "tiny",
    "robot": {},
    "ocp": {"n_intervals": 12, "max_iter": 80, "max_wall_time_s": 0.5},
    "weights": {},
    "checks": {},
    "jump": {"p0_m": [0.24, 0.0, -8.0]},
    "sweep": {"mu": [0.7], "screen_intervals": 8, "target_time_limit_s": 1.0,
              "grid": {"x_m": [0.754], "y_m": [0.0, 0.5], "z_m": [-14.0]}},
}

PILLAR = '\n[[scene.obstacles]]\nkind = "half_cone"\napex_m = [0.0, 1.5, 0.0]\nradius_per_depth = 0.1411\n'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def to_toml(d: dict) -> str:
    """A small TOML writer for config dicts: top-level scalars, then [section] tables (the
    sweep grid as [sweep.grid])."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for sec, table in d.items():
        if not isinstance(table, dict):
            continue
        lines.append(f"[{sec}]")
        subs = {k: v for k, v in table.items() if isinstance(v, dict) and k == "grid"}
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items() if k not in subs]
        for k, v in subs.items():
            lines.append(f"[{sec}.{k}]")
            lines += [f"{a} = {_toml_value(b)}" for a, b in v.items()]
    return "\n".join(lines) + "\n"


def mutate(**changes) -> str:
    """BASE with changes: key "section.key" (or "section.grid.key") -> value (None removes it)."""
    import copy

    d = copy.deepcopy(BASE)
    for path, value in changes.items():
        *parents, key = path.split("__")
        t = d
        for p in parents:
            t = t.setdefault(p, {})
        if value is None:
            t.pop(key, None)
        else:
            t[key] = value
    return to_toml(d)


def snapshot(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) if p.is_file() else "dir"
            for p in sorted(root.rglob("*"))}


def other_config_results(tmp: Path) -> Path:
    """A results folder made by another config (a different robot mass)."""
    from clio_reach.config import load_config_text
    from clio_reach.store import SweepStore

    cfg = load_config_text(mutate(robot__mass_kg=6.0), "other")
    out = tmp / "taken"
    with SweepStore(out, cfg.result_hash(), cfg.source_text, cfg.name).lock() as s:
        s.append([{"mu": 0.7, "x_m": 0.754, "y_m": 0.0, "z_m": -14.0, "status": "unreachable"}])
    return out


def _not_writable(tmp: Path) -> str:
    if os.geteuid() == 0:  # root writes anywhere it may: /proc refuses new folders even to root
        return "/proc/clio-reach-test/out"
    ro = tmp / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    return str(ro / "out")


# (id, config text or None, argv (with {cfg}, {tmp} placeholders), field, value, allowed)
SWEEP = ["sweep", "--config", "{cfg}", "--no-progress", "--jobs", "1"]
SOLVE = ["solve", "--config", "{cfg}", "--target"]
CASES = [
    ("malformed TOML", 'name = "x"\n[robot\nmass_kg = 5\n', SWEEP, "--config", "cfg.toml'", "valid TOML"),
    ("unreadable config", None, ["sweep", "--config", "{tmp}/missing.toml"], "--config", "missing.toml",
     "a readable TOML file"),
    ("unknown key", mutate(robot__mas_kg=5.0), SWEEP, "robot.mas_kg", "(unknown key)", "did you mean 'mass_kg'"),
    ("unknown section", mutate(sweeep={"mu": [0.7]}), SWEEP, "sweeep", "(unknown key)", "did you mean 'sweep'"),
    ("unknown grid key", mutate(sweep__grid__xm=[1.0]), SWEEP, "sweep.grid.xm", "(unknown key)",
     "did you mean 'x_m'"),
    ("missing p0", mutate(jump__p0_m=None), SWEEP, "jump.p0_m", "(missing)", "the lift-off point"),
    ("missing grid", mutate(sweep__grid=None), SWEEP, "sweep.grid", "(missing)", "x_m, y_m, z_m"),
    ("missing grid axis", mutate(sweep__grid__z_m=None), SWEEP, "sweep.grid.z_m", "(missing)", "a list of numbers"),
    ("missing step", mutate(sweep__grid__y_m={"start": 0.0, "stop": 1.0}), SWEEP, "sweep.grid.y_m.step",
     "(missing)", "a number"),
    ("string for a number", mutate(robot__mass_kg="heavy"), SWEEP, "robot.mass_kg", "'heavy'", "a number"),
    ("bool for a number", mutate(robot__tth_s=True), SWEEP, "robot.tth_s", "True", "a number"),
    ("float for an integer", mutate(ocp__n_intervals=12.5), SWEEP, "ocp.n_intervals", "12.5", "an integer"),
    ("p0 of two numbers", mutate(jump__p0_m=[0.24, 0.0]), SWEEP, "jump.p0_m", "[0.24, 0.0]", "a list of 3 numbers"),
    ("bad choice", mutate(ocp__impulse_model="delta"), SWEEP, "ocp.impulse_model", "'delta'", "'dirac' or 'gaussian'"),
    ("bad backend", mutate(sweep__backend="spark"), SWEEP, "sweep.backend", "'spark'", "'loky' or 'dask'"),
    ("degree 10", mutate(ocp__degree=10), SWEEP, "ocp.degree", "10", "an integer from 1 to 9"),
    ("bad transcription", mutate(ocp__transcription="euler"), SWEEP, "ocp.transcription", "'euler'",
     "'collocation' or 'shooting'"),
    ("0 RK4 steps", mutate(ocp__substeps=0), SWEEP, "ocp.substeps", "0", "an integer from 1 to 20"),
    ("mass 0", mutate(robot__mass_kg=0.0), SWEEP, "robot.mass_kg", "0.0", "a number > 0"),
    ("mass < 0", mutate(robot__mass_kg=-5.0), SWEEP, "robot.mass_kg", "-5.0", "a number > 0"),
    ("Tth 0", mutate(robot__tth_s=0.0), SWEEP, "robot.tth_s", "0.0", "a number > 0"),
    ("Fr_max < 0", mutate(robot__fr_max_N=-200.0), SWEEP, "robot.fr_max_N", "-200.0", "a number > 0"),
    ("Fu_max 0", mutate(robot__fu_max_N=0), SWEEP, "robot.fu_max_N", "0", "a number > 0"),
    ("mu < 0 (config)", mutate(sweep__mu=[0.7, -0.1]), SWEEP, "sweep.mu[1]", "-0.1", "friction coefficient >= 0"),
    ("mu < 0 (--mu)", mutate(), SWEEP + ["--mu", "0.5,-0.2"], "--mu", "-0.2", "friction coefficient >= 0"),
    ("mu not a number", mutate(), SWEEP + ["--mu", "high"], "--mu", "'high'", "friction coefficients >= 0"),
    ("mu repeated", mutate(sweep__mu=[0.7, 0.7]), SWEEP, "sweep.mu", "[0.7, 0.7]", "distinct"),
    ("no mu", mutate(sweep__mu=[]), SWEEP, "sweep.mu", "[]", "a non-empty list"),
    ("empty grid axis", mutate(sweep__grid__x_m=[]), SWEEP, "sweep.grid.x_m", "[]", "a non-empty list"),
    ("grid step 0", mutate(sweep__grid__y_m={"start": 0.0, "stop": 1.0, "step": 0.0}), SWEEP,
     "sweep.grid.y_m.step", "0.0", "a non-zero number with the sign of stop - start"),
    ("grid step of the wrong sign", mutate(sweep__grid__z_m={"start": -8.0, "stop": -20.0, "step": 1.0}), SWEEP,
     "sweep.grid.z_m.step", "1.0", "with the sign of stop - start = -12"),
    ("NaN mass", mutate(robot__mass_kg=math.nan), SWEEP, "robot.mass_kg", "nan", "a finite number"),
    ("infinite p0", mutate(jump__p0_m=[0.24, math.inf, -8.0]), SWEEP, "jump.p0_m[1]", "inf", "a finite number"),
    ("NaN mu", mutate(sweep__mu=[math.nan]), SWEEP, "sweep.mu[0]", "nan", "a finite number"),
    ("NaN in the grid", mutate(sweep__grid__y_m=[0.0, math.nan]), SWEEP, "sweep.grid.y_m[1]", "nan", "a finite number"),
    ("-inf step", mutate(sweep__grid__y_m={"start": 0.0, "stop": 1.0, "step": -math.inf}), SWEEP,
     "sweep.grid.y_m.step", "-inf", "a finite number"),
    ("NaN --mu", mutate(), SWEEP + ["--mu", "nan"], "--mu", "nan", "a finite friction coefficient"),
    ("p0 out of the leg's reach", mutate(jump__p0_m=[3.0, 0.0, -8.0]), SWEEP, "jump.p0_m", "[3.0, 0.0, -8.0]",
     "within the leg's reach"),
    ("p0 behind the wall", mutate(jump__p0_m=[-0.1, 0.0, -8.0]), SWEEP, "jump.p0_m", "[-0.1, 0.0, -8.0]",
     "in front of the wall"),
    ("p0 above the anchor", mutate(jump__p0_m=[0.24, 0.0, 1.0]), SWEEP, "jump.p0_m", "[0.24, 0.0, 1.0]",
     "below the anchor"),
    ("--from behind the wall", mutate(), SOLVE + ["2", "0", "-12", "--from", "-0.3", "0", "-8"], "--from",
     "[-0.3, 0.0, -8.0]", "in front of the wall"),
    ("target behind the wall", mutate(), SOLVE + ["-1", "0", "-12"], "--target", "[-1.0, 0.0, -12.0]",
     "a target in free space"),
    ("target above the anchor", mutate(), SOLVE + ["1", "0", "2"], "--target", "[1.0, 0.0, 2.0]",
     "a target in free space"),
    ("target inside an obstacle", mutate() + PILLAR, SOLVE + ["0.2", "1.5", "-5"], "--target", "[0.2, 1.5, -5.0]",
     "outside every obstacle"),
    ("NaN target", mutate(), SOLVE + ["nan", "0", "-12"], "--target", "nan", "finite numbers"),
    ("--out is a file", mutate(), SWEEP + ["--out", "{tmp}/afile"], "--out", "afile", "a folder, not a file"),
    ("--out not writable", mutate(), SWEEP + ["--out", "{ro}"], "--out", "out", "a folder"),
    ("--jobs 0", mutate(), ["sweep", "--config", "{cfg}", "--jobs", "0"], "--jobs", "0", "an integer >= 1"),
    ("--jobs < 0", mutate(), ["sweep", "--config", "{cfg}", "--jobs", "-2"], "--jobs", "-2", "an integer >= 1"),
    ("sweep.jobs < 0", mutate(sweep__jobs=-1), SWEEP, "sweep.jobs", "-1", "an integer >= 0"),
    ("time limit 0", mutate(sweep__target_time_limit_s=0.0), SWEEP, "sweep.target_time_limit_s", "0.0", "> 0"),
    ("tf_min >= tf_max", mutate(ocp__tf_min_s=9.0), SWEEP, "ocp.tf_min_s", "9.0", "< ocp.tf_max_s"),
    ("another config's results", mutate(), SWEEP + ["--out", "{taken}"], "--out", "taken",
     "one made by the same config; use --fresh"),
    ("--scheduler without dask", mutate(), SWEEP + ["--scheduler", "tcp://10.0.0.1:8786"], "--scheduler",
     "tcp://10.0.0.1:8786", "only with --backend dask"),
    ("summary of a folder that is no dataset", None, ["summary", "{tmp}"], "PATH", "", "a results folder"),
    ("a non-number option (click)", mutate(), ["sweep", "--config", "{cfg}", "--jobs", "many"], "--jobs",
     "'many'", "is not a valid integer"),
    ("a missing option (click)", mutate(), ["solve", "--config", "{cfg}"], "--target", "", "Missing option"),
]


def _check_one_line(stderr: str, field: str, value: str, allowed: str):
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    line = lines[0]
    assert line.startswith("clio-reach: error: "), line
    assert "Traceback" not in stderr
    assert field in line and value in line and allowed in line, line


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(case, tmp_path, monkeypatch):
    _, text, argv, field, value, allowed = case
    work = tmp_path / "work"
    work.mkdir()
    cfg = work / "cfg.toml"
    if text is not None:
        cfg.write_text(text)
    (work / "afile").write_text("not a folder")
    subs = {"cfg": str(cfg), "tmp": str(work), "taken": str(other_config_results(work))}
    if "{ro}" in argv:
        subs["ro"] = _not_writable(work)
    argv = [a.format(**subs) for a in argv]
    monkeypatch.chdir(work)
    before = snapshot(work)
    result = CliRunner().invoke(main, argv)
    assert result.exit_code == 2, (result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert result.stdout == ""
    _check_one_line(result.stderr, field, value, allowed)
    assert snapshot(work) == before, "bad input must not write anything"
    if "{ro}" in case[2] and os.geteuid() != 0:
        (work / "ro").chmod(0o700)


@pytest.mark.parametrize("argv, field", [
    (["sweep", "--config", "{cfg}", "--jobs", "0"], "--jobs"),
    (["sweep", "--config", "{cfg}", "--out", "{cfg}"], "--out"),
])
def test_the_installed_command_prints_one_line_and_exits_2(argv, field, tmp_path):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(mutate())
    before = snapshot(tmp_path)
    p = subprocess.run(CLI + [a.format(cfg=cfg) for a in argv], cwd=tmp_path, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and p.stdout == ""
    _check_one_line(p.stderr, field, "", "allowed")
    assert snapshot(tmp_path) == before


# --- property: random valid-or-invalid configs sweep or fail with a clear message ---------------

BAD = st.sampled_from([0.0, -1.0, math.nan, math.inf, -math.inf, True, "x", [1.0]])


def num(lo, hi):
    """Mostly valid numbers in [lo, hi], sometimes a bad value."""
    return st.one_of(st.floats(lo, hi), st.floats(lo, hi), BAD)


FIELDS = {
    "robot__mass_kg": num(2.0, 8.0),
    "robot__tth_s": num(0.01, 0.05),
    "robot__fr_max_N": num(100.0, 300.0),
    "robot__fu_max_N": num(300.0, 1500.0),
    "robot__leg_reach_m": num(0.3, 1.0),
    "ocp__n_intervals": st.sampled_from([8, 10, 12, 0, 1, 2.5, "ten", -4]),
    "ocp__degree": st.sampled_from([1, 2, 3, 0, 10, 3.0]),
    "ocp__impulse_model": st.sampled_from(["dirac", "gaussian", "delta", 1]),
    "ocp__terminal": st.sampled_from(["hard", "soft", "loose"]),
    "weights__w_E": num(0.0, 0.1),
    "checks__verify_tol_m": num(0.005, 0.05),
    "jump__p0_m": st.one_of(st.sampled_from([[0.24, 0.0], "p0", None]),
                            st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(
                                lambda v: [0.24 + v[0], v[1], -8.0 + 9.0 * v[2]])),
    "sweep__mu": st.one_of(st.sampled_from([[], [-0.5], [math.nan], "mu", [0.7, 0.7]]),
                           st.lists(st.floats(0.0, 1.5), min_size=1, max_size=2, unique=True)),
    "sweep__mirror": st.sampled_from(["auto", "yes", "no", "maybe"]),
    "sweep__grid__y_m": st.sampled_from([[0.0], [0.0, 0.5], {"start": 0.0, "stop": 0.5, "step": 0.5},
                                         [], {"start": 0.0, "stop": 0.5, "step": -0.5},
                                         {"start": 0.0, "stop": 0.5, "step": 0.0}, [0.0, math.nan]]),
    "sweep__grid__z_m": st.sampled_from([[-14.0], [-12.0], [5.0], [-14.0, "a"]]),
    "sweep__grid__x_m": st.sampled_from([[0.754], [1.2], [-1.0], [0.05]]),
    "robot__typo_kg": st.just(1.0),
}


@settings(max_examples=20, deadline=None, suppress_health_check=list(HealthCheck))
@given(changes=st.dictionaries(st.sampled_from(sorted(FIELDS)), st.none(), max_size=2).flatmap(
    lambda keys: st.fixed_dictionaries({k: FIELDS[k] for k in keys})))
def test_property_random_configs_sweep_or_fail_clearly(changes, tmp_path_factory):
    work = tmp_path_factory.mktemp("prop")
    try:
        text = mutate(**changes)
    except TypeError:
        return  # not expressible in TOML
    (work / "cfg.toml").write_text(text)
    out = work / "out"
    result = CliRunner().invoke(main, ["sweep", "--config", str(work / "cfg.toml"), "--out", str(out),
                                       "--no-progress", "--jobs", "2"])
    assert result.exception is None or isinstance(result.exception, SystemExit), (text, result.exception)
    assert "Traceback" not in result.output, text
    assert result.exit_code in (0, 2), (text, result.output)
    event(f"exit code {result.exit_code}")
    if result.exit_code == 2:
        line = result.stderr.strip()
        assert "\n" not in line and line.startswith("clio-reach: error: "), (text, result.stderr)
        assert ": got " in line and ("allowed: " in line or "Invalid value" in line), line
        assert not out.exists(), "bad input must not write anything"
    else:
        df = load_results(out)
        assert len(df) > 0 and set(df["status"]) <= set(STATUSES)
        assert not df.duplicated(["mu", "x_m", "y_m", "z_m"]).any()
