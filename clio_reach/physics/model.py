"""Simplified CLIO model: a point mass on K >= 1 winch-driven ropes (paper, Section II-B).

Notation (see also :mod:`clio_reach`):

* ``p = (X, Y, Z)`` [m] position in the world frame (the first anchor, by default the only one,
  at the origin, X out of the wall, Z up); ``v`` [m/s] velocity; state ``x = (p, v)`` in R^6.
* anchors ``a_k`` [m], k = 0..K-1 (:class:`Anchor`); ``Fr_k`` [N] winch force of rope k along
  its outward unit vector ``(p - a_k)/|p - a_k|``, ``Fr_k in [-Fr_max,k, -Fr_min,k]``;
  ``Fr_k <= 0`` pulls the mass towards the anchor (winding in) or brakes the unwinding, and
  ``Fr_min,k > 0`` keeps the rope taut.
* ``F_push`` [N] push force on the mass (the leg's reaction, see :mod:`clio_reach.physics.leg`).

The solver uses the singularity-free Cartesian form

    m p'' = m g + sum_k Fr_k (p - a_k)/|p - a_k| + F_push,      g = (0, 0, -g0),

while :func:`paper_rhs` keeps the paper's equations (nonlinearDyn) in ``(theta, phi, l)`` as
written, which divide by ``sin(theta)`` and are singular for a vertical rope.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

G0_MPS2 = 9.81


@dataclass(frozen=True)
class Anchor:
    """A rope's anchor at ``position_m`` [m] with its winch force Fr in [-fr_max_N, -fr_min_N] [N]."""

    position_m: tuple = (0.0, 0.0, 0.0)
    fr_min_N: float = 0.0
    fr_max_N: float = 200.0


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters (defaults: the paper's Table I): a mass, a list of anchors, a leg.

    mass_kg: robot mass m [kg]; g_mps2: gravity g [m/s^2];
    anchors: the ropes' :class:`Anchor` s; empty (the single-anchor shorthand): one anchor at
    the origin with Fr in [-fr_max_N, 0] [N];
    the leg: fu_max_N: bound on the push norm |F_leg| [N]; tth_s: thrust duration Tth [s] (the
    dirac, gaussian and box pulses); push: "2d" (Fun, Fut: the paper's) or "3d" (also Fub along
    b = n x t); push_frame: "surface" (the fixed lift-off frame) or "rope" (the authors'
    rotating e_theta, e_phi about the first anchor); foot_offset_m: r_leg [m], the CoM sits
    r_leg nu(q) from the foot point q (0: points are CoM points); impulse_max_Ns: cap [N s] on
    the push's impulse |F| T (T: :func:`clio_reach.physics.leg.impulse_time_s`; 0: none, the paper's
    bound is fu_max_N alone); leg_reach_m: farthest
    distance [m] from a surface at which the foot still touches it.  The pulse is
    ``OCPSettings.impulse_model`` (see :mod:`clio_reach.physics.leg`).
    """

    mass_kg: float = 5.0
    fu_max_N: float = 1000.0
    fr_max_N: float = 200.0
    tth_s: float = 0.025
    g_mps2: float = G0_MPS2
    leg_reach_m: float = 0.4
    anchors: tuple = ()
    push: str = "2d"
    push_frame: str = "surface"
    foot_offset_m: float = 0.0
    impulse_max_Ns: float = 0.0

    @property
    def ropes(self) -> tuple:
        """The anchors, the shorthand expanded: a tuple of :class:`Anchor` (K >= 1)."""
        return self.anchors or (Anchor(fr_max_N=self.fr_max_N),)

    def is_symmetric_about_y0(self) -> bool:
        """True when the robot is unchanged by Y -> -Y (every anchor on Y = 0)."""
        return all(abs(a.position_m[1]) < 1e-12 for a in self.ropes)

    @property
    def n_push(self) -> int:
        """Number of push components: 2 (Fun, Fut) or 3 (Fun, Fut, Fub)."""
        return 3 if self.push == "3d" else 2

    def as_dict(self) -> dict:
        return asdict(self)


def rope_vector(p, anchor_m):
    """p - a [m] (generic: numpy or CasADi; p itself for an anchor at the origin, so that the
    single-anchor model is today's expression to the last bit)."""
    return tuple(p[i] - anchor_m[i] if anchor_m[i] != 0.0 else p[i] for i in range(3))


def per_rope(fr_N) -> list:
    """Winch forces as a list of K entries (a scalar is one rope's force)."""
    if isinstance(fr_N, (list, tuple)):
        return list(fr_N)
    if isinstance(fr_N, np.ndarray) and fr_N.ndim > 0:
        return list(fr_N.reshape(-1))
    return [fr_N]


def cartesian_rhs(x, fr_N, params: RobotParams, f_push_N=(0.0, 0.0, 0.0), sqrt=np.sqrt):
    """Time derivative [v, a] of the state x = (p [m], v [m/s]) (generic: numpy or CasADi).

    fr_N: the winch forces Fr_k [N] (one per anchor of ``params.ropes``; a scalar for one rope)
    along (p - a_k)/|p - a_k|; f_push_N: push force [N] in the world frame.
    ``sqrt`` is the square root of the array library in use.
    """
    px, py, pz, vx, vy, vz = (x[i] for i in range(6))
    m = params.mass_kg
    ax = ay = az = None
    for anchor, fr in zip(params.ropes, per_rope(fr_N), strict=True):
        dx, dy, dz = rope_vector((px, py, pz), anchor.position_m)
        inv_l = 1.0 / sqrt(dx * dx + dy * dy + dz * dz)
        k = fr * inv_l / m
        ax = k * dx if ax is None else ax + k * dx
        ay = k * dy if ay is None else ay + k * dy
        az = k * dz if az is None else az + k * dz
    ax = ax + f_push_N[0] / m
    ay = ay + f_push_N[1] / m
    az = az + f_push_N[2] / m - params.g_mps2
    return vx, vy, vz, ax, ay, az


def rope_rate(p, v, anchor_m=(0.0, 0.0, 0.0)):
    """Rate l_dot = (p - a).v/|p - a| [m/s] of the rope to anchor a, arrays of shape (..., 3)."""
    p = np.asarray(p, float) - np.asarray(anchor_m, float)
    v = np.asarray(v, float)
    return np.sum(p * v, axis=-1) / np.linalg.norm(p, axis=-1)


def kinetic_energy(v, params: RobotParams):
    """Kinetic energy m|v|^2/2 [J] for velocities v [m/s] of shape (..., 3)."""
    v = np.asarray(v, float)
    return 0.5 * params.mass_kg * np.sum(v * v, axis=-1)


def potential_energy(p, params: RobotParams):
    """Gravitational potential energy m g Z [J] (zero at Z = 0)."""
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
