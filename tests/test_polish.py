"""IPOPT's polish of a quick start that fatrop leaves unconverged (clio_reach.jump.pipeline).

On the two-rope wall (configs/one-vs-two-ropes.toml with both ropes) fatrop's iterates of most
chain steps reach IPOPT's optimum in primal terms but not its dual tolerance, and run to the
quick start's cap; the pipeline then lets IPOPT finish from that iterate instead of screening the
target again.  The pair of targets below is such a step (found on the 1 m wall)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from clio_reach.config import load_config
from clio_reach.jump import pipeline
from clio_reach.jump.pipeline import CHAIN_MAX_ITER, POLISH_MAX_VIOLATION, plan_target
from clio_reach.jump.warm_start import ChainState, stalled_step
from clio_reach.sweeps.chains import target_planners, target_rules
from clio_reach.sweeps.study import variant_configs

ROOT = Path(__file__).resolve().parents[1]
MU = 0.8
FROM_M = np.array([0.24, 2.0, -7.0])    # the chain's previous target (its plan: the quick start)
STEP_M = np.array([0.24, 2.0, -8.0])    # the next target, 1 m down


@pytest.fixture(scope="module")
def two_ropes():
    cfg = next(c for _, c in variant_configs(load_config(ROOT / "configs" / "one-vs-two-ropes.toml"))
               if len(c.robot.ropes) == 2)
    fine, screen = target_planners(cfg)
    p0 = np.asarray(cfg.p0_m, float)
    first = plan_target(fine, screen, p0, FROM_M, MU, rules=target_rules(cfg))
    assert first.reached, first.verdict
    return cfg, fine, screen, p0, first


def _step_parameters(fine, p0):
    frame = fine.frame(p0)
    return fine.solver.parameters(p0, STEP_M, MU, frame.normal, frame.tangent, fine.thresholds(p0, STEP_M), "hard")


def test_fatrop_stalls_on_the_chain_step_near_ipopts_optimum(two_ropes):
    cfg, fine, _, p0, first = two_ropes
    pvec = _step_parameters(fine, p0)
    stalled = fine.solver.solve(pvec, "hard", *first.solution, max_iter=CHAIN_MAX_ITER)
    assert not stalled.success and stalled.iterations >= CHAIN_MAX_ITER
    assert fine.solver.row_violation(pvec, "hard", stalled.w) <= POLISH_MAX_VIOLATION   # primal feasible
    ipopt = make_ipopt(cfg).solver.solve(pvec, "hard", *first.solution)
    polished = fine.solver.solve(pvec, "hard", stalled.w, stalled.lam_x, stalled.lam_g,
                                 max_iter=pipeline.POLISH_MAX_ITER, ipopt=True)
    assert ipopt.success and polished.success
    assert polished.iterations < ipopt.iterations
    assert abs(polished.objective - ipopt.objective) <= 1e-6 * abs(ipopt.objective)   # IPOPT's optimum


def make_ipopt(cfg):
    from clio_reach.config import make_planner

    return make_planner(dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver="ipopt")))


def test_the_pipeline_polishes_the_step_and_the_replay_verifies_it(two_ropes):
    cfg, fine, screen, p0, first = two_ropes
    warm = ChainState(sol=first.solution, reached=True, sol_at=tuple(FROM_M))
    out = plan_target(fine, screen, p0, STEP_M, MU, warm, rules=target_rules(cfg))
    assert out.reached and out.best.verified
    assert out.best.warm_start == "chain>polish"
    assert out.attempts == 2                      # fatrop's quick start and the polish: no screening
    assert out.best.replay is not None and out.best.status == "verified"


def test_an_iterate_far_from_feasible_is_not_polished(two_ropes):
    cfg, fine, _, p0, first = two_ropes
    pvec = _step_parameters(fine, p0)
    moved = np.array(first.solution[0], float)
    moved[fine.solver.tr.idx_states[1:-1, 0]] += 0.2     # every inner node 0.2 m off its path
    assert fine.solver.row_violation(pvec, "hard", moved) > 0.1
    sol = fine.solver.solve(pvec, "hard", moved, *first.solution[1:], max_iter=1)
    assert not sol.success
    assert not pipeline._polishable(fine, pvec, dataclasses.replace(sol, w=moved), CHAIN_MAX_ITER)
    assert fine.solver.row_violation(pvec, "hard", first.solution[0]) > 0.0   # the other target's plan


def test_an_ipopt_quick_start_is_never_polished(two_ropes):
    cfg, _, _, p0, first = two_ropes
    ip = make_ipopt(cfg)
    pvec = _step_parameters(ip, p0)
    sol = ip.solver.solve(pvec, "hard", *first.solution, max_iter=3)
    assert not sol.success
    assert not pipeline._polishable(ip, pvec, sol, CHAIN_MAX_ITER)


def test_polished_steps_mark_the_chain_stalled_and_the_next_step_starts_low(two_ropes):
    """After STALLED_STEPS polished steps in a row the chain is stalled: the next step is first
    the low-barrier step capped at QUICK_MAX_ITER (``~low``), polished from there, in fewer
    fatrop iterations than the usual step's cap; a plan that converged unpolished resets it."""
    cfg, fine, screen, p0, first = two_ropes
    assert pipeline.STALLED_STEPS == 2
    warm = ChainState(sol=first.solution, reached=True, sol_at=tuple(FROM_M))
    assert warm.stalled == 0 and warm.after(first).stalled == 0     # the first plan: no polish
    polished = plan_target(fine, screen, p0, STEP_M, MU, warm, rules=target_rules(cfg))
    assert polished.best.warm_start == "chain>polish"
    once = warm.after(polished)
    assert once.stalled == 1
    twice = dataclasses.replace(once, stalled=2)                   # as after a second polished step
    nxt = STEP_M + np.array([0.0, 0.0, -1.0])                      # one more step down the chain
    out = plan_target(fine, screen, p0, nxt, MU, twice, rules=target_rules(cfg))
    assert out.reached, out.verdict
    assert out.best.warm_start.startswith("chain+secant~low"), out.best.warm_start
    assert stalled_step(out.best.warm_start) and twice.after(out).stalled == 3
    assert out.iterations < CHAIN_MAX_ITER + pipeline.POLISH_MAX_ITER
    assert twice.after(first).stalled == 0                          # an unpolished plan resets it
    # one polished step is not enough: the usual step (its cap of 40), the same optimum
    usual = plan_target(fine, screen, p0, nxt, MU, once, rules=target_rules(cfg))
    assert usual.reached and "~low" not in usual.best.warm_start
    assert abs(usual.best.solution.objective - out.best.solution.objective) <= 1e-6 * abs(usual.best.solution.objective)


def test_stalled_step_reads_the_labels():
    assert stalled_step("chain>polish") and stalled_step("chain+secant~low") and stalled_step("mu_seed>polish")
    assert stalled_step("chain+secant~low>polish")
    assert not stalled_step("chain") and not stalled_step("chain+secant") and not stalled_step("cold_tf0.6")


def test_a_stalled_chain_of_an_ipopt_config_steps_as_before(two_ropes):
    """The low step is fatrop's: with IPOPT solving the chain steps nothing changes."""
    cfg, _, _, p0, first = two_ropes
    ip = make_ipopt(cfg)
    ip_cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver="ipopt"))
    _, ip_screen = target_planners(ip_cfg)
    warm = ChainState(sol=first.solution, reached=True, sol_at=tuple(FROM_M), stalled=5)
    out = plan_target(ip, ip_screen, p0, STEP_M, MU, warm, rules=target_rules(ip_cfg))
    assert out.reached and "~low" not in out.best.warm_start
