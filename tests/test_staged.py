"""fatrop's Lagrangian built stage by stage (clio_reach.jump.staged): the same gradient and
Hessian as CasADi derives from the whole NLP, the flight intervals sharing one function, and
None (the derived function stays) where the NLP's stages are coupled."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from clio_reach.config import load_config_text, make_planner
from clio_reach.jump.staged import NAME, staged_lagrangian, with_staged

ROOT = Path(__file__).resolve().parents[1]


def _derived(nlp, nx, nu, ng):
    opts = {"structure_detection": "manual", "N": len(nx) - 1, "nx": nx, "nu": nu, "ng": ng}
    return ca.nlpsol("derived", "fatrop", nlp, opts).get_function(NAME)


def _close(f, g, rng, n=4):
    for _ in range(n):
        args = [rng.normal(size=f.size1_in(0)), rng.normal(size=f.size1_in(1)), rng.uniform(0.1, 2.0),
                rng.normal(size=f.size1_in(3))]
        for a, b in zip(f(*args), g(*args)):
            a, b = np.asarray(a.full()), np.asarray(b.full())
            assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(a).max()))


@pytest.mark.parametrize("transcription", ["shooting", "collocation"])
def test_the_staged_lagrangian_is_the_derived_one_on_the_jump_nlp(transcription):
    text = (ROOT / "configs" / "paper.toml").read_text().replace("n_intervals = 30", "n_intervals = 5")
    text = text.replace('transcription = "shooting"', f'transcription = "{transcription}"')
    js = make_planner(load_config_text(text, "staged")).solver
    for far in (False, True):
        L = js.layout(far)
        staged = staged_lagrangian(L.nlp, list(L.nx), list(L.nu), list(L.ng))
        assert staged is not None and staged.class_name() == "MXFunction"
        derived = _derived(L.nlp, L.nx, L.nu, L.ng)
        assert staged.sparsity_out(1) == derived.sparsity_out(1) and staged.sparsity_out(1).is_symmetric()
        _close(staged, derived, np.random.default_rng(7))
        # the flight intervals share one function: a few stage functions for N + 1 stages
        called = [n for n in staged.get_function() if n.startswith("map")]
        assert 1 <= len(called) <= 4 < L.N + 1


def test_the_two_rope_robot_s_lagrangian_too():
    text = (ROOT / "configs" / "two-ropes.toml").read_text()
    text = text.replace("n_intervals = 30", "n_intervals = 5")
    js = make_planner(load_config_text(text, "staged-two")).solver
    L = js.layout(True)
    staged = staged_lagrangian(L.nlp, list(L.nx), list(L.nu), list(L.ng))
    assert staged is not None
    _close(staged, _derived(L.nlp, L.nx, L.nu, L.ng), np.random.default_rng(8))


def _two_stages(cost):
    """x0, u0 | x1: the gap row x1 = x0 + u0 * x0, the path row x1^2 <= 4, and ``cost``."""
    x0, u0, x1 = ca.SX.sym("x0"), ca.SX.sym("u0"), ca.SX.sym("x1")
    nlp = {"x": ca.vertcat(x0, u0, x1), "p": ca.SX.sym("p", 0), "f": cost(x0, u0, x1),
           "g": ca.vertcat(x0 + u0 * x0 - x1, x1 ** 2)}
    return nlp, [1, 1], [1, 0], [0, 1]


def test_a_separable_cost_is_staged_and_a_coupling_one_is_not():
    nlp, nx, nu, ng = _two_stages(lambda x0, u0, x1: x0 ** 2 * u0 + ca.sin(x1))
    staged = staged_lagrangian(nlp, nx, nu, ng)
    assert staged is not None
    _close(staged, _derived(nlp, nx, nu, ng), np.random.default_rng(9))
    coupled, *dims = _two_stages(lambda x0, u0, x1: x0 * x1)   # a Hessian entry across the stages
    assert staged_lagrangian(coupled, *dims) is None
    opts = {"structure_detection": "manual", "N": 1, "nx": dims[0], "nu": dims[1], "ng": dims[2]}
    assert with_staged(coupled, opts) == opts   # the derived function stays
    assert NAME in with_staged(nlp, {**opts})["cache"]


def test_a_solver_that_has_a_cache_keeps_it():
    nlp, nx, nu, ng = _two_stages(lambda x0, u0, x1: x0 ** 2 + x1 ** 2)
    opts = {"structure_detection": "manual", "N": 1, "nx": nx, "nu": nu, "ng": ng, "cache": {"x": 1}}
    assert with_staged(nlp, opts) is opts
