"""The jump NLP's shooting rows are the robot model's RK4 step (clio_reach.jump.ocp): a flight
step is built once as a CasADi Function of (x, Fr, h) and inlined at every node, and its gap
rows must be what numpy's RK4 of :func:`~clio_reach.physics.model.cartesian_rhs` gives, for one
rope and for two, in the full and the far NLP."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from clio_reach.config import load_config, make_planner
from clio_reach.physics.model import cartesian_rhs

ROOT = Path(__file__).resolve().parents[1]


def _rk4(x, fr, params, h, substeps):
    """State [m, m/s] after h [s] of flight (no push) by ``substeps`` RK4 steps, in numpy."""
    f = lambda s: np.array(cartesian_rhs(s, fr, params))  # noqa: E731
    hs = h / substeps
    for _ in range(substeps):
        k1 = f(x)
        k2 = f(x + hs / 2 * k1)
        k3 = f(x + hs / 2 * k2)
        k4 = f(x + hs * k3)
        x = x + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize("config, substeps", [("paper.toml", 1), ("paper.toml", 3), ("two-ropes.toml", 1)])
def test_flight_gap_rows_are_the_models_rk4_step(config, substeps):
    cfg = load_config(ROOT / "configs" / config)
    cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, n_intervals=8, substeps=substeps))
    js = make_planner(cfg).solver
    rng = np.random.default_rng(3)
    for tr in (js.tr, js.far_transcription()):
        w = rng.uniform(-1.0, 1.0, tr.n_w)
        w[tr.idx_tf] = 3.0
        states = tr.idx_states
        for k in range(len(tr.boundary_nodes)):  # nodes away from the anchors
            w[states[tr.boundary_nodes[k]]] = [1.0 + 0.1 * k, 0.5, -8.0 + 0.2 * k, 1.0, -0.5, 2.0]
        p = rng.uniform(-1.0, 1.0, tr.n_p)
        g = np.asarray(ca.Function("g", [tr.nlp["x"], tr.nlp["p"]], [tr.nlp["g"]])(w, p)).ravel()
        # control intervals 1..: one flight interval each, of length tf/N (after the box pulse's
        # push [0, Tth], control 0: (tf - Tth)/N)
        t = tr.control_times_s(3.0)
        assert len(t) - 1 == tr.idx_fr.shape[1] == cfg.ocp.n_intervals + (cfg.ocp.impulse_model == "box")
        for k in range(1, len(t) - 1):
            a, b = tr.boundary_nodes[k], tr.boundary_nodes[k + 1]
            fr = [tr.force_scale_fr[j] * w[tr.idx_fr[j][k]] for j in range(len(tr.idx_fr))]
            want = _rk4(w[states[a]], fr, js.params, t[k + 1] - t[k], substeps) - w[states[b]]
            got = g[tr.gap_rows[k]:tr.gap_rows[k] + 6]
            assert np.allclose(got, want, rtol=1e-12, atol=1e-12), (k, got, want)
