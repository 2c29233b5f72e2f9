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
from clio_reach.sweeps.store import STATUSES, load_results

CLI = [str(Path(sys.executable).with_name("clio-reach"))]

# a valid, tiny sweep: one chain of two targets (+ the mirrored one)
BASE = {
    "name": "tiny",
    "robot": {},
    "ocp": {"n_intervals": 12, "max_iter": 80, "max_cpu_time_s": 0.5},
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
    from clio_reach.sweeps.store import SweepStore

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
    ("mass 0", mutate(robot__mass_kg=0.0), SWEEP, "robot.mass_kg", "0.0", "a number >= 0.01"),
    ("mass < 0", mutate(robot__mass_kg=-5.0), SWEEP, "robot.mass_kg", "-5.0", "a number >= 0.01"),
    ("mass 1e-300", mutate(robot__mass_kg=1e-300), SWEEP, "robot.mass_kg", "1e-300", "a number >= 0.01 and <= 1000 [kg]"),
    ("Tth 0", mutate(robot__tth_s=0.0), SWEEP, "robot.tth_s", "0.0", "a number >= 0.0001"),
    ("Fr_max < 0", mutate(robot__fr_max_N=-200.0), SWEEP, "robot.fr_max_N", "-200.0", "a number >= 0.01"),
    ("Fu_max 0", mutate(robot__fu_max_N=0), SWEEP, "robot.fu_max_N", "0", "a number >= 0.01"),
    ("Fu_max 1e-300", mutate(robot__fu_max_N=1e-300), SWEEP, "robot.fu_max_N", "1e-300", "a number >= 0.01"),
    ("mu < 0 (config)", mutate(sweep__mu=[0.7, -0.1]), SWEEP, "sweep.mu[1]", "-0.1", "friction coefficient >= 0"),
    ("mu < 0 (--mu)", mutate(), SWEEP + ["--mu", "0.5,-0.2"], "--mu", "-0.2", "friction coefficient >= 0"),
    ("mu not a number", mutate(), SWEEP + ["--mu", "high"], "--mu", "'high'", "numbers, e.g. --mu 0.7"),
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
    ("--jobs 0", mutate(), ["sweep", "--config", "{cfg}", "--jobs", "0"], "--jobs", "0", "an integer from 1 to"),
    ("--jobs < 0", mutate(), ["sweep", "--config", "{cfg}", "--jobs", "-2"], "--jobs", "-2", "an integer from 1 to"),
    ("sweep.jobs < 0", mutate(sweep__jobs=-1), SWEEP, "sweep.jobs", "-1", "an integer from 0 to"),
    ("time limit 0", mutate(sweep__target_time_limit_s=0.0), SWEEP, "sweep.target_time_limit_s", "0.0", ">= 0.1"),
    ("time limit 1e-300", mutate(sweep__target_time_limit_s=1e-300), SWEEP, "sweep.target_time_limit_s", "1e-300",
     "a number >= 0.1 and <= 3600 [s]"),
    ("wall time 1e-300", mutate(ocp__max_cpu_time_s=1e-300), SWEEP, "ocp.max_cpu_time_s", "1e-300", ">= 0.01"),
    ("tf_min 1e-300", mutate(ocp__tf_min_s=1e-300), SWEEP, "ocp.tf_min_s", "1e-300", ">= 0.001"),
    ("verify tol 1e-300", mutate(checks__verify_tol_m=1e-300), SWEEP, "checks.verify_tol_m", "1e-300", ">= 1e-09"),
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


def assert_refused(argv, root: Path, field: str, value: str, allowed: str):
    """The CLI run in-process: exit code 2, one line naming field, value and what is allowed,
    no traceback, nothing written under ``root``."""
    before = snapshot(root)
    result = CliRunner().invoke(main, argv)
    assert result.exit_code == 2, (result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert result.stdout == ""
    _check_one_line(result.stderr, field, value, allowed)
    assert snapshot(root) == before, "bad input must not write anything"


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
    assert_refused(argv, work, field, value, allowed)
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
    assert result.exit_code in (0, 1, 2), (text, result.output)
    event(f"exit code {result.exit_code}")
    if result.exit_code == 1:  # a machine so busy that every target hit its time limit
        assert "none of the" in result.stderr and "got a result" in result.stderr, result.stderr
        df = load_results(out)
        assert set(df["status"]) <= {"timeout", "error", "excluded"}, df["status"].value_counts()
        return
    if result.exit_code == 2:
        line = result.stderr.strip()
        assert "\n" not in line and line.startswith("clio-reach: error: "), (text, result.stderr)
        assert ": got " in line and ("allowed: " in line or "Invalid value" in line), line
        assert not out.exists(), "bad input must not write anything"
    else:
        df = load_results(out)
        assert len(df) > 0 and set(df["status"]) <= set(STATUSES)
        assert not df.duplicated(["mu", "x_m", "y_m", "z_m"]).any()


# --- issue 13: bounds, sizes, names, plans, write failures ---------------------------------------

import dataclasses  # noqa: E402
import json  # noqa: E402

from clio_reach.config import MAX_TARGETS, max_jobs  # noqa: E402

# a type-correct plan (no solve needed: every case below fails in the check, before any replay)
PLAN = {"p0_m": [0.24, 0.0, -8.0], "target_m": [2.5, 0.05, -20.46], "normal": [1.0, 0.0, 0.0],
        "tangent": [0.0, 1.0, 0.0], "fun_N": 120.0, "fut_N": 3.0, "fr_N": [-50.0] * 12, "tf_s": 1.6,
        "tth_s": 0.025, "mass_kg": 5.0, "mu": 0.7, "impulse_model": "dirac",
        "path_t_s": [0.0, 0.8, 1.6], "path_m": [[0.24, 0.0, -8.0], [1.5, 0.0, -14.0], [2.5, 0.05, -20.46]]}


def plan_text(**changes) -> str:
    d = dict(PLAN)
    for k, v in changes.items():
        if v is None and k.startswith("drop_"):
            d.pop(k[5:])
        else:
            d[k] = v
    return json.dumps(d)


def _numeric_fields():
    """Every float and int field of the dataclass sections, at 1e308 (or 2**63 - 1)."""
    from clio_reach.physics.model import RobotParams
    from clio_reach.jump.ocp import OCPSettings, Weights
    from clio_reach.jump.planner import CheckSettings

    out = []
    for sec, cls in (("robot", RobotParams), ("ocp", OCPSettings), ("weights", Weights), ("checks", CheckSettings)):
        for f in dataclasses.fields(cls):
            if isinstance(f.default, bool) or not isinstance(f.default, (int, float)):
                continue
            huge = 9223372036854775807 if isinstance(f.default, int) else 1e308
            out.append((f"{sec}.{f.name} huge", mutate(**{f"{sec}__{f.name}": huge}), SWEEP,
                        f"{sec}.{f.name}", str(huge) if isinstance(huge, int) else "1e+308", "<="
                        if isinstance(f.default, float) else "an integer from"))
    return out


BIG_AXIS = {"start": 0.001, "stop": 100.0, "step": 0.001}  # 100000 values
PLOT_JUMP = ["plot", "jump", "{plan}", "-o", "{tmp}/jump.png"]
VALIDATE = ["validate", "{plan}"]
ISSUE13 = _numeric_fields() + [
    # 1. silent corruption: a time limit of 1e308
    ("time limit 1e308", mutate(sweep__target_time_limit_s=1e308), SWEEP, "sweep.target_time_limit_s", "1e+308",
     "<= 3600"),
    ("retry_miss_m 1e308", mutate(sweep__retry_miss_m=1e308), SWEEP, "sweep.retry_miss_m", "1e+308", "<= 100"),
    ("store_every_s -1", mutate(sweep__store_every_s=-1.0), SWEEP, "sweep.store_every_s", "-1.0", ">= 0"),
    ("store_every_s 1e308", mutate(sweep__store_every_s=1e308), SWEEP, "sweep.store_every_s", "1e+308",
     "<= 3600"),
    ("screen_intervals huge", mutate(sweep__screen_intervals=10**6), SWEEP, "sweep.screen_intervals", "1000000",
     "an integer from 2 to 1000"),
    ("n_intervals 1000000 (hung)", mutate(ocp__n_intervals=1000000), SWEEP, "ocp.n_intervals", "1000000",
     "an integer from 2 to 1000"),
    ("mu 1e308", mutate(sweep__mu=[1e308]), SWEEP, "sweep.mu[0]", "1e+308", "<= 10"),
    ("obstacle cone 1e308", mutate() + PILLAR.replace("0.1411", "1e308"), SWEEP,
     "scene.obstacles[0].radius_per_depth", "1e+308", "<= 100"),
    ("p0 1e308", mutate(jump__p0_m=[1e308, 0.0, -8.0]), SWEEP, "jump.p0_m[0]", "1e+308", "a coordinate from"),
    # 2. exhausting the machine
    ("--jobs 1000", mutate(), ["sweep", "--config", "{cfg}", "--jobs", "1000"], "--jobs", "1000",
     f"an integer from 1 to {max_jobs()}"),
    ("sweep.jobs 1000", mutate(sweep__jobs=1000), SWEEP, "sweep.jobs", "1000", f"from 0 to {max_jobs()}"),
    ("10^7 targets", mutate(sweep__grid__x_m={"start": 0.01, "stop": 10.0, "step": 0.01},
                            sweep__grid__y_m={"start": 0.0, "stop": 5.0, "step": 0.01},
                            sweep__grid__z_m={"start": -25.0, "stop": -5.0, "step": 1.0}), SWEEP,
     "sweep.grid", "targets", f"at most {MAX_TARGETS} targets"),
    ("10^15 targets", mutate(sweep__grid__x_m=BIG_AXIS, sweep__grid__y_m=BIG_AXIS,
                             sweep__grid__z_m={"start": -100.0, "stop": -0.001, "step": 0.001}), SWEEP,
     "sweep.grid", "targets", "--max-targets"),
    ("an axis of 10^6 values", mutate(sweep__grid__y_m={"start": 0.0, "stop": 1000.0, "step": 0.001}), SWEEP,
     "sweep.grid.y_m", "", "at most 100000 values"),
    # 4. tracebacks
    ("--target equal to p0", mutate(), SOLVE + ["0.24", "0", "-8"], "--target", "[0.24, 0.0, -8.0]",
     "at least 0.01 m from the lift-off point"),
    ("grid step 5e-324", mutate(sweep__grid__y_m={"start": 0.0, "stop": 1.0, "step": 5e-324}), SWEEP,
     "sweep.grid.y_m.step", "5e-324", "a step of at least 0.001 m"),
    ("grid bounds +-1.7e308", mutate(sweep__grid__y_m={"start": -1.7e308, "stop": 1.7e308, "step": 1.0}), SWEEP,
     "sweep.grid.y_m.start", "-1.7e+308", "a coordinate from -1000 to 1000"),
    ("grid value 1.7e308", mutate(sweep__grid__x_m=[0.754, 1.7e308]), SWEEP, "sweep.grid.x_m[1]", "1.7e+308",
     "a coordinate"),
    ("name with a NUL", mutate().replace('name = "tiny"', 'name = "a\\u0000b"'), SWEEP, "name", "'a\\x00b'",
     "not a path"),
    # 5. a name is not a path
    ("name /tmp/...", mutate(name="/tmp/clio-reach-escape"), SWEEP, "name", "'/tmp/clio-reach-escape'", "not a path"),
    ("name ../../..", mutate(name="../../.."), SWEEP, "name", "'../../..'", "not a path"),
    ("name ..", mutate(name=".."), SWEEP, "name", "'..'", "not a path"),
    # 7. silently wrong
    ("--mu repeated", mutate(), SWEEP + ["--mu", "0.5", "--mu", "0.5"], "--mu", "0.5,0.5", "distinct"),
    ("--target 0 0 0", mutate(), SOLVE + ["0", "0", "0"], "--target", "[0.0, 0.0, 0.0]", "below the anchor"),
    ("solve --plot x.bmp", mutate(), SOLVE + ["2", "0", "-12", "--plot", "x.bmp"], "--plot", "x.bmp", ".png"),
    ("solve --plot a folder", mutate(), SOLVE + ["2", "0", "-12", "--plot", "{tmp}"], "--plot", "work",
     "not an existing folder"),
    ("--experiment unknown", mutate(), ["solve", "--config", "{cfg}", "--experiment", "exp9"], "--experiment",
     "exp9", "this config has none"),
    ("nightly --max-slowdown-pct nan", None, ["nightly", "--results", "{ds}", "--reports", "{tmp}/rep",
                                              "--max-slowdown-pct", "nan"], "--max-slowdown-pct", "nan",
     "a negative one disables the check"),
    ("nightly --jobs 1000", None, ["nightly", "--results", "{ds}", "--reports", "{tmp}/rep", "--jobs", "1000"],
     "--jobs", "1000", "an integer from 0 to"),
    ("plot slices --bands 100000", None, ["plot", "slices", "{ds}", "--bands", "100000", "-o", "{tmp}/s.png"],
     "--bands", "100000", "a whole number from 1 to 1"),
    ("plot map -o a folder", None, ["plot", "map", "{ds}", "-o", "{tmp}"], "-o", "work", "not an existing folder"),
    ("plot --color unknown", None, ["plot", "map", "{ds}", "--color", "speed"], "--color", "'speed'",
     "is not one of"),
    ("plot --mu repeated", None, ["plot", "map", "{ds}", "--mu", "0.7", "--mu", "0.7"], "--mu", "0.7,0.7",
     "distinct"),
] + [
    (f"{cmd[0]}: {what}", text, cmd, field, value, allowed)
    for cmd in (PLOT_JUMP, VALIDATE)
    for what, text, field, value, allowed in [
        ("NaN in fr_N", plan_text(fr_N=[-50.0, math.nan]), "plan.fr_N[1]", "nan", "a finite number"),
        ("inf fun_N", plan_text(fun_N=math.inf), "plan.fun_N", "inf", "a finite number"),
        ("2-element p0_m", plan_text(p0_m=[0.24, 0.0]), "plan.p0_m", "[0.24, 0.0]", "a list of 3 numbers"),
        ("nested p0_m", plan_text(p0_m=[[0.24], [0.0], [-8.0]]), "plan.p0_m[0]", "[0.24]", "a finite number"),
        ("mass 0", plan_text(mass_kg=0), "plan.mass_kg", "0", "> 0"),
        ("path_m null", plan_text(path_m=None), "plan.path_m", "None", "a list of 3 points"),
        ("deeply nested JSON", "[" * 100000 + "]" * 100000, "PLAN", "plan.json", "nested too deeply"),
        ("3 million controls", plan_text(fr_N=[-1.0] * 3_000_000), "plan.fr_N", "a list of 3000000 values",
         "a list of 1 to 10000 numbers"),
        ("tf_s 1e9", plan_text(tf_s=1e9), "plan.tf_s", "1000000000.0", "<= 60"),
        ("impulse_model laser", plan_text(impulse_model="laser"), "plan.impulse_model", "'laser'", "'dirac'"),
        ("mu -1", plan_text(mu=-1), "plan.mu", "-1", ">= 0"),
        ("normal 0", plan_text(normal=[0, 0, 0]), "plan.normal", "[0, 0, 0]", "a unit vector"),
        ("tf_s a string", plan_text(tf_s="1.6"), "plan.tf_s", "'1.6'", "a JSON number"),
        ("target = p0", plan_text(target_m=[0.24, 0.0, -8.0]), "plan.target_m", "[0.24, 0.0, -8.0]",
         "at least 0.01 m from p0_m"),
    ]
]


def _tiny_dataset(tmp: Path) -> Path:
    """A stored dataset of the tiny config (rows written directly: no solve)."""
    from clio_reach.config import load_config_text
    from clio_reach.sweeps.store import SweepStore

    cfg = load_config_text(mutate(), "tiny")
    out = tmp / "ds"
    rows = [{"mu": 0.7, "x_m": 0.754, "y_m": y, "z_m": -14.0, "status": "reachable", "winch_energy_J": 10.0 + y,
             "miss_distance_m": 0.0, "p0_m": [0.24, 0.0, -8.0]} for y in (0.0, 0.5, -0.5)]
    with SweepStore(out, cfg.result_hash(), cfg.source_text, cfg.name).lock() as s:
        s.append(rows)
    return out


@pytest.mark.parametrize("case", ISSUE13, ids=[c[0] for c in ISSUE13])
def test_issue13_bad_input_is_one_line_exit_2_and_writes_nothing(case, tmp_path, monkeypatch):
    what, text, argv, field, value, allowed = case
    work = tmp_path / "work"
    work.mkdir()
    subs = {"cfg": str(work / "cfg.toml"), "tmp": str(work), "plan": str(work / "plan.json")}
    if argv[0] in ("plot", "validate") and "{plan}" in argv:
        (work / "plan.json").write_text(text)
    elif text is not None:
        (work / "cfg.toml").write_text(text)
    if "{ds}" in " ".join(argv):
        subs["ds"] = str(_tiny_dataset(tmp_path))
    argv = [a.format(**subs) for a in argv]
    monkeypatch.chdir(work)
    assert_refused(argv, tmp_path, field, value, allowed)


WRITE_FAILS = [
    ("plot map", ["plot", "map", "{ds}", "-o", "{ro}/map.png"]),
    ("plot friction", ["plot", "friction", "{ds}", "-o", "{ro}/friction.png"]),
    ("plot jump", ["plot", "jump", "{plan}", "-o", "{ro}/jump.png"]),
    ("nightly --reports", ["nightly", "--results", "{ds}", "--reports", "{ro}/reports", "--no-figures"]),
]


@pytest.mark.parametrize("what, argv", WRITE_FAILS, ids=[w[0] for w in WRITE_FAILS])
def test_a_write_failure_outside_sweep_is_one_line_and_exit_1(what, argv, tmp_path, monkeypatch):
    (tmp_path / "plan.json").write_text(plan_text())
    subs = {"ds": str(_tiny_dataset(tmp_path)), "ro": "/proc/clio-reach-test", "plan": str(tmp_path / "plan.json")}
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, [a.format(**subs) for a in argv])
    assert result.exit_code == 1, (result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    lines = [ln for ln in result.stderr.splitlines() if ln.strip() and "warning" not in ln]
    assert len(lines) == 1 and lines[0].startswith("clio-reach: error: writing "), result.stderr
    assert "/proc/clio-reach-test" in lines[0]


# time limits no busy machine reaches for these tiny problems (BASE's 0.5 s per IPOPT call can be)
GENEROUS = {"sweep__target_time_limit_s": 60.0, "ocp__max_cpu_time_s": 30.0}


def test_solve_plot_on_an_unwritable_path_prints_the_plan_first_and_exits_1(tmp_path):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(mutate(**GENEROUS))
    result = CliRunner().invoke(main, ["solve", "--config", str(cfg), "--target", "0.754", "0", "-14", "--json",
                                       "--plot", "/proc/clio-reach-test/jump.png"])
    assert result.exit_code == 1, (result.output, result.exception)
    plan = json.loads(result.stdout)  # the plan is kept
    assert plan["status"] == "verified"
    line = result.stderr.strip()
    assert "\n" not in line and line.startswith("clio-reach: error: writing /proc/clio-reach-test/jump.png failed")
    assert "the plan was printed above" in line


def test_sweep_mu_repeated_sweeps_every_value(tmp_path):
    """`sweep --mu 0.5 --mu 0.9` swept only 0.9; repeat and comma forms are the same."""
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(mutate(sweep__grid__y_m=[0.0], **GENEROUS))
    for i, argv in enumerate((["--mu", "0.5", "--mu", "0.9"], ["--mu", "0.5,0.9"])):
        out = tmp_path / f"out{i}"
        # no --no-progress: stderr is no terminal here, so no progress bar frames either
        result = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(out), "--jobs", "1", *argv])
        assert result.exit_code == 0, result.output
        assert sorted(set(load_results(out)["mu"])) == [0.5, 0.9]
        assert "\r" not in result.stderr and "target/s" not in result.stderr


def test_a_sweep_whose_every_target_is_lost_exits_1(tmp_path, monkeypatch):
    """Every target raises in its worker (stored as error): the sweep exits non-zero."""
    from clio_reach.sweeps.runner import FAULT_ENV

    cfg = tmp_path / "cfg.toml"
    cfg.write_text(mutate(sweep__grid__y_m=[0.0], **GENEROUS))
    monkeypatch.setenv(FAULT_ENV, "raise:0.754,0,-14")
    result = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(tmp_path / "out"), "--jobs", "1",
                                       "--no-progress"])
    assert result.exit_code == 1, result.output
    assert "none of the 1 target(s) planned in this run got a result" in result.stderr


def test_solve_of_an_unreachable_target_shows_the_miss_distance_not_an_infeasible_push():
    from clio_reach.cli import format_plan_table

    d = {"status": "unverified", "reason": "replay misses the target by 0.8 m", "solver_status": "Infeasible_Problem_Detected",
         "miss_distance_m": 0.812, "final_error_m": math.nan, "iterations": 41, "attempts": 3,
         "warm_start": "cold", "solve_time_s": 0.2, "tf_s": 3.0, "fun_N": 999.0}
    text = format_plan_table(d, verified=False)
    assert "miss distance [m]  0.812 (the closest" in text and "replay misses the target" in text
    assert "out of reach: the best jump lands 0.812 m from the target" in text
    assert "Fun [N]" not in text and "tf [s]" not in text


def test_plot_jump_help_states_its_default_output_and_the_choices():
    jump = CliRunner().invoke(main, ["plot", "jump", "--help"])
    assert "<plan file stem>-jump.png" in " ".join(jump.output.split())
    view = CliRunner().invoke(main, ["plot", "map", "--help"])
    assert "[winch_energy_J|" in view.output and "min|max|median" in view.output


def test_importing_the_cli_imports_no_numerical_library():
    """`clio-reach --help` must be fast (issue 16): the subcommands import what they need."""
    code = ("import sys, clio_reach.cli\n"
            "print(sorted(m for m in ('casadi', 'scipy', 'pandas', 'pyarrow', 'matplotlib') if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.strip() == "[]", p.stdout + p.stderr
    help_ = subprocess.run(CLI + ["--help"], capture_output=True, text=True, timeout=120)
    assert help_.returncode == 0
    for cmd in ("solve", "sweep", "summary", "plot", "validate", "nightly"):
        assert f"  {cmd} " in help_.stdout


def test_planning_a_jump_imports_no_scipy_integrate_pandas_or_matplotlib():
    """`clio-reach solve` (issue 16): the compiled replay serves the plan, so scipy.integrate
    (~0.27 s of imports) comes only with scipy's replay, and the table needs neither pandas,
    pyarrow nor matplotlib."""
    code = ("import sys, numpy as np\n"
            "from clio_reach.config import load_config_text, make_planner\n"
            "cfg = load_config_text(open('configs/paper.toml').read().replace('n_intervals = 30', 'n_intervals = 12'))\n"
            "plan = make_planner(cfg).plan(cfg.p0_m, np.array([1.0, 1.0, -10.0]), 0.7)\n"
            "print(plan.verified, sorted(m for m in ('scipy.integrate', 'pandas', 'pyarrow', 'matplotlib') "
            "if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       cwd=Path(__file__).resolve().parents[1])
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["True", "[]"], p.stdout


def test_tf_min_of_a_pulse_on_tth_only_has_to_exceed_tth():
    """The push [0, Tth] is a control interval of its own: tf_min_s only has to exceed Tth (it
    was N Tth, 12 x 0.025 s here); tf_min_s = Tth is rejected."""
    from clio_reach.config import load_config_text
    from clio_reach.errors import InputError

    ok = mutate(ocp__impulse_model="gaussian", ocp__tf_min_s=0.03, robot__tth_s=0.025)
    assert load_config_text(ok).ocp.tf_min_s == 0.03
    with pytest.raises(InputError, match="ocp.tf_min_s"):
        load_config_text(mutate(ocp__impulse_model="gaussian", ocp__tf_min_s=0.025, robot__tth_s=0.025))
