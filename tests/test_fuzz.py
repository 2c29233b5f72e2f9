"""Property-based fuzzing of the command line's input (issue 13): random type-correct and
type-wrong values in every config field, and random plan JSON.  Whatever the input: the exit
code is 0, 1 or 2, there is never a traceback, and no existing dataset changes.

Kept out of the solver's hot path: configs go to ``sweep`` on an existing dataset of another
config (refused before any worker starts, or at the config check), plans to ``validate``
(simplified replay only) and, fewer, to ``plot jump``.  In-process with click's CliRunner."""

from __future__ import annotations

import dataclasses
import json
import math
import re

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from clio_reach.cli import main

from .test_bad_input import PLAN, mutate, other_config_results, snapshot

DEPRECATED = re.compile(r"clio-reach: warning: .*: the flat robot keys are deprecated \(read as before")


def FUZZ(n: int):
    return settings(max_examples=n, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)


def _config_fields() -> list[str]:
    """Every key of every section (dataclass sections from the dataclasses themselves, so a new
    field is fuzzed without editing this list), as mutate()'s "section__key" paths."""
    from clio_reach.config import SweepSettings
    from clio_reach.physics.model import RobotParams
    from clio_reach.jump.ocp import OCPSettings, Weights
    from clio_reach.jump.planner import CheckSettings

    keys = [f"{sec}__{f.name}" for sec, cls in (("robot", RobotParams), ("ocp", OCPSettings), ("weights", Weights),
                                                ("checks", CheckSettings), ("sweep", SweepSettings))
            for f in dataclasses.fields(cls) if f.name != "grid"]
    return keys + ["name", "jump__p0_m", "sweep__grid__x_m", "sweep__grid__y_m", "sweep__grid__z_m"]


FIELDS = _config_fields()

SCALARS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e308, -1e308, 1.7e308, 0.5, 12.0]),
    st.integers(min_value=-(2 ** 63), max_value=2 ** 63 - 1),
    st.sampled_from([0, 1, 2, 30, 1000, 10 ** 6, 2 ** 63 - 1]),
    st.booleans(),
    st.text(max_size=8),
    st.sampled_from(["", "a\x00b", "/tmp/x", "../../..", "..", "dirac", "shooting", "yes", "1.6"]),
)
VALUES = st.one_of(
    SCALARS,
    st.lists(SCALARS, max_size=4),
    st.lists(st.floats(-30.0, 30.0), min_size=3, max_size=3),
    st.fixed_dictionaries({"start": SCALARS, "stop": SCALARS, "step": SCALARS}),
    st.dictionaries(st.sampled_from(["start", "stop", "step", "x"]), SCALARS, max_size=3),
)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return other_config_results(tmp_path_factory.mktemp("fuzz"))


def _no_traceback(result, what):
    assert result.exception is None or isinstance(result.exception, SystemExit), (what, repr(result.exception))
    assert "Traceback" not in result.output, what
    assert result.exit_code in (0, 1, 2), (what, result.exit_code, result.output)


@FUZZ(250)
@given(changes=st.dictionaries(st.sampled_from(FIELDS), VALUES, min_size=1, max_size=3))
def test_random_config_values_exit_0_1_or_2_without_traceback(changes, dataset, tmp_path_factory):
    try:
        text = mutate(**changes)
    except TypeError:
        return  # not expressible in TOML by the small writer
    work = tmp_path_factory.mktemp("cfg")
    cfg = work / "cfg.toml"
    cfg.write_text(text, encoding="utf-8")
    before = snapshot(dataset)
    result = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(dataset), "--no-progress",
                                       "--jobs", "1"])
    _no_traceback(result, text)
    event(f"exit code {result.exit_code}")
    if result.exit_code == 2:
        # the error's one line; a config that writes the robot's flat keys (as mutate() does)
        # also gets its one deprecation line (docs/config.md, [robot]), before the error
        lines = [ln for ln in result.stderr.splitlines() if ln.strip() and not DEPRECATED.match(ln)]
        assert len(lines) == 1 and lines[0].startswith("clio-reach: error: "), (text, result.stderr)
    assert snapshot(dataset) == before, text
    assert not (work / "results").exists()


JSON = st.recursive(
    st.one_of(st.none(), st.booleans(), st.floats(allow_nan=True, allow_infinity=True),
              st.integers(-(2 ** 70), 2 ** 70), st.text(max_size=6)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=12)
PLAN_VALUE = st.one_of(
    JSON,
    st.sampled_from([0, -1, 1e9, 1e308, math.nan, math.inf, "1.6", [0, 0, 0], [1.0, 0.0], [[1.0], [0.0], [0.0]],
                     None, "laser", [math.nan] * 3]),
    st.lists(st.floats(-300.0, 300.0), min_size=1, max_size=40),
)


def _plans():
    changed = st.dictionaries(st.sampled_from(sorted(PLAN) + ["path_v_mps", "thresholds_m", "extra"]),
                              PLAN_VALUE, min_size=1, max_size=3).map(lambda c: {**PLAN, **c})
    dropped = st.sets(st.sampled_from(sorted(PLAN)), min_size=1, max_size=2).map(
        lambda ks: {k: v for k, v in PLAN.items() if k not in ks})
    return st.one_of(changed, changed, dropped, JSON)


def _run_plan(argv, plan, tmp_path_factory):
    work = tmp_path_factory.mktemp("plan")
    path = work / "plan.json"
    path.write_text(json.dumps(plan), encoding="utf-8")
    result = CliRunner().invoke(main, [a.format(plan=path, tmp=work) for a in argv])
    _no_traceback(result, json.dumps(plan)[:500])
    event(f"exit code {result.exit_code}")
    return result


@FUZZ(200)
@given(plan=_plans())
def test_random_plans_validate_exit_0_1_or_2_without_traceback(plan, tmp_path_factory):
    _run_plan(["validate", "{plan}"], plan, tmp_path_factory)


@FUZZ(40)
@given(plan=_plans())
def test_random_plans_plot_jump_exit_0_1_or_2_without_traceback(plan, tmp_path_factory):
    _run_plan(["plot", "jump", "{plan}", "-o", "{tmp}/jump.png"], plan, tmp_path_factory)
