"""One engine (issues 31.1 and 34.1): `solve` plans a target as the sweep does and, warm-started
from a dataset (`solve --results`), reproduces its verdicts; a clock that stops a target in
any stage makes it a `timeout`, and a resume with the normal limits gives the verdicts of an
unhurried sweep, row for row."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import clio_reach
from clio_reach.config import load_config
from clio_reach.jump.pipeline import TargetRules
from clio_reach.status import EXCLUDED, REACHABLE, TIMEOUT, UNREACHABLE
from clio_reach.sweeps.chains import _planners, plan_target, target_planners, target_rules
from clio_reach.sweeps.runner import run_sweep
from clio_reach.sweeps.solve import solve_target
from clio_reach.sweeps.store import load_results

# a small grid across the frontier at mu = 0.7 (reachable and unreachable targets), mirrored
SMALL = """
name = "small-engine"
[ocp]
n_intervals = 12
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
screen_intervals = 8
[sweep.grid]
x_m = [0.754]
y_m = [0.0, 0.5, 1.0, 1.5, 2.0]
z_m = [-14.0, -10.0]
"""
HURRIED = "[ocp]\nmax_cpu_time_s = 0.01\n"   # the smallest safety net a config may set: below any IPOPT solve of a target
HURRIED_SWEEP = "screen_intervals = 8\ntarget_time_limit_s = 0.1\n"


def _rows(d):
    df = load_results(d)
    df = df[df["status"] != EXCLUDED]
    return {(round(r.x_m, 6), round(r.y_m, 6), round(r.z_m, 6)): r for r in df.itertuples()}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    d = tmp_path_factory.mktemp("engine")
    (d / "small.toml").write_text(SMALL)
    hurried = SMALL.replace("[ocp]\n", HURRIED).replace("screen_intervals = 8\n", HURRIED_SWEEP)
    (d / "hurried.toml").write_text(hurried)
    cfg = load_config(d / "small.toml")
    run_sweep(cfg, d / "calm", jobs=1, progress=False, echo=lambda *a, **k: None)
    rows = _rows(d / "calm")
    statuses = {r.status for r in rows.values()}
    assert REACHABLE in statuses and UNREACHABLE in statuses, statuses
    return d, cfg, rows


def test_solve_with_results_agrees_with_every_stored_verdict(small):
    d, cfg, rows = small
    planners = target_planners(cfg)
    for key, row in rows.items():
        if row.mirrored:
            continue   # the mirror image of a +Y row (its plan is the +Y one's)
        plan = solve_target(cfg, cfg.p0_m, key, 0.7, results=d / "calm", planners=planners)
        assert plan.verdict == row.status, (key, row.status, plan.verdict, plan.reason)
        assert plan.verified == (row.status == REACHABLE)
        if row.status == UNREACHABLE:
            assert plan.miss_distance_m > cfg.checks.verify_tol_m
    # the API: the same, from the config's path
    key = next(k for k, r in rows.items() if r.status == REACHABLE and not r.mirrored)
    plan = clio_reach.plan_jump(d / "small.toml", key, 0.7, results=d / "calm")
    assert plan.verdict == REACHABLE and plan.as_dict()["verdict"] == REACHABLE


def test_results_of_another_model_are_refused(small, tmp_path):
    from clio_reach.errors import InputError

    d, cfg, _ = small
    other = tmp_path / "other.toml"
    other.write_text(SMALL.replace("n_intervals = 12", "n_intervals = 14"))
    with pytest.raises(InputError, match="results"):
        clio_reach.plan_jump(other, (0.754, 0.5, -14.0), 0.7, results=d / "calm")


class _Clock:
    """A clock [s] that stands still for ``calls`` readings, then moves 1e9 s a reading (far past
    any limit)."""

    def __init__(self, calls: int):
        self.left = calls

    def __call__(self) -> float:
        self.left -= 1
        return 0.0 if self.left >= 0 else -1e9 * self.left


@pytest.mark.parametrize("pf", [(0.754, 1.5, -14.0), (0.754, 2.0, -10.0)])
def test_a_clock_stop_in_any_stage_is_a_timeout(small, pf):
    """The target's time limit reached after k clock readings, for every k: the verdict is the
    unhurried one or timeout, never another; a stop that cut nothing changes nothing."""
    d, cfg, _ = small
    _, fine, screen = _planners(cfg.source_text, cfg.name)
    p0 = np.asarray(cfg.p0_m)
    calm = plan_target(cfg, fine, screen, p0, np.array(pf), 0.7).row
    seen = set()
    for k in itertools.count(1):
        row = plan_target(cfg, fine, screen, p0, np.array(pf), 0.7, clock=_Clock(k)).row
        seen.add(row["status"])
        if row["status"] != TIMEOUT:
            assert row["status"] == calm["status"] and row["iterations"] == calm["iterations"], (k, row)
            break
        assert row["reason"].startswith("time limit: sweep.target_time_limit_s")
        assert k < 50
    assert TIMEOUT in seen


def test_a_targets_time_limit_counts_cpu_time_not_the_wall_clock():
    """The clock of a target's time limit (the default of every planning entry point) is this
    thread's CPU time and that of the forked children its fatrop solves ran in: a thread that
    sleeps (as one does on a busy machine, waiting for a core) does not move it, nor does another
    thread's work (a Dask worker's other tasks); a bounded child's does.  No race: a sleep uses no
    CPU on any machine, and each busy loop ends when its own clock has moved, however long that
    takes."""
    import inspect
    import threading
    import time

    from clio_reach.jump import hard_limit, pipeline
    from clio_reach.sweeps import chains

    for fn in (pipeline.plan_target, pipeline.fill_target, chains.plan_target):
        assert inspect.signature(fn).parameters["clock"].default is pipeline.cpu_seconds

    def spin(seconds):
        t0 = time.thread_time()
        while time.thread_time() - t0 < seconds:
            pass
        return seconds

    t0 = pipeline.cpu_seconds()
    other = threading.Thread(target=spin, args=(0.3,))
    other.start()
    time.sleep(0.3)
    other.join()
    assert pipeline.cpu_seconds() - t0 < 0.2
    t0 = pipeline.cpu_seconds()
    assert hard_limit.bounded(lambda: spin(0.1), 10.0) == 0.1   # in a forked child (not armed)
    assert pipeline.cpu_seconds() - t0 >= 0.09


def test_a_hurried_sweep_stores_timeouts_and_its_resume_is_the_unhurried_sweep(small):
    """The smallest safety nets a config may set (0.01 s a solve, 0.1 s a target): every row it changed says timeout; resumed with
    the normal limits (the same result hash), the rows are the unhurried sweep's, row for row."""
    d, cfg, calm = small
    hurried_cfg = load_config(d / "hurried.toml")
    assert hurried_cfg.result_hash() == cfg.result_hash()
    out = d / "hurried"
    run_sweep(hurried_cfg, out, jobs=1, progress=False, echo=lambda *a, **k: None)
    hurried = _rows(out)
    assert set(hurried) == set(calm)
    changed = [k for k in calm if hurried[k].status != calm[k].status]
    assert any(hurried[k].status == TIMEOUT for k in hurried)
    for k in changed:
        assert hurried[k].status == TIMEOUT and hurried[k].reason.startswith("time limit"), hurried[k]
    run_sweep(cfg, out, jobs=1, progress=False, echo=lambda *a, **k: None)   # resume
    resumed = _rows(out)
    assert {k: r.status for k, r in resumed.items()} == {k: r.status for k, r in calm.items()}


def test_the_rules_of_a_config(small):
    _, cfg, _ = small
    assert target_rules(cfg) == TargetRules(cfg.sweep.retry_miss_m, cfg.sweep.target_time_limit_s)


def test_solve_results_on_the_command_line(small, tmp_path):
    import json

    from click.testing import CliRunner

    from clio_reach.cli import main

    d, _, rows = small
    key = next(k for k, r in rows.items() if r.status == REACHABLE and not r.mirrored)
    res = CliRunner().invoke(main, ["solve", "--config", str(d / "small.toml"), "--target", *map(str, key),
                                    "--results", str(d / "calm"), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["verdict"] == REACHABLE and out["warm_start"].startswith("results")
    res = CliRunner().invoke(main, ["solve", "--config", str(d / "small.toml"), "--target", *map(str, key),
                                    "--results", str(tmp_path / "none")])
    assert res.exit_code == 2 and "--results" in res.output and "Traceback" not in res.output
