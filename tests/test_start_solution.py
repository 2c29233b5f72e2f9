"""A start that is already a solution (clio_reach.jump.solver.JumpSolver.start_solution).

mu enters the jump NLP only through the friction cone's rows, so a target's plan at one mu whose
cone is inactive is a KKT point of the NLP at another mu too, with the same multipliers: the
sweep of a study over mu (configs/friction-study.toml) takes such a plan as it is, without a
solve, where its KKT error at the new mu is within tol.  Two targets of configs/paper.toml at
mu = 0.7: one whose push lies inside the cone (|Fut| / Fun = 0.56 mu), one on its edge."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clio_reach.config import load_config
from clio_reach.jump.pipeline import plan_target
from clio_reach.jump.solver import START_OPTIMAL_STATUS, START_OPTIMAL_TOL
from clio_reach.sweeps.chains import target_planners, target_rules

ROOT = Path(__file__).resolve().parents[1]
INSIDE_M = np.array([1.508, 0.5, -10.0])   # |Fut| / Fun = 0.56 mu at mu = 0.7
EDGE_M = np.array([1.131, 1.0, -10.0])     # |Fut| = mu Fun


@pytest.fixture(scope="module")
def paper():
    cfg = load_config(ROOT / "configs" / "paper.toml")
    fine, screen = target_planners(cfg)
    p0 = np.asarray(cfg.p0_m, float)
    plans = {}
    for name, target in (("inside", INSIDE_M), ("edge", EDGE_M)):
        out = plan_target(fine, screen, p0, target, 0.7, rules=target_rules(cfg))
        assert out.reached, (name, out.verdict)
        plans[name] = out
    return cfg, fine, screen, p0, plans


def _pvec(fine, p0, target, mu):
    frame = fine.frame(p0)
    return fine.solver.parameters(p0, target, mu, frame.normal, frame.tangent, fine.thresholds(p0, target), "hard")


def test_the_kkt_error_of_a_solution_is_within_tol_and_of_a_moved_point_is_not(paper):
    cfg, fine, _, p0, plans = paper
    js, tol = fine.solver, fine.settings.tol
    w, lam_x, lam_g = plans["inside"].solution
    pvec = _pvec(fine, p0, INSIDE_M, 0.7)
    err, f = js.kkt_error(pvec, "hard", w, lam_x, lam_g)
    assert err <= START_OPTIMAL_TOL * tol and np.isfinite(f)
    moved = np.array(w, float)
    moved[js.tr.idx_tf] *= 1.001    # tf 0.1 % longer: neither feasible nor stationary
    assert js.kkt_error(pvec, "hard", moved, lam_x, lam_g)[0] > 1e3 * tol
    flipped = -np.asarray(lam_g, float)   # multipliers of the wrong sign on the inequality rows
    assert js.kkt_error(pvec, "hard", w, lam_x, flipped)[0] > 1e3 * tol


def test_a_plan_inside_the_cone_is_the_solution_at_another_mu_and_one_on_its_edge_is_not(paper):
    cfg, fine, _, p0, plans = paper
    js = fine.solver
    for mu in (0.8, 1.0):
        inside = js.start_solution(_pvec(fine, p0, INSIDE_M, mu), "hard", *plans["inside"].solution)
        assert inside is not None and inside.success and inside.iterations == 0
        assert inside.solver_status == START_OPTIMAL_STATUS
        assert np.array_equal(inside.w, plans["inside"].solution[0])
        # a solve from it ends at the same plan (to the solver's tolerance)
        solved = js.solve(_pvec(fine, p0, INSIDE_M, mu), "hard", *plans["inside"].solution)
        assert solved.success and abs(solved.objective - inside.objective) <= 1e-6 * abs(inside.objective)
        assert js.start_solution(_pvec(fine, p0, EDGE_M, mu), "hard", *plans["edge"].solution) is None
    # a lower mu than the plan's push needs: the cone row is violated
    assert js.start_solution(_pvec(fine, p0, INSIDE_M, 0.3), "hard", *plans["inside"].solution) is None
    assert js.start_solution(_pvec(fine, p0, INSIDE_M, 0.8), "hard", plans["inside"].solution[0], None, None) is None


def test_a_sweeps_mu_seed_inside_the_cone_is_taken_without_a_solve(paper):
    """The pipeline's quick start from the target's plan at the nearest mu: the plan inside
    the cone is verified at mu = 0.9 with no iteration, the same plan; the one on the cone's
    edge is solved again (iterations), to another plan."""
    cfg, fine, screen, p0, plans = paper
    rules = target_rules(cfg)
    inside = plan_target(fine, screen, p0, INSIDE_M, 0.9, seed=plans["inside"].solution, rules=rules)
    assert inside.reached and inside.iterations == 0 and inside.best.solver_status == START_OPTIMAL_STATUS
    assert inside.best.warm_start.startswith("mu_seed")
    assert inside.best.as_dict()["winch_energy_J"] == plans["inside"].best.as_dict()["winch_energy_J"]
    edge = plan_target(fine, screen, p0, EDGE_M, 0.9, seed=plans["edge"].solution, rules=rules)
    assert edge.reached and edge.iterations > 0 and edge.best.solver_status != START_OPTIMAL_STATUS
    assert np.max(np.abs(edge.solution[0] - plans["edge"].solution[0])) > 1e-3   # another plan
