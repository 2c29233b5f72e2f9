"""A cheap, provably conservative out-of-reach test: the ballistic + winch + push envelope.

Notation (units SI, world frame and symbols of :mod:`clio_reach.physics.model` and
:mod:`clio_reach.physics.leg`): lift-off point p0 [m], target pf [m], D = pf - p0; gravity
g = (0, 0, -g0); mass m; rope k's force Fr_k (p - a_k)/|p - a_k| with |Fr_k| <= Fr_max,k;
the push F_push(t) = s(t) F(t) with the pulse profile s >= 0 of impulse time T_imp
(:func:`~clio_reach.physics.leg.impulse_time_s`; the dirac's is Tth), and |F| <= F_max,
F_max = Fu_max, or I_max / T_imp when the impulse cap I_max (``impulse_max_Ns``) is smaller
(the push frame, surface or rope, is orthonormal, so |F| = |(Fun, Fut, Fub)|); the jump's
duration T = tf in [tf_min, tf_max] (the OCP's bounds); the landing tolerance tol
(``checks.verify_tol_m``).

**Derivation.**  Any plan, from rest at p0 (the dirac: from v(0+) = F Tth / m), gives

    p(T) = p0 + g T^2 / 2 + (1/m) int_0^T (T - t) [ sum_k Fr_k u_k(t) + s(t) F(t) ] dt,

|u_k| = 1, by integrating m p'' = m g + sum_k Fr_k u_k + s F twice.  The rope term is at most
A T^2 / 2 in norm, A = sum_k Fr_max,k / m, since int_0^T (T - t) dt = T^2 / 2; the push term
at most (F_max / m) int_0^T (T - t) s(t) dt <= (F_max / m) T int_0^T s dt <= V(T) T with
V(T) = F_max T_imp / m (the dirac's: exactly T |v(0+)| <= V T).  So every plan's landing
point lies in the ball of centre p0 + g T^2 / 2 and radius R(T) = V(T) T + A T^2 / 2, and its
miss distance is at least

    b = min over T in [tf_min, tf_max] of  max(0, f(T)),   f(T) = |D - g T^2 / 2| - R(T).

A target is out of reach when b > tol: no plan's replay can land within the tolerance.  The
bound ignores the friction cone, the direction of the rope forces (they only pull), the
wall, the anchor height and every other path constraint: each of those only shrinks the set
of plans, so the bound stays valid for every scene, K ropes, every pulse and push frame.

**Computing b exactly.**  With u = T^2, f is convex in u: |D + (0, 0, g0/2) u| is the norm of
an affine function; V T is V sqrt(u) (dirac, gaussian, box: V constant, sqrt concave) or,
for gaussian_fraction (T_imp = kappa T), min(Fu_max kappa u, I_max sqrt(u)) / m (the min of a
linear and a concave function); minus a concave function is convex, and -A u / 2 is linear.
The minimum of a convex function on [u1, u2] is found by bisection on the sign of its
derivative, and it is bounded *below* exactly by the two tangents at the ends of the final
bracket (a convex function lies above its tangents): :func:`miss_lower_bound_m` returns that
certified lower bound, never the (slightly larger) value at a sampled point.  It returns
early, with b = 0, as soon as f <= 0 somewhere (the usual case: the envelope of an 8 s jump
is hundreds of metres wide).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .leg import impulse_time_s
from .model import RobotParams

BISECTIONS = 60   # on u = T^2: the bracket shrinks by 2^-60, far below any grid step


@dataclass(frozen=True)
class Envelope:
    """The numbers of the envelope: tf bounds [s], rope acceleration A [m/s^2], Fu_max [N],
    the impulse cap [N s] (0: none), mass [kg], g0 [m/s^2], the pulse and Tth [s]."""

    tf_min_s: float
    tf_max_s: float
    rope_acc_mps2: float
    fu_max_N: float
    impulse_max_Ns: float
    mass_kg: float
    g_mps2: float
    pulse: str
    tth_s: float

    @classmethod
    def of(cls, params: RobotParams, pulse: str, tf_min_s: float, tf_max_s: float) -> "Envelope":
        return cls(float(tf_min_s), float(tf_max_s),
                   sum(float(a.fr_max_N) for a in params.ropes) / params.mass_kg,
                   float(params.fu_max_N), float(params.impulse_max_Ns), float(params.mass_kg),
                   float(params.g_mps2), pulse, float(params.tth_s))

    def push_reach(self, u: float) -> tuple[float, float]:
        """(V(T) T [m], its derivative with respect to u = T^2 [m/s^2]) at T = sqrt(u)."""
        T = math.sqrt(u)
        if self.pulse == "gaussian_fraction":
            kappa = impulse_time_s(self.pulse, self.tth_s, 1.0)
            lin = self.fu_max_N * kappa * u / self.mass_kg        # F_max = Fu_max
            if self.impulse_max_Ns > 0.0:
                cap = self.impulse_max_Ns * T / self.mass_kg      # F_max = I_max / (kappa T)
                if cap < lin:
                    return cap, self.impulse_max_Ns / (2.0 * T * self.mass_kg)
            return lin, self.fu_max_N * kappa / self.mass_kg
        t_imp = impulse_time_s(self.pulse, self.tth_s, T)
        f_max = self.fu_max_N if self.impulse_max_Ns <= 0.0 else min(self.fu_max_N, self.impulse_max_Ns / t_imp)
        v = f_max * t_imp / self.mass_kg
        return v * T, v / (2.0 * T)

    def f_and_slope(self, d, u: float) -> tuple[float, float]:
        """f(T) [m] (module docstring) at u = T^2 and a subgradient df/du [m/s^2]."""
        c = 0.5 * self.g_mps2
        ex, ey, ez = d[0], d[1], d[2] + c * u      # D - g T^2 / 2, g = (0, 0, -g0)
        norm = math.sqrt(ex * ex + ey * ey + ez * ez)
        push, push_du = self.push_reach(u)
        f = norm - push - 0.5 * self.rope_acc_mps2 * u
        slope = (c * ez / norm if norm > 0.0 else 0.0) - push_du - 0.5 * self.rope_acc_mps2
        return f, slope


def miss_lower_bound_m(env: Envelope, p0, pf) -> float:
    """b [m]: every plan of duration in [tf_min, tf_max] lands at least b from pf (module
    docstring); 0 when the envelope contains pf."""
    d = (float(pf[0]) - float(p0[0]), float(pf[1]) - float(p0[1]), float(pf[2]) - float(p0[2]))
    lo, hi = env.tf_min_s ** 2, env.tf_max_s ** 2
    f_lo, s_lo = env.f_and_slope(d, lo)
    f_hi, s_hi = env.f_and_slope(d, hi)
    if f_lo <= 0.0 or f_hi <= 0.0:
        return 0.0
    if s_lo >= 0.0:          # f increasing on the interval: the minimum is at tf_min
        return f_lo
    if s_hi <= 0.0:          # decreasing: at tf_max
        return f_hi
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        f_mid, s_mid = env.f_and_slope(d, mid)
        if f_mid <= 0.0:
            return 0.0
        if s_mid < 0.0:
            lo, f_lo, s_lo = mid, f_mid, s_mid
        else:
            hi, f_hi, s_hi = mid, f_mid, s_mid
    # on [lo, hi] f lies above both tangents; their pointwise max is smallest where they cross
    if s_hi - s_lo > 0.0:
        u_x = (f_lo - f_hi + s_hi * hi - s_lo * lo) / (s_hi - s_lo)
        u_x = min(max(u_x, lo), hi)
        bound = max(f_lo + s_lo * (u_x - lo), f_hi + s_hi * (u_x - hi))
    else:
        bound = min(f_lo, f_hi)
    return max(bound, 0.0)


def out_of_reach(env: Envelope, p0, pf, tol_m: float) -> float | None:
    """The certified miss lower bound b [m] when it exceeds ``tol_m`` [m] (the target is out
    of reach), else None."""
    b = miss_lower_bound_m(env, p0, pf)
    return b if b > tol_m else None


def reason(b_m: float) -> str:
    """The row's reason of a target the envelope excludes."""
    return (f"out of reach: beyond the ballistic + winch envelope (every plan misses the target "
            f"by at least {b_m:.3g} m)")
