"""The simplified model: Cartesian form against the paper's equations, and energy bookkeeping."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from clio_reach.physics.model import (RobotParams, cartesian_from_spherical, cartesian_rhs, paper_rhs,
                              spherical_frame, spherical_from_cartesian)
from clio_reach.physics.scene import Scene
from clio_reach.jump.simulate import replay_plan

P = RobotParams()


@pytest.mark.parametrize("state", [
    (0.6, 0.3, 9.0, 0.2, -0.4, 1.5),
    (1.1, -0.8, 14.0, -0.5, 0.3, -2.0),
    (0.3, 0.05, 8.0, 0.1, 0.9, 0.4),
])
@pytest.mark.parametrize("forces", [(0.0, 0.0, 0.0), (-120.0, 40.0, -25.0)])
def test_cartesian_matches_paper_equations_away_from_vertical(state, forces):
    fr, fun, fut = forces
    s = np.array(state)
    p, v = cartesian_from_spherical(s)
    e_r, e_phi, e_theta = spherical_frame(s[0], s[1])
    push = fun * e_theta + fut * e_phi
    a_cart = np.array(cartesian_rhs(np.concatenate([p, v]), fr, P, push))[3:6]
    # differentiate the paper's state numerically through the coordinate map
    ds = np.array(paper_rhs(s, fr, P, fun, fut))
    h = 1e-6
    _, v_plus = cartesian_from_spherical(s + h * ds)
    _, v_minus = cartesian_from_spherical(s - h * ds)
    a_paper = (v_plus - v_minus) / (2 * h)
    assert np.allclose(a_cart, a_paper, rtol=1e-6, atol=1e-6)


def test_trajectories_agree_away_from_vertical():
    s0 = np.array([0.5, 0.2, 10.0, 0.3, 0.4, 0.5])
    fr = -30.0
    sol_p = solve_ivp(lambda t, s: paper_rhs(s, fr, P), (0, 1.5), s0, rtol=1e-11, atol=1e-11)
    p0, v0 = cartesian_from_spherical(s0)
    sol_c = solve_ivp(lambda t, x: cartesian_rhs(x, fr, P), (0, 1.5), np.concatenate([p0, v0]),
                      rtol=1e-11, atol=1e-11)
    p_end, _ = cartesian_from_spherical(sol_p.y[:, -1])
    assert np.linalg.norm(p_end - sol_c.y[0:3, -1]) < 1e-6


def test_coordinate_maps_are_inverse():
    s = (0.7, -1.2, 11.0, 0.1, 0.2, -0.3)
    p, v = cartesian_from_spherical(s)
    assert np.allclose(spherical_from_cartesian(p, v), s, atol=1e-12)


def test_paper_equations_are_singular_at_vertical_rope():
    with pytest.raises(ZeroDivisionError):
        paper_rhs((0.0, 0.0, 8.0, 0.0, 0.0, 0.0), 0.0, P)


def test_work_energy_balance_on_a_replay():
    """K(tf) = K(0+) + m g (Z0 - Zf) + E_motor - E_brake for any controls."""
    rng = np.random.default_rng(3)
    plan = {"p0_m": [0.24, 0.0, -8.0], "target_m": [1.0, 1.0, -15.0], "normal": [1, 0, 0],
            "tangent": [0, 1, 0], "fun_N": 300.0, "fut_N": 120.0, "tf_s": 2.0,
            "fr_N": list(-rng.uniform(0, 200, 12)), "impulse_model": "dirac"}
    rep = replay_plan(plan, Scene(), P)
    v0 = (300.0 * np.array([1, 0, 0]) + 120.0 * np.array([0, 1, 0])) * P.tth_s / P.mass_kg
    k0 = 0.5 * P.mass_kg * v0 @ v0
    dz = -8.0 - rep.x[-1, 2]
    balance = k0 + P.mass_kg * P.g_mps2 * dz + rep.winch_motor_J - rep.winch_brake_J
    assert rep.winch_motor_J > 0 and rep.winch_brake_J > 0
    assert rep.kf_J == pytest.approx(balance, rel=1e-6)
    assert rep.winch_energy_J == pytest.approx(rep.winch_motor_J + rep.winch_brake_J)


def test_gaussian_thrust_gives_the_same_impulse():
    from clio_reach.jump.ocp import gaussian_pulse

    t = np.linspace(0, P.tth_s, 20001)
    g = gaussian_pulse(t, P.tth_s)
    assert np.trapezoid(g, t) == pytest.approx(1.0, rel=1e-6)
    assert math.isclose(t[np.argmax(g)], P.tth_s / 2, abs_tol=1e-5)
