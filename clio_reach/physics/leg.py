"""The leg: the push's pulse in time, the frame its components act in, and the foot-to-CoM offset.

Notation (units SI; world frame of :mod:`clio_reach.physics.model`):

* the push has components ``(Fun, Fut, Fub)`` [N] along a frame ``(n, t, b)``, ``b = n x t``;
  the paper's 2-D push is the case ``Fub = 0``.  Friction cone: ``Fun >= 0``,
  ``|(Fut, Fub)| <= mu Fun``, ``|F| <= Fu_max``.
* frame ``"surface"``: ``(n, t)`` is the lift-off frame (the surface normal at p0 and its
  horizontal tangent), fixed during the push (the paper's text);
  frame ``"rope"``: ``n = e_theta``, ``t = e_phi`` at the current position about the first
  anchor (the polar unit vectors of the paper's eq. 1), rotating with the rope (the authors'
  solver, see the authors' setup notes, ../shared/reference/authors-setup.md beside the checkout); then ``b = -e_r``.
* pulse: the push force is ``F(t) = s(t) (Fun n + Fut t + Fub b)`` with the profile ``s``:

  - ``dirac``: an impulse ``F Tth`` at t = 0 (v(0+) = F Tth / m);
  - ``gaussian``: ``s = Tth g_hat(t)``, g_hat the N(Tth/2, Tth/6) density truncated to
    [0, Tth] and renormalised (impulse ``F Tth``);
  - ``box``: ``s = 1`` on [0, Tth] (impulse ``F Tth``; the authors' two-rope code);
  - ``gaussian_fraction``: ``s = exp(-(zeta - 0.025)^2 / (2 sigma^2))`` with ``zeta = t / tf``,
    ``sigma = 0.05 / 6``, on zeta in [0, 0.05]: the authors' ``F0 N(zeta; 0.025, sigma)`` with
    ``F = 47.873 F0`` its peak (Table III's forces); impulse ``F sigma sqrt(2 pi) erf(3/sqrt 2) tf``
    (the tails beyond 3 sigma, 0.27 % of the authors' impulse, are left out).
* foot-to-CoM offset: Table III's points are foot points q; the centre of mass is
  ``q + r_leg nu(q)`` with the authors' "rope normal" nu (:func:`com_from_foot`).
"""

from __future__ import annotations

import math

import numpy as np

PULSES = ("dirac", "gaussian", "gaussian_fraction", "box")
PUSH_FRAMES = ("surface", "rope")
PUSH_DIMS = ("2d", "3d")
FRACTION_LENGTH = 0.05          # gaussian_fraction: the pulse lasts this share of tf [-]
FRACTION_CENTRE = 0.025         # ... centred at this share of tf [-]
FRACTION_SIGMA = 0.05 / 6.0     # ... with this standard deviation in normalised time [-]
_ERF3 = math.erf(3.0 / math.sqrt(2.0))


def pulse_factor(pulse: str, t_s, tth_s: float, tf_s, exp=np.exp):
    """The time-varying part of the profile, ``s(t) = pulse_scale(pulse, Tth) pulse_factor(t)``
    (no window: the caller knows that t lies in the push): ``gaussian`` the N(Tth/2, Tth/6)
    density g_hat(t) [1/s] renormalised on [0, Tth]; ``gaussian_fraction``
    ``exp(-(zeta - 0.025)^2 / (2 sigma^2))`` [-] of ``zeta = t / tf`` (to give zeta itself, pass
    t_s = zeta and tf_s = 1); ``box`` 1 [-]; ``dirac`` 0.  Generic: numbers (``exp=math.exp``),
    numpy arrays or CasADi symbols (``exp=casadi.exp``), for the OCP, the replays and the leg of
    the full-body model alike."""
    if pulse == "gaussian":
        sigma = tth_s / 6.0
        return exp(-0.5 * ((t_s - tth_s / 2.0) / sigma) ** 2) / (sigma * math.sqrt(2.0 * math.pi) * _ERF3)
    if pulse == "gaussian_fraction":
        return exp(-0.5 * ((t_s / tf_s - FRACTION_CENTRE) / FRACTION_SIGMA) ** 2)
    if pulse == "box":
        return 1.0 + 0.0 * t_s
    return 0.0 * t_s


def pulse_scale(pulse: str, tth_s: float) -> float:
    """The constant part of the profile [s for the gaussian, else -]: s(t) = scale * factor."""
    return tth_s if pulse == "gaussian" else 1.0


def gaussian_pulse(t_s, tth_s):
    """Truncated, renormalised Gaussian density g_hat(t) [1/s] on [0, Tth], N(Tth/2, Tth/6)."""
    t = np.asarray(t_s, float)
    return np.where((t >= 0.0) & (t <= tth_s), pulse_factor("gaussian", t, tth_s, None), 0.0)


def thrust_end_s(pulse: str, tth_s: float, tf_s):
    """End [s] of the push (0 for the dirac impulse); generic in tf (numbers or CasADi)."""
    if pulse == "dirac":
        return 0.0
    if pulse == "gaussian_fraction":
        return FRACTION_LENGTH * tf_s
    return tth_s


def pulse_shape(pulse: str, t_s, tth_s: float, tf_s, exp=np.exp):
    """Profile s(t) [-] of the push force F(t) = s(t) F *during* the push (no window: the caller
    knows that t lies in [0, thrust_end_s]): ``pulse_scale * pulse_factor``; generic: numpy or
    CasADi (``exp``)."""
    factor = pulse_factor(pulse, t_s, tth_s, tf_s, exp)
    return tth_s * factor if pulse == "gaussian" else factor


def pulse_profile(pulse: str, t_s, tth_s: float, tf_s: float):
    """Profile s(t) [-] of the push force F(t) = s(t) F (zero outside the push; numpy)."""
    t = np.asarray(t_s, float)
    if pulse == "gaussian_fraction":
        z = t / tf_s
        inside = (z >= 0.0) & (z <= FRACTION_LENGTH)
    elif pulse in ("gaussian", "box"):
        inside = (t >= 0.0) & (t <= tth_s)
    else:
        return np.zeros_like(t)
    return np.where(inside, pulse_shape(pulse, t, tth_s, tf_s), 0.0)


def impulse_time_s(pulse: str, tth_s: float, tf_s):
    """Equivalent duration T [s] of the pulse: its impulse is F T (generic in tf)."""
    if pulse == "gaussian_fraction":
        return FRACTION_SIGMA * math.sqrt(2.0 * math.pi) * _ERF3 * tf_s
    return tth_s


def rope_frame(p, anchor_m, sqrt=np.sqrt):
    """(e_theta, e_phi, -e_r) [-] at p [m] about the anchor: the authors' rotating push frame
    (generic: numpy or CasADi; singular on the vertical through the anchor)."""
    dx, dy, dz = (p[i] - anchor_m[i] if anchor_m[i] != 0.0 else p[i] for i in range(3))
    rho = sqrt(dx * dx + dy * dy)
    l = sqrt(dx * dx + dy * dy + dz * dz)
    e_theta = (-dx * dz / (rho * l), -dy * dz / (rho * l), rho / l)
    e_phi = (-dy / rho, dx / rho, 0.0 * dx)
    minus_e_r = (-dx / l, -dy / l, -dz / l)
    return e_theta, e_phi, minus_e_r


def push_world(comps, p, frame: str, normal, tangent, anchor_m, sqrt=np.sqrt):
    """Push force [N] in the world frame of components ``comps`` = (Fun, Fut[, Fub]) at p.

    ``frame`` "surface": along the fixed (normal, tangent, normal x tangent); "rope": along
    :func:`rope_frame` at p (generic: numpy or CasADi)."""
    if frame == "rope":
        axes = rope_frame(p, anchor_m, sqrt)
    else:
        n, t = normal, tangent
        b = (n[1] * t[2] - n[2] * t[1], n[2] * t[0] - n[0] * t[2], n[0] * t[1] - n[1] * t[0])
        axes = (n, t, b)
    out = [0.0, 0.0, 0.0]
    for c, axis in zip(comps, axes):
        for i in range(3):
            out[i] = out[i] + c * axis[i]
    return out


class _Numeric:
    """The numeric functions of :func:`rope_normal` (floats; :class:`Symbolic` is the CasADi twin)."""

    acos, atan2, sin, cos = staticmethod(math.acos), staticmethod(math.atan2), staticmethod(math.sin), staticmethod(math.cos)

    @staticmethod
    def norm(v):
        return float(np.linalg.norm(v))

    @staticmethod
    def clip1(x):
        return float(np.clip(x, -1.0, 1.0))

    @staticmethod
    def vec(*c):
        return np.array(c)


class Symbolic:
    """The CasADi functions of :func:`rope_normal`: the same expression in an NLP (a landing patch
    of a robot with a foot offset, :mod:`clio_reach.jump.ocp`)."""

    def __init__(self):
        import casadi as ca

        self.acos, self.atan2, self.sin, self.cos, self.norm = ca.acos, ca.atan2, ca.sin, ca.cos, ca.norm_2
        self.clip1 = lambda x: ca.fmin(ca.fmax(x, -1.0), 1.0)
        self.vec = ca.vertcat


def rope_normal(q, anchor_m, r_leg_m: float, fn=_Numeric) -> np.ndarray:
    """The authors' ``computeNormalRope(r_leg, anchor, q)`` [-] (not exactly unit length);
    ``fn``: the functions it is written in (numbers; :class:`Symbolic` for CasADi)."""
    if fn is _Numeric:
        q = np.asarray(q, float)
    a = np.asarray(anchor_m, float)
    dist = fn.norm(a - q)
    alpha1 = fn.acos(fn.clip1((a[2] - q[2]) / dist))
    qr = q - a
    theta_q = fn.atan2(qr[0] + 0.0001, qr[1])
    nu1 = (fn.sin(theta_q), fn.cos(theta_q), fn.sin(alpha1))
    alpha2 = fn.atan2(r_leg_m, dist)
    return fn.vec(nu1[0] * fn.cos(alpha2) - nu1[2] * fn.sin(alpha2), nu1[1],
                  nu1[2] * fn.cos(alpha2) + nu1[0] * fn.sin(alpha2))


def com_from_foot(q, anchor_m, r_leg_m: float, fn=_Numeric) -> np.ndarray:
    """Centre of mass [m] of the robot whose foot is at q [m]: q + r_leg nu(q) (q itself when
    r_leg = 0); ``fn`` as in :func:`rope_normal`."""
    if fn is _Numeric:
        q = np.asarray(q, float)
    if r_leg_m == 0.0:
        return q
    return q + r_leg_m * rope_normal(q, anchor_m, r_leg_m, fn)


FOOT_ITERATIONS = 60   # fixed-point steps of foot_from_com (each gains a factor ~ r_leg / |q - a|)


def foot_from_com(c, anchor_m, r_leg_m: float) -> np.ndarray:
    """The foot point q [m] whose centre of mass is c [m] (the inverse of :func:`com_from_foot`):
    the fixed point of q = c - r_leg nu(q), a contraction while the robot hangs farther from the
    anchor than r_leg (its factor ~ r_leg / |q - a|); c itself when r_leg = 0."""
    c = np.asarray(c, float)
    if r_leg_m == 0.0:
        return c
    q = c.copy()
    for _ in range(FOOT_ITERATIONS):
        q_new = c - r_leg_m * rope_normal(q, anchor_m, r_leg_m)
        if np.array_equal(q_new, q):
            break
        q = q_new
    return q
