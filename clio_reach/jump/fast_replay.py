"""The replay's integrator, built once: fixed-step RK4 in one CasADi function, its step checked
by an error estimate, the winch energies exact from the rope lengths.

:func:`clio_reach.jump.simulate.rollout` integrates a plan with scipy's RK45 in Python (about
7 ms a plan, a third of a sweep's CPU).  :func:`fast_rollout` integrates the same model on the
same segments and returns the same samples, in one call of a CasADi function built once per
robot, pulse and number of segments (:func:`_roll_function`, cached).

Notation (units SI, as in :mod:`clio_reach.physics.model` and :mod:`clio_reach.physics.leg`):
state p [m], v [m/s]; rope k's force Fr_k [N] (constant on a control interval), length
l_k = |p - a_k| [m], rate l_dot_k [m/s] and winch power P_k = Fr_k l_dot_k [W].

* **Segments and samples.**  The segments are :func:`~clio_reach.jump.simulate.rollout`'s: the
  plan's control intervals (its ``t_controls_s``: for a box or gaussian pulse the push [0, Tth]
  and N equal intervals of [Tth, tf]; a plan without it, N equal intervals of [0, tf]), split
  at the end of the push (pulses other than ``dirac``).
  Each segment has SAMPLES = 8 equal sample steps (the replay's output samples, at the times
  rollout's ``t_eval`` gives) of M RK4 substeps each.  The push acts on the segments that start
  before its end.
* **What is integrated.**  p, v and the effort quadratures int P_k^2 dt (and, for K > 1, the
  effort of the total power int (sum_k P_k)^2 dt): their integrands are smooth on a segment.
* **The energies, exactly.**  The integrands max(0, +-P_k) of the motor and brake energies have
  kinks where l_dot_k changes sign, which a fixed-step method integrates to O(h^2).  They are
  not integrated: on a segment Fr_k is constant, so int max(0, Fr_k l_dot_k) dt is the sum over
  the monotone pieces of l_k of max(0, Fr_k dl_k), and the brake's is max(0, -Fr_k dl_k).  The
  l_k at the samples come from the integrated positions; where l_dot_k changes sign between two
  samples, the piece is split at the extremum of the cubic Hermite interpolant of (l_k,
  l_dot_k) (its value has an O(h^4) error: below 1e-9 m at the sample spacing).
* **Error control.**  Every replay is integrated twice in the same call, with M and 2M
  substeps; the local RK4 error of the 2M result is estimated by Richardson as
  |x_2M - x_M| / 15 at every sample (states p, v, efforts scaled by their tolerances,
  ``ERROR_TOL``).  The 2M result is returned when the estimate is within tolerance; otherwise
  None, and the caller replays with scipy (:mod:`clio_reach.jump.simulate`).

The caller (:func:`clio_reach.jump.simulate.replay_plan`) also falls back to scipy for the plans
whose path comes within ``STOP_MARGIN_M`` of the surface whose crossing stops the replay (the
wall event): there scipy's event time is the result, and the fast path does not locate events.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..physics.leg import pulse_shape, push_world, thrust_end_s
from ..physics.model import RobotParams, rope_vector
from .buffered import BufferedCall
from .plan_check import equal_controls_s

SAMPLES = 8              # output samples per segment (rollout's t_eval_per_step)
SUBSTEPS = 2             # RK4 substeps per sample of the coarse pass (the fine pass has twice)
THRUST_SUBSTEPS = 8      # ... on the segments of the push (its profile is sharp: sigma = Tth/6)
REFINE = (1, 8)          # substep multipliers tried in turn until the estimate accepts (x8: the
#                          RK4 error / 4096; measured: the sweep's plans pass at x1)
POSITION_TOL_M = 1e-9    # accepted RK4 error estimate of the positions [m] ...
VELOCITY_TOL_MPS = 1e-8  # ... of the velocities [m/s] (scipy's replay: ~3e-8)
EFFORT_RTOL = 1e-9       # ... of the effort quadratures, relative to the effort [-]
STOP_MARGIN_M = 1e-3     # closer than this to the stopping surface: scipy replays the plan [m]

_CACHE: dict = {}


def n_ode_states(n_ropes: int) -> int:
    """p, v, effort_k and, for K > 1, the effort of the total power."""
    return 6 + n_ropes + (n_ropes > 1)


def _rhs(params: RobotParams, pulse: str, push_frame: str):
    """(t, x, P) -> x_dot as CasADi SX, P = (Fr_k, t_start, duration, push on, tf, f (3)): f is
    the world push force at unit profile (surface frame) or its components (rope frame)."""
    K = len(params.ropes)
    m, g0, tth = params.mass_kg, params.g_mps2, params.tth_s
    anchor0 = params.ropes[0].position_m

    def rhs(t, x, P):
        p, v = x[0:3], x[3:6]
        acc = [0.0, 0.0, -g0]
        out = [v[0], v[1], v[2]]
        efforts, total = [], 0.0
        for k, a in enumerate(params.ropes):
            r = rope_vector(p, a.position_m)
            inv_l = 1.0 / ca.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
            c = P[k] * inv_l / m
            for i in range(3):
                acc[i] = acc[i] + c * r[i]
            power = P[k] * (r[0] * v[0] + r[1] * v[1] + r[2] * v[2]) * inv_l
            efforts.append(power * power)
            total = total + power
        if pulse != "dirac":
            on, tf, f = P[K + 2], P[K + 3], P[K + 4:K + 7]
            if push_frame == "rope":
                f = push_world([f[0], f[1], f[2]], p, "rope", None, None, anchor0, sqrt=ca.sqrt)
            s = on * pulse_shape(pulse, t, tth, tf, exp=ca.exp) / m
            for i in range(3):
                acc[i] = acc[i] + s * f[i]
        out += acc + efforts
        if K > 1:
            out.append(total * total)
        return ca.vertcat(*out)

    return rhs


def _step_function(params, pulse, push_frame):
    """One RK4 step (x, P, t, h) -> x(t + h) as an SX function (built once, then inlined)."""
    key = ("step", params, pulse, push_frame)
    if key not in _CACHE:
        K = len(params.ropes)
        x = ca.SX.sym("x", n_ode_states(K))
        P = ca.SX.sym("P", K + 7)
        t, h = ca.SX.sym("t"), ca.SX.sym("h")
        rhs = _rhs(params, pulse, push_frame)
        k1 = rhs(t, x, P)
        k2 = rhs(t + 0.5 * h, x + 0.5 * h * k1, P)
        k3 = rhs(t + 0.5 * h, x + 0.5 * h * k2, P)
        k4 = rhs(t + h, x + h * k3, P)
        _CACHE[key] = ca.Function("rk4", [x, P, t, h], [x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)])
    return _CACHE[key]


def _segment_function(params, pulse, push_frame, substeps: int):
    """x0, P -> (state at the segment's end, (n, SAMPLES) states at its samples), the RK4
    steps inlined (SX: the symbolic calls are expanded in C++, not in Python)."""
    key = ("segment", params, pulse, push_frame, substeps)
    if key in _CACHE:
        return _CACHE[key]
    K = len(params.ropes)
    x0 = ca.SX.sym("x0", n_ode_states(K))
    P = ca.SX.sym("P", K + 7)
    t0, dur = P[K], P[K + 1]
    step = _step_function(params, pulse, push_frame)
    h = dur / (SAMPLES * substeps)
    x, out = x0, []
    for i in range(SAMPLES):
        for j in range(substeps):
            x = step(x, P, t0 + (i * substeps + j) * h, h)
        out.append(x)
    _CACHE[key] = ca.Function("segment", [x0, P], [x, ca.horzcat(*out)])
    return _CACHE[key]


def _roll_function(params: RobotParams, pulse: str, n_segments: int, n_thrust: int, refine: int = 1):
    """x0, P (n_p, S) -> (coarse samples, fine samples), each (n, SAMPLES S): the first
    ``n_thrust`` segments with ``refine`` THRUST_SUBSTEPS, the others with ``refine`` SUBSTEPS
    (coarse), twice as many (fine).  Built once per (robot, pulse, S, thrust segments, refine)."""
    key = (params, pulse, n_segments, n_thrust, refine)
    if key in _CACHE:
        return _CACHE[key]
    K = len(params.ropes)
    x0 = ca.MX.sym("x0", n_ode_states(K))
    P = ca.MX.sym("P", K + 7, n_segments)
    outs = []
    for mult in (1, 2):
        x, parts = x0, []
        for count, sub, cols in ((n_thrust, THRUST_SUBSTEPS, slice(0, n_thrust)),
                                 (n_segments - n_thrust, SUBSTEPS, slice(n_thrust, n_segments))):
            if count == 0:
                continue
            seg = _segment_function(params, pulse, params.push_frame, sub * mult * refine)
            ends, samples = seg.mapaccum("roll", count)(x, P[:, cols])
            x = ends[:, -1]
            parts.append(samples)
        outs.append(ca.horzcat(*parts))
    f = ca.Function("replay", [x0, P], outs)
    if len(_CACHE) > 64:
        _CACHE.clear()
    _CACHE[key] = _Call(f, n_ode_states(K), K + 7, n_segments)
    return _CACHE[key]


class _Call:
    """The replay function called through its buffer interface
    (:class:`~clio_reach.jump.buffered.BufferedCall`: no DM conversions, a buffer per thread):
    x0, P (n_p, S) -> the coarse and the fine samples, each (SAMPLES S, n).  CasADi stores
    matrices column by column, so P goes in and the samples come out in Fortran order."""

    def __init__(self, f, n: int, n_p: int, n_segments: int):
        self.call = BufferedCall(f)
        self.shape = (n, SAMPLES * n_segments)

    def __call__(self, x0, P):
        coarse, fine = self.call.positional(x0, np.asarray(P, float).ravel(order="F"))
        return coarse.reshape(self.shape, order="F").T, fine.reshape(self.shape, order="F").T


def segments(t_controls_s, pulse: str, tth_s: float):
    """[(start [s], end [s], control interval, push on)] of the replay: rollout's breaks, the
    boundaries ``t_controls_s`` [s] of the control intervals (the last one tf; see
    :func:`~clio_reach.jump.plan_check.equal_controls_s`, :func:`clio_reach.jump.ocp.control_times_s`) and the end of
    the push."""
    bounds = np.asarray(t_controls_s, float)
    n, tf_s = len(bounds) - 1, float(bounds[-1])
    breaks = list(bounds)
    t_end = 0.0
    if pulse != "dirac":
        t_end = min(thrust_end_s(pulse, tth_s, tf_s), tf_s)
        breaks = sorted(set(breaks + [t_end]))
    out = []
    for a, b in zip(breaks[:-1], breaks[1:]):
        if b - a <= 0.0:
            continue
        k = min(max(int(np.searchsorted(bounds, 0.5 * (a + b), side="right")) - 1, 0), n - 1)
        out.append((a, b, k, pulse != "dirac" and a < t_end))
    return out


def sample_times(a, b) -> np.ndarray:
    """(S, SAMPLES) sample times [s] of the segments [a_j, b_j]: np.linspace(a_j, b_j,
    SAMPLES + 1)[1:] of each, to the last bit (i step + a, the last one b itself)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    step = (b - a) / SAMPLES
    t = np.arange(1, SAMPLES + 1)[None, :] * step[:, None] + a[:, None]
    t[:, -1] = b
    return t


def _quadratic_roots(a: float, b: float, c: float) -> list:
    """Real roots of a s^2 + b s + c (the numerically stable form)."""
    if a == 0.0:
        return [-c / b] if b != 0.0 else []
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return []
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    return [q / a, c / q] if q != 0.0 else [0.0]


def _rope_energies(t, x, fr_samples, anchors):
    """(E_motor, E_brake) (n, K) [J], cumulative at the samples: sum over the monotone pieces of
    l_k of max(0, +-Fr_k dl_k), the pieces split at the Hermite extrema of l_k between samples.
    ``fr_samples``: (n - 1, K) the force on each sample step [N]."""
    n = len(t)
    K = len(anchors)
    motor, brake = np.zeros((n, K)), np.zeros((n, K))
    dt = np.diff(t)
    for k, a in enumerate(anchors):
        r = x[:, 0:3] - np.asarray(a, float)
        l = np.linalg.norm(r, axis=1)
        ld = np.sum(r * x[:, 3:6], axis=1) / l
        la, lb, da, db = l[:-1], l[1:], ld[:-1] * dt, ld[1:] * dt
        # the Hermite cubic H(s) of (l, l_dot) on a step, s in [0, 1]; H'(s) = A s^2 + B s + C
        A = 6.0 * (la - lb) + 3.0 * (da + db)
        B = -6.0 * (la - lb) - 4.0 * da - 2.0 * db
        C = da
        net = lb - la
        var = np.abs(net)          # total variation of l over each step [m]
        # steps where H' changes sign: at the ends (one root in (0, 1)), or twice inside
        with np.errstate(divide="ignore", invalid="ignore"):
            vertex = -B / (2.0 * A)
            twice = ((A != 0.0) & (vertex > 0.0) & (vertex < 1.0)
                     & (np.sign(C) * (C - B * B / (4.0 * A)) < 0.0))
        split = (np.sign(da) * np.sign(db) < 0) | twice
        for i in np.flatnonzero(split):
            s = [r for r in _quadratic_roots(float(A[i]), float(B[i]), float(C[i])) if 0.0 < r < 1.0]
            if not s:
                continue
            pts = np.array([0.0] + sorted(s) + [1.0])
            h00, h10 = 2 * pts**3 - 3 * pts**2 + 1, pts**3 - 2 * pts**2 + pts
            h01, h11 = -2 * pts**3 + 3 * pts**2, pts**3 - pts**2
            vals = h00 * la[i] + h10 * da[i] + h01 * lb[i] + h11 * db[i]
            vals[0], vals[-1] = la[i], lb[i]
            var[i] = float(np.sum(np.abs(np.diff(vals))))
        fr = fr_samples[:, k]
        # on a monotone piece P = Fr dl/dt keeps its sign: the up and down variations of l
        up, down = 0.5 * (var + net), 0.5 * (var - net)   # l increasing / decreasing [m]
        # Fr <= 0 (pulls): winding in (l down) is motor work -Fr down, paying out is brake work
        m_step = np.maximum(0.0, fr) * up + np.maximum(0.0, -fr) * down
        b_step = np.maximum(0.0, -fr) * up + np.maximum(0.0, fr) * down
        motor[1:, k], brake[1:, k] = np.cumsum(m_step), np.cumsum(b_step)
    return motor, brake


def _integrate(p0, v0, push_vec, fr_N, tf_s, params: RobotParams, model: str, refine: int = 1,
               t_controls_s=None):
    """(segments, P, x0, coarse samples, fine samples) of a replay (see :func:`fast_rollout`)."""
    K = len(params.ropes)
    fr_N = np.asarray(fr_N, float).reshape(K, -1)
    N = fr_N.shape[1]
    bounds = equal_controls_s(float(tf_s), N) if t_controls_s is None else t_controls_s
    segs = segments(bounds, model, params.tth_s)
    S = len(segs)
    n_thrust = sum(1 for s in segs if s[3])
    Pm = np.zeros((K + 7, S))
    for j, (a, b, k, on) in enumerate(segs):
        Pm[0:K, j] = fr_N[:, k]
        Pm[K:K + 4, j] = (a, b - a, 1.0 if on else 0.0, tf_s)
        Pm[K + 4:K + 7, j] = push_vec
    x0 = np.zeros(n_ode_states(K))
    x0[0:3], x0[3:6] = p0, v0
    coarse, fine = _roll_function(params, model, S, n_thrust, refine)(x0, Pm)
    return segs, Pm, x0, coarse, fine


def error_ratio(coarse: np.ndarray, fine: np.ndarray) -> float:
    """The largest Richardson estimate |fine - coarse| / 15 of the fine pass's RK4 error over
    the samples, as a share of its tolerance (positions, velocities, efforts): <= 1 accepts."""
    err = np.abs(fine - coarse) / 15.0
    eff_tol = EFFORT_RTOL * np.maximum(np.abs(fine[-1, 6:]), 1.0)
    return float(max(err[:, 0:3].max() / POSITION_TOL_M, err[:, 3:6].max() / VELOCITY_TOL_MPS,
                     (err[:, 6:] / eff_tol).max()))


def fast_rollout(p0, v0, push_vec, fr_N, tf_s, params: RobotParams, model: str = "dirac", t_controls_s=None):
    """The samples of :func:`clio_reach.jump.simulate.rollout` (without the wall event): (t [s],
    y (n, 6 + 3K [+1]) in rollout's layout), or None when the error estimate exceeds the
    tolerance or a state is not finite.  ``v0``: the velocity after the push at t = 0 [m/s]
    (dirac) or zero; ``push_vec``: the world push force at unit profile [N] (surface frame) or
    its components (rope frame, ``params.push_frame``); ``t_controls_s``: the boundaries of the
    control intervals [s] (None: N equal intervals of [0, tf])."""
    K = len(params.ropes)
    for refine in REFINE:
        segs, Pm, x0, coarse, fine = _integrate(p0, v0, push_vec, fr_N, tf_s, params, model, refine, t_controls_s)
        if not np.all(np.isfinite(fine)):
            return None
        if error_ratio(coarse, fine) <= 1.0:
            break
    else:
        return None
    t = np.concatenate([[0.0], sample_times([g[0] for g in segs], [g[1] for g in segs]).ravel()])
    x = np.vstack([x0[None, :], fine])
    fr_steps = np.repeat(Pm[0:K, :].T, SAMPLES, axis=0)  # (n - 1, K)
    motor, brake = _rope_energies(t, x, fr_steps, [a.position_m for a in params.ropes])
    parts = [x[:, 0:6], motor, brake, x[:, 6:6 + K]]
    if K > 1:
        parts.append(x[:, 6 + K:7 + K])
    return t, np.hstack(parts)


def stays_clear(dense_m: np.ndarray, wall) -> bool:
    """Does the path (``dense_m`` (n, 3) [m], from p0 on) keep more than STOP_MARGIN_M from
    the point where rollout's wall event stops it (X = 0 for ``wall`` None, else the
    surface's signed distance -1 mm)?  The first point, p0, is not judged (an event is a
    crossing after the start)."""
    pts = dense_m[1:]
    if pts.size == 0:
        return True
    value = pts[:, 0] if wall is None else np.asarray(wall.signed_distance(pts.T), float) + 1e-3
    return bool(np.all(value > STOP_MARGIN_M))

