"""Simplified CLIO model: a point mass on a winch-driven rope (paper, Section II-B).

Notation (see also :mod:`clio_reach`):

* ``p = (X, Y, Z)`` [m] position in the world frame (anchor at the origin, X out of the wall,
  Z up); ``v`` [m/s] velocity; state ``x = (p, v)`` in R^6.
* ``Fr`` [N] winch force along the outward rope unit vector ``p/|p|``; ``Fr <= 0`` pulls the
  mass towards the anchor (winding in) or brakes the unwinding.
* ``F_push`` [N] push force on the mass (the leg's reaction, used only for ``t < Tth``).

The solver uses the singularity-free Cartesian form

    m p'' = m g + Fr p/|p| + F_push,      g = (0, 0, -g0),

while :func:`paper_rhs` keeps the paper's equations (nonlinearDyn) in ``(theta, phi, l)`` as
written, which divide by ``sin(theta)`` and are singular for a vertical rope.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

G0_MPS2 = 9.81


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters (defaults: the paper's Table I).

    mass_kg: robot mass m [kg]; fu_max_N: bound on the push norm |Fu| [N];
    fr_max_N: bound on the winch force, Fr in [-fr_max_N, 0] [N];
    tth_s: thrust (impulse) duration Tth [s]; g_mps2: gravity g [m/s^2];
    leg_reach_m: farthest distance [m] from a surface at which the foot still touches it.
    """

    mass_kg: float = 5.0
    fu_max_N: float = 1000.0
    fr_max_N: float = 200.0
    tth_s: float = 0.025
    g_mps2: float = G0_MPS2
    leg_reach_m: float = 0.4

    def as_dict(self) -> dict:
        return asdict(self)


def cartesian_rhs(x, fr_N, params: RobotParams, f_push_N=(0.0, 0.0, 0.0), sqrt=np.sqrt):
    """Time derivative [v, a] of the state x = (p [m], v [m/s]) (generic: numpy or CasADi).

    fr_N: winch force [N] along p/|p|; f_push_N: push force [N] in the world frame.
    ``sqrt`` is the square root of the array library in use.
    """
    px, py, pz, vx, vy, vz = (x[i] for i in range(6))
    m = params.mass_kg
    inv_l = 1.0 / sqrt(px * px + py * py + pz * pz)
    k = fr_N * inv_l / m
    ax = k * px + f_push_N[0] / m
    ay = k * py + f_push_N[1] / m
    az = k * pz + f_push_N[2] / m - params.g_mps2
    return vx, vy, vz, ax, ay, az


def rope_rate(p, v):
    """Rope length rate l_dot = p.v/|p| [m/s] for arrays of shape (..., 3)."""
    p = np.asarray(p, float)
    v = np.asarray(v, float)
    return np.sum(p * v, axis=-1) / np.linalg.norm(p, axis=-1)


def kinetic_energy(v, params: RobotParams):
    """Kinetic energy m|v|^2/2 [J] for velocities v [m/s] of shape (..., 3)."""
    v = np.asarray(v, float)
    return 0.5 * params.mass_kg * np.sum(v * v, axis=-1)


def potential_energy(p, params: RobotParams):
    """Gravitational potential energy m g Z [J] (zero at the anchor height)."""
    p = np.asarray(p, float)
    return params.mass_kg * params.g_mps2 * p[..., 2]


# --- the paper's spherical coordinates --------------------------------------------------------


def spherical_from_cartesian(p, v):
    """(theta, phi, l, theta_dot, phi_dot, l_dot) from p [m], v [m/s] (paper eq. 1).

    theta [rad] is the rope's angle from the downward vertical, phi [rad] its azimuth from +X.
    """
    X, Y, Z = (float(c) for c in p)
    vx, vy, vz = (float(c) for c in v)
    rho = math.hypot(X, Y)
    theta = math.atan2(rho, -Z)
    phi = math.atan2(Y, X)
    l = math.sqrt(X * X + Y * Y + Z * Z)
    l_dot = (X * vx + Y * vy + Z * vz) / l
    # Z = -l cos(theta)  =>  vz = l sin(theta) theta_dot - cos(theta) l_dot
    theta_dot = (vz + math.cos(theta) * l_dot) / (l * math.sin(theta))
    phi_dot = (X * vy - Y * vx) / (rho * rho)
    return theta, phi, l, theta_dot, phi_dot, l_dot


def cartesian_from_spherical(s):
    """Inverse of :func:`spherical_from_cartesian`: returns (p [m], v [m/s])."""
    th, ph, l, thd, phd, ld = (float(c) for c in s)
    st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(ph), math.cos(ph)
    p = np.array([l * st * cp, l * st * sp, -l * ct])
    v = np.array(
        [
            l * ct * cp * thd - l * st * sp * phd + st * cp * ld,
            l * ct * sp * thd + l * st * cp * phd + st * sp * ld,
            l * st * thd - ct * ld,
        ]
    )
    return p, v


def paper_rhs(s, fr_N, params: RobotParams, fun_N=0.0, fut_N=0.0):
    """The paper's state-space equations (NonLinStateSpace), as written.

    s = (theta [rad], phi [rad], l [m], theta_dot, phi_dot [rad/s], l_dot [m/s]).
    fun_N, fut_N [N] act along e_theta and e_phi (the columns of T_e^W), fr_N [N] along the rope.
    Singular at theta = 0 (division by sin(theta)).
    """
    x1, x2, x3, x4, x5, x6 = (float(c) for c in s)
    m, g = params.mass_kg, params.g_mps2
    s1, c1 = math.sin(x1), math.cos(x1)
    return (
        x4,
        x5,
        x6,
        -2.0 / x3 * x4 * x6 + c1 * s1 * x5**2 - g / x3 * s1 + fun_N / (m * x3),
        -2.0 * c1 / s1 * x4 * x5 - 2.0 / x3 * x5 * x6 + fut_N / (m * x3 * s1),
        x3 * x4**2 + x3 * s1**2 * x5**2 + g * c1 + fr_N / m,
    )


def spherical_frame(theta, phi):
    """Unit vectors (e_r, e_phi, e_theta) of the paper's frame e [world frame]."""
    st, ct, sp, cp = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
    e_r = np.array([cp * st, sp * st, -ct])
    e_phi = np.array([-sp, cp, 0.0])
    e_theta = np.array([cp * ct, sp * ct, st])
    return e_r, e_phi, e_theta


def pendulum_time_constant_s(l_m: float, params: RobotParams) -> float:
    """Time constant sqrt(l/g) [s] of the pendulum linearised about the hanging state."""
    return math.sqrt(l_m / params.g_mps2)
