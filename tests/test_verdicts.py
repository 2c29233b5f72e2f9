"""Verdicts that mean what they say (issue 10.1): the rule of clio_reach.status, and targets
just outside the exact reachable set whose own miss-distance plan lands within verify_tol_m."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clio_reach import status
from clio_reach.config import load_config
from clio_reach.status import SOLVER_FAILED, TIMEOUT, UNREACHABLE, verdict


@pytest.mark.parametrize("verified, timed_out, miss, want", [
    (True, False, 0.0, "reachable"),
    (True, True, math.nan, "reachable"),          # a verified plan is never lost to the clock
    (False, True, 0.002, TIMEOUT),
    (False, True, 0.3, TIMEOUT),                  # stopped, whatever it had found: never a verdict
    (False, False, 0.3, UNREACHABLE),
    (False, False, 0.004, SOLVER_FAILED),          # within the tolerance but not confirmed
    (False, False, math.nan, SOLVER_FAILED),       # no miss-distance solve converged
    (False, False, math.inf, SOLVER_FAILED),
])
def test_the_verdict_rule(verified, timed_out, miss, want):
    assert verdict(verified, timed_out, miss, 0.01) == want


def test_a_clock_stop_is_told_from_an_iteration_budget_and_lost_rows_are_retried():
    assert status.clock_stopped("Maximum_WallTime_Exceeded") and status.clock_stopped("Maximum_CpuTime_Exceeded")
    assert not status.clock_stopped("Maximum_Iterations_Exceeded") and not status.clock_stopped("Solve_Succeeded")
    assert status.lost_fields(TIMEOUT, "time limit")["status"] == TIMEOUT
    with pytest.raises(ValueError):
        status.lost_fields(UNREACHABLE, "no")
    assert status.excluded_fields("behind the wall")["status"] == status.EXCLUDED
    assert not status.worth_filling(UNREACHABLE, 0.3, 0.15) and status.worth_filling(UNREACHABLE, 0.1, 0.15)
    assert status.worth_filling(TIMEOUT, 0.3, 0.15) and not status.worth_filling("reachable", 0.0, 0.15)


def test_every_status_has_a_description_and_the_retried_ones_are_not_final():
    assert set(status.DESCRIPTIONS) == set(status.STATUSES)
    assert set(status.RETRIED_ON_RESUME) == {"timeout", "error"}
    assert set(status.NOT_REACHED) | {"reachable", "excluded"} == set(status.STATUSES)


@pytest.fixture(scope="module")
def paper():
    from clio_reach.sweeps.chains import _planners

    cfg = load_config("configs/paper.toml")
    return _planners(cfg.source_text, cfg.name)


# stored "failed" by 0.1.0 (hard-terminal OCP infeasible), with a miss of 1.6-9.5 mm
@pytest.mark.parametrize("pf", [(1.885, 2.0, -8.0), (0.754, 1.5, -23.0)])
def test_a_target_whose_miss_plan_replays_within_tolerance_is_reachable(paper, pf):
    from clio_reach.jump.simulate import replay_plan
    from clio_reach.sweeps.chains import plan_target

    cfg, fine, screen = paper
    r = plan_target(cfg, fine, screen, np.array(cfg.p0_m), np.array(pf), 0.7)
    row = r.row
    assert row["status"] == "reachable" and row["plan_source"] == "miss"
    assert 0.0 < row["final_error_m"] <= cfg.checks.verify_tol_m
    assert 0.0 < row["miss_distance_m"] <= cfg.checks.verify_tol_m
    # an independent replay of the stored plan lands where the row says
    plan = {k: row[k] for k in ("tf_s", "fun_N", "fut_N", "fr_N", "p0_m", "normal", "tangent", "mu",
                                "impulse_model", "tth_s", "mass_kg")}
    plan["target_m"] = list(pf)
    rep = replay_plan(plan, cfg.scene, cfg.robot, fine.thresholds(cfg.p0_m, pf))
    assert rep.final_error_m == pytest.approx(row["final_error_m"], abs=1e-6)
    assert r.solution is not None  # it warm-starts its chain like any reachable plan


def test_a_target_out_of_reach_is_unreachable_with_its_miss(paper):
    from clio_reach.sweeps.chains import plan_target

    cfg, fine, screen = paper
    r = plan_target(cfg, fine, screen, np.array(cfg.p0_m), np.array([0.377, 5.0, -25.0]), 0.7)
    assert r.row["status"] == UNREACHABLE and r.row["miss_distance_m"] > cfg.checks.verify_tol_m
    assert r.row["miss_source"] in status.MISS_SOURCES and r.row.get("plan_source") is None
    assert "misses the target by" in r.row["reason"]


def test_a_chain_step_across_the_edge_is_not_tried_and_changes_no_verdict(paper):
    """The last plan before the region's edge has a terminal multiplier above EDGE_DUAL: the step
    to its out-of-reach neighbour is not tried, and the neighbour's row is the one a failed step
    gives (the same verdict and miss), one solve and its iterations fewer."""
    import dataclasses

    from clio_reach.jump.pipeline import Strategy, edge_dual
    from clio_reach.jump.warm_start import ChainState
    from clio_reach.sweeps.chains import plan_target, target_rules

    cfg, fine, screen = paper
    p0 = np.array(cfg.p0_m)
    near, beyond = np.array([0.377, 1.0, -10.0]), np.array([0.377, 1.25, -10.0])
    r0 = plan_target(cfg, fine, screen, p0, near, 0.7)
    assert r0.row["status"] == "reachable" and edge_dual(fine, r0.solution) > Strategy().edge_dual
    state = ChainState().after(r0.outcome)
    skipped = plan_target(cfg, fine, screen, p0, beyond, 0.7, state)
    every_step = dataclasses.replace(target_rules(cfg), strategy=Strategy(edge_dual=math.inf))
    tried = plan_target(cfg, fine, screen, p0, beyond, 0.7, state, rules=every_step)
    assert tried.row["status"] == skipped.row["status"] == UNREACHABLE
    assert skipped.row["attempts"] == tried.row["attempts"] - 1
    assert skipped.row["iterations"] < tried.row["iterations"]
    for key in ("miss_distance_m", "miss_source", "warm_start", "reason"):
        assert skipped.row[key] == tried.row[key], key


def test_the_chain_screens_out_of_reach_from_its_last_screen_moved_along_the_chain(paper):
    """Out of reach along a chain: the third target's screen starts from the second's moved
    along the chain (a secant, as the plans' chain steps), and finds the miss that the
    unmoved start finds, in fewer iterations."""
    import dataclasses

    from clio_reach.jump.pipeline import Strategy
    from clio_reach.jump.warm_start import ChainState
    from clio_reach.sweeps import chains

    cfg, fine, screen = paper
    line = [np.array([0.377, y, -10.0]) for y in (1.5, 1.75, 2.0)]
    rows = {}
    for moved in (True, False):
        rules = dataclasses.replace(chains.target_rules(cfg), strategy=Strategy(screen_secant=moved))
        state, rows[moved] = ChainState(), []
        for pf in line:   # run_chain's loop, with the strategy
            r = chains.plan_target(cfg, fine, screen, np.asarray(cfg.p0_m), pf, 0.7, state, rules=rules)
            rows[moved].append(r.row)
            state = state.after(r.outcome)
        assert state.screen_at == (0.377, 2.0, -10.0) and state.screen_prev_at == (0.377, 1.75, -10.0)
    for a, b in zip(rows[True], rows[False]):
        assert a["status"] == b["status"] == UNREACHABLE
        assert a["miss_distance_m"] == pytest.approx(b["miss_distance_m"], abs=1e-6)
    assert [r["warm_start"] for r in rows[True]][1:] == ["chain", "chain+secant"]
    assert rows[True][2]["iterations"] < rows[False][2]["iterations"]
    assert rows[True][2]["attempts"] == rows[False][2]["attempts"]
