"""Open-loop replay of a plan on the simplified model, and its verification.

A plan is replayed as the paper does with ode45: scipy's ``solve_ivp`` (RK45) with tight
tolerances (:func:`rollout`), restarted at every control step (Fr_k is piecewise constant on the
plan's control intervals, its ``t_controls_s`` (:func:`plan_controls_s`): for a box or gaussian
pulse the push [0, Tth] and N equal intervals of [Tth, tf]; N equal intervals of [0, tf] for
the other pulses and for a plan made before it carried them) and at the end of the push, with a wall-contact event (X = 0,
falling).  :func:`replay_plan` takes the same samples from the compiled fixed-step RK4 of
:mod:`clio_reach.jump.fast_replay` (8x less CPU, errors ~1e-9 m against scipy's ~3e-8 m)
whenever its error estimate accepts the plan and the path keeps 1 mm clear of the surface
whose crossing would stop the replay; otherwise scipy replays it, as before.  The model is
:func:`clio_reach.physics.model.cartesian_rhs`'s, K ropes and the leg's pulse and frame
(:mod:`clio_reach.physics.leg`) included.  Integrated along the state (p [m], v [m/s]) are, rope by
rope, the winch energies [J] ``int max(0, Fr_k l_dot_k) dt`` (motor, winding in),
``int max(0, -Fr_k l_dot_k) dt`` (brake) and the effort ``int (Fr_k l_dot_k)^2 dt`` [W^2 s];
the energy totals are their sums, the total effort is that of the total power (the cost's,
:mod:`clio_reach.jump.ocp`).  A plan is *verified* when the landing error is within
the tolerance and no path constraint is violated by more than ``violation_tol_m`` on the replay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..physics.leg import impulse_time_s, pulse_profile, push_world
from ..physics.model import RobotParams
from ..physics.scene import Scene, Wall
from .fast_replay import fast_rollout, segments, stays_clear
from .plan_check import equal_controls_s, plan_controls_s

RTOL = 1e-8   # replay tolerances: errors ~1e-7 m, far below the 1 cm verification tolerance
# absolute tolerances of (p [m], v [m/s], E_motor [J], E_brake [J], effort [W^2 s]): the energy
# quadratures, whose integrands have kinks where the winch power changes sign, are integrated to
# ~1e-4 J instead of forcing the steps down to 1e-9 J (measured on the paper's jumps: 30 % fewer
# RK45 steps, the same landing point to 4e-8 m, the energies within 1.2e-4 J)
ATOL = np.array([1e-9] * 6 + [1e-6, 1e-6, 1e-2])


def _n_states(n_ropes: int) -> int:
    """Replay states for K ropes: p, v, E_motor_k, E_brake_k, effort_k and, for K > 1, the
    effort of the total power int (sum_k Fr_k l_dot_k)^2 dt (for one rope it is effort_0)."""
    return 6 + 3 * n_ropes + (n_ropes > 1)


def _atol(n_ropes: int) -> np.ndarray:
    """ATOL of the :func:`_n_states` states."""
    return np.concatenate([ATOL[0:6], np.repeat(ATOL[6:9], n_ropes), ATOL[8:9] if n_ropes > 1 else []])


@dataclass
class Replay:
    """Result of a replay: dense samples and the figures a plan is judged by."""

    t_s: np.ndarray          # (n,) sample times [s]
    x: np.ndarray            # (n, 6) states [m, m/s]
    final_error_m: float     # distance [m] from the landing p(tf) to the target: |p(tf) - pf|, or to the patch
    kf_J: float              # K(tf) [J]
    winch_motor_J: float     # total over the ropes [J]
    winch_brake_J: float     # total over the ropes [J]
    winch_effort: float      # int (sum_k Fr_k l_dot_k)^2 dt [W^2 s], the effort of the total power
    min_clearance_m: float   # smallest (d_i - thr_i) over the path and the surfaces [m]
    min_distance_m: np.ndarray  # smallest signed distance to each surface [m]
    max_z_m: float           # highest Z of the flight above the lowest anchor [m]
    wall_contact_s: float | None
    winch_motor_ropes_J: np.ndarray | None = None   # (K,) per rope [J]
    winch_brake_ropes_J: np.ndarray | None = None   # (K,) per rope [J]
    winch_effort_ropes: np.ndarray | None = None    # (K,) per rope [W^2 s]
    mid_wall_distance_m: float = math.inf   # signed distance to the wall at t = tf/2 [m]
    # at the plan's nodes (:func:`plan_nodes_s`), the points where the OCP imposes its path rows:
    node_max_z_m: float = -math.inf   # highest Z above the lowest anchor [m]
    min_rope_m: float = math.inf      # shortest distance from an anchor, over the ropes [m]

    @property
    def winch_energy_J(self) -> float:
        return self.winch_motor_J + self.winch_brake_J

    @property
    def winch_energy_ropes_J(self) -> np.ndarray:
        return self.winch_motor_ropes_J + self.winch_brake_ropes_J


def _make_rhs(fr, push, params: RobotParams, model: str, tf_s: float, push_on: bool = True):
    """Right-hand side with the winch forces ``fr`` (K,) [N] of one control step; ``push``: the
    world push force [N] for a unit profile, a (3,) vector or a function of p; ``push_on``: the
    step starts before the push's end (the push acts on the whole step; a step after it has
    none, also at its first instant, the push's end itself)."""
    m, g0, tth = params.mass_kg, params.g_mps2, params.tth_s
    anchors = [tuple(float(c) for c in a.position_m) for a in params.ropes]
    K = len(anchors)
    n = _n_states(K)
    sqrt = math.sqrt
    pushing = model != "dirac" and push_on

    def rhs(t, y):
        px, py, pz, vx, vy, vz = y[0], y[1], y[2], y[3], y[4], y[5]
        ax = ay = az = total = 0.0
        out = [vx, vy, vz, 0.0, 0.0, 0.0] + [0.0] * (n - 6)
        for k in range(K):
            a = anchors[k]
            dx, dy, dz = px - a[0], py - a[1], pz - a[2]  # x - 0.0 is x: the single-rope numbers
            inv_l = 1.0 / sqrt(dx * dx + dy * dy + dz * dz)
            c = fr[k] * inv_l / m
            ax += c * dx
            ay += c * dy
            az += c * dz
            power = fr[k] * (dx * vx + dy * vy + dz * vz) * inv_l
            out[6 + k] = power if power > 0.0 else 0.0
            out[6 + K + k] = -power if power < 0.0 else 0.0
            out[6 + 2 * K + k] = power * power
            total += power
        if n > 6 + 3 * K:
            out[6 + 3 * K] = total * total
        if pushing:
            s = float(pulse_profile(model, t, tth, tf_s))
            f = push((px, py, pz)) if callable(push) else push
            ax += s * f[0] / m
            ay += s * f[1] / m
            az += s * f[2] / m
        out[3], out[4], out[5] = ax, ay, az - g0
        return out

    return rhs


def _wall_event(t, y):
    return y[0]


_wall_event.terminal = True
_wall_event.direction = -1


def _surface_event(surface, depth_m=1e-3):
    """Stops the integration once the path is ``depth_m`` [m] inside the surface (a grazing
    plan touches it within the solver's tolerance: that is no contact)."""
    def event(t, y):
        return float(surface.signed_distance(np.asarray(y[0:3], float))) + depth_m

    event.terminal = True
    event.direction = -1
    return event


def rollout(p0, push_N, fr_N, tf_s, params: RobotParams, model="dirac", t_eval_per_step=8,
            rtol=RTOL, atol=None, stop_at_wall=True, wall=None, t_controls_s=None):
    """Integrate from rest at p0 with the push and the piecewise-constant Fr_k [N] (fr_N: (N,)
    for one rope, (K, N) for K) on the control intervals of boundaries ``t_controls_s`` [s]
    (None: N equal intervals of [0, tf_s]); push_N: the world push force [N] at unit profile, a (3,)
    vector or a function of p (the rope frame), acting as the pulse ``model`` says.  Returns
    (t [s], y (n, :func:`_n_states`) = p, v, E_motor_k, E_brake_k, effort_k[, total effort],
    wall-contact time or None).  ``wall``: the surface whose crossing stops the integration (its
    ``signed_distance``); None: the plane X = 0."""
    # imported here: the compiled replay serves most plans, and scipy.integrate costs a fresh
    # process ~0.27 s of imports (a third of `clio-reach solve`, issue 16)
    from scipy.integrate import solve_ivp

    K = len(params.ropes)
    fr_N = np.asarray(fr_N, float).reshape(K, -1)
    N = fr_N.shape[1]
    if not callable(push_N):
        push_N = np.asarray(push_N, float)
    atol = _atol(K) if atol is None else atol
    y = np.zeros(_n_states(K))
    y[0:3] = p0
    if model == "dirac":
        f0 = push_N(tuple(p0)) if callable(push_N) else push_N
        y[3:6] = np.asarray(f0, float) * params.tth_s / params.mass_kg
    ts, ys = [np.array([0.0])], [y[None, :].copy()]
    contact = None
    event = _wall_event if wall is None else _surface_event(wall)
    bounds = equal_controls_s(float(tf_s), N) if t_controls_s is None else t_controls_s
    for a, b, k, on in segments(bounds, model, params.tth_s):
        rhs = _make_rhs([float(f) for f in fr_N[:, k]], push_N, params, model, tf_s, on)
        t_eval = np.linspace(a, b, t_eval_per_step + 1)[1:]
        # first_step: a third of the control step, instead of scipy's estimate (two rhs calls and
        # a rejected step less on most of the 30 restarts; RK45 still adapts it)
        sol = solve_ivp(rhs, (a, b), y, method="RK45", rtol=rtol, atol=atol, t_eval=t_eval,
                        first_step=(b - a) / 3.0, events=event if stop_at_wall else None)
        if sol.status == -1:
            raise RuntimeError(f"replay integration failed: {sol.message}")
        # a crossing before the segment's first sample leaves scipy's t and y empty lists (not
        # arrays: solve_ivp stacks them only when it has samples), as on a rough wall a path
        # touching the rock right after a control boundary
        ts.append(np.asarray(sol.t, float))
        ys.append(np.asarray(sol.y, float).reshape(len(y), -1).T)
        if stop_at_wall and sol.status == 1:
            contact = float(sol.t_events[0][0])
            ts.append(sol.t_events[0])
            ys.append(sol.y_events[0])
            break
        y = sol.y[:, -1].copy()
    return np.concatenate(ts), np.vstack(ys), contact


def _dense_positions(t, x, between: int = 3) -> np.ndarray:
    """(n, 3) positions [m]: the samples and ``between`` cubic Hermite points between each two."""
    p, v = x[:, 0:3], x[:, 3:6]
    h = np.diff(t)[:, None]
    keep = h[:, 0] > 0
    out = [p[:1]]
    s = np.arange(1, between + 1) / (between + 1)
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    a, b, va, vb, hk = p[:-1][keep], p[1:][keep], v[:-1][keep], v[1:][keep], h[keep]
    mid = (h00[None, :, None] * a[:, None] + h10[None, :, None] * (hk * va)[:, None]
           + h01[None, :, None] * b[:, None] + h11[None, :, None] * (hk * vb)[:, None])
    seg = np.concatenate([mid, b[:, None]], axis=1).reshape(-1, 3)
    out.append(seg)
    return np.vstack(out)


def _fast_samples(plan, p0, push, fr, params: RobotParams, model: str, bounds):
    """:func:`~clio_reach.jump.fast_replay.fast_rollout` of a plan (None: it does not apply)."""
    if callable(push):  # the rope frame: the integrator takes the push's components
        comps = np.array([plan["fun_N"], plan["fut_N"], plan.get("fub_N", 0.0) or 0.0], float)
        v0 = np.asarray(push(tuple(p0)), float) * params.tth_s / params.mass_kg
        vec = comps
    else:
        vec = np.asarray(push, float)
        v0 = vec * params.tth_s / params.mass_kg
    if model != "dirac":
        v0 = np.zeros(3)
    try:
        return fast_rollout(p0, v0, vec, fr, float(plan["tf_s"]), params, model, bounds)
    except (RuntimeError, ValueError):  # e.g. a plan whose Fr rows do not match the robot's ropes
        return None


def replay_plan(plan: dict, scene: Scene, params: RobotParams, thresholds_m=None,
                impulse_model: str | None = None, tolerance_m=None,
                landing_radius_m: float | None = None, target_distance=None,
                integrator: str = "auto") -> Replay:
    """Replay a plan given as a dict with the keys of ``solve --json`` (p0_m, target_m, normal,
    tangent, fun_N, fut_N, fr_N, tf_s, impulse_model; fub_N, push_frame and fr_ropes_N when
    present).  ``impulse_model`` overrides the plan's (e.g. replay a dirac plan with the
    gaussian thrust).

    ``integrator``: "auto" -- the compiled fixed-step RK4 of :mod:`clio_reach.jump.fast_replay`
    when its error estimate accepts the plan and the path keeps clear of the surface whose
    crossing stops the replay, else scipy (:func:`rollout`); "scipy" -- always scipy.

    The clearance (``min_clearance_m``) is judged along the whole path: at the integrator's
    output samples (8 per control interval) and at 3 points between every two of them (the cubic
    Hermite interpolant of the samples' positions and velocities, whose error is O(h^4), far
    below a millimetre), except p0 itself and, when ``landing_radius_m`` [m] is given, the points
    within that radius of the plan's landing point (``landing_m``, the target itself when
    absent): the path may enter a surface only there (the landing rule of
    :mod:`clio_reach.physics.scene`).  ``target_distance``: p -> distance [m] from the target set
    (a landing patch, :class:`~clio_reach.physics.targets.Patch`), the ``final_error_m`` of the
    replayed landing point; None: the distance from the point target."""
    model = impulse_model or plan.get("impulse_model", "dirac")
    push = plan_push(plan, params)
    # fr_N is the first rope's (the single-rope key, authoritative), fr_ropes_N[1:] the others'
    fr = [list(plan["fr_N"])] + [list(r) for r in (plan.get("fr_ropes_N") or [])[1:]]
    wall = None if isinstance(scene.wall, Wall) else scene.wall
    p0 = np.asarray(plan["p0_m"], float)
    bounds = plan_controls_s(plan)
    fast = _fast_samples(plan, p0, push, fr, params, model, bounds) if integrator == "auto" else None
    if fast is not None:
        t, y = fast
        dense = _dense_positions(t, y[:, 0:6])
        if not stays_clear(dense, wall):
            fast = None   # near the stopping surface: scipy's event decides where the replay ends
    if fast is None:
        t, y, contact = rollout(p0, push, fr, plan["tf_s"], params, model, wall=wall, t_controls_s=bounds)
        dense = _dense_positions(t, y[:, 0:6])
    else:
        contact = None
    K = len(params.ropes)
    pf = np.asarray(plan["target_m"], float)
    x = y[:, 0:6]
    dist = scene.distances(dense)  # (n_surf, n)
    if thresholds_m is None:
        thresholds_m = np.zeros(len(scene.surfaces))
    # the first sample is p0 itself, where the foot touches its surface: judge the flight only
    clearance = dist[:, 1:] - np.asarray(thresholds_m, float)[:, None]
    if landing_radius_m is not None:
        centre = np.asarray(plan.get("landing_m", pf), float)
        far = np.linalg.norm(dense[1:] - centre, axis=1) > landing_radius_m
        clearance = clearance[:, far]
    end = y[-1]
    z_top = min(float(a.position_m[2]) for a in params.ropes)
    tn = plan_nodes_s(plan)
    tn = tn[(tn > 0.0) & (tn <= t[-1])]   # the flight (p0 is given), up to a wall contact
    nodes = np.stack([np.interp(tn, t, x[:, i]) for i in range(3)], axis=1)
    return Replay(
        t_s=t, x=x,
        final_error_m=float(np.linalg.norm(end[0:3] - pf)) if target_distance is None
        else float(target_distance(end[0:3])),
        kf_J=float(0.5 * params.mass_kg * np.dot(end[3:6], end[3:6])),
        winch_motor_J=float(end[6:6 + K].sum()), winch_brake_J=float(end[6 + K:6 + 2 * K].sum()),
        winch_effort=float(end[-1]),
        winch_motor_ropes_J=end[6:6 + K].copy(), winch_brake_ropes_J=end[6 + K:6 + 2 * K].copy(),
        winch_effort_ropes=end[6 + 2 * K:6 + 3 * K].copy(),
        min_clearance_m=float(clearance.min()) if clearance.size else math.inf,
        min_distance_m=dist[:, 1:].min(axis=1) if dist.shape[1] > 1 else dist[:, 0],
        max_z_m=(float(x[1:, 2].max()) if len(x) > 1 else float(x[0, 2])) - z_top,
        node_max_z_m=float(nodes[:, 2].max()) - z_top if len(nodes) else -math.inf,
        wall_contact_s=contact, min_rope_m=_min_rope_m(nodes, params),
        mid_wall_distance_m=float(scene.wall.signed_distance(
            np.array([np.interp(0.5 * float(plan["tf_s"]), t, x[:, i]) for i in range(3)]))),
    )


def plan_nodes_s(plan: dict) -> np.ndarray:
    """The times [s] of the plan's nodes, where the OCP imposes its path rows: ``path_t_s`` when
    the plan carries it, else the ends of its control intervals (:func:`plan_controls_s`)."""
    t = plan.get("path_t_s")
    if t is not None and len(t) > 0:
        return np.asarray(t, float).reshape(-1)
    return plan_controls_s(plan)


def _min_rope_m(points_m: np.ndarray, params: RobotParams) -> float:
    """The shortest distance [m] of ``points_m`` (n, 3) from any of the robot's anchors (inf
    for no point)."""
    if len(points_m) == 0:
        return math.inf
    return min(float(np.linalg.norm(points_m - np.asarray(a.position_m, float), axis=1).min())
               for a in params.ropes)


def plan_push(plan: dict, params: RobotParams):
    """The plan's push as :func:`rollout` takes it: the world force [N] at unit profile, a
    vector in the fixed surface frame, a function of p in the rope frame."""
    comps = (plan["fun_N"], plan["fut_N"], plan.get("fub_N", 0.0))
    frame = plan.get("push_frame", "surface")
    n, t = np.asarray(plan["normal"], float), np.asarray(plan["tangent"], float)
    anchor = params.ropes[0].position_m
    if frame == "rope":
        return lambda p: push_world(comps, p, "rope", n, t, anchor)
    return np.asarray(push_world(comps, None, "surface", n, t, anchor), float)


def plan_impulse_N_s(plan: dict, params: RobotParams) -> np.ndarray:
    """The push's impulse components (n, t, b) [N s] in the push frame."""
    T = impulse_time_s(plan.get("impulse_model", "dirac"), params.tth_s, plan["tf_s"])
    return np.array([plan["fun_N"], plan["fut_N"], plan.get("fub_N", 0.0)]) * T


def verify(rep: Replay, tolerance_m: float, violation_tol_m: float = 1e-3,
           mid_jump_clearance_m: float = 0.0, anchor_margin_m: float = 0.0,
           l_min_m: float = 0.0) -> tuple[bool, str]:
    """(verified, reason): the replayed landing point within ``tolerance_m`` of the target (the
    point, or the nearest point of a landing patch: ``final_error_m``) and none of the OCP's path
    rows violated beyond ``violation_tol_m`` [m]: along the replayed flight the clearances and Z
    at most the lowest anchor's; at the plan's nodes (where the OCP imposes them,
    :func:`plan_nodes_s`) Z at most the lowest anchor's less ``anchor_margin_m`` [m]
    (``ocp.anchor_margin_m``) and every rope at least ``l_min_m`` [m] long (``ocp.l_min_m``);
    when ``mid_jump_clearance_m`` [m] > 0, that distance from the wall at t = tf/2.  Between the
    nodes the path may rise above the anchor less its margin (the margin absorbs it: the paper's
    first jump, whose Z row binds, rises 1.5 mm above it between two nodes)."""
    if not math.isfinite(rep.final_error_m):
        return False, "replay diverged"
    if rep.final_error_m > tolerance_m:
        if rep.wall_contact_s is not None:
            return False, f"replay hits the wall at t = {rep.wall_contact_s:.3f} s"
        return False, f"replay lands {rep.final_error_m:.4g} m from the target (tolerance {tolerance_m:g} m)"
    if rep.min_clearance_m < -violation_tol_m:
        return False, f"replay violates a clearance by {-rep.min_clearance_m:.4g} m"
    if rep.max_z_m > violation_tol_m:
        return False, f"replay rises {rep.max_z_m:.4g} m above the anchor"
    if rep.node_max_z_m > -anchor_margin_m + violation_tol_m:
        return False, (f"replay rises to {rep.node_max_z_m:.4g} m from the anchor's height at a node "
                       f"(ocp.anchor_margin_m = {anchor_margin_m:g} m: at most {-anchor_margin_m:g} m)")
    if rep.min_rope_m < l_min_m - violation_tol_m:
        return False, f"replay shortens a rope to {rep.min_rope_m:.4g} m at a node (ocp.l_min_m = {l_min_m:g} m)"
    if mid_jump_clearance_m > 0.0 and rep.mid_wall_distance_m < mid_jump_clearance_m - violation_tol_m:
        return False, (f"replay passes {rep.mid_wall_distance_m:.4g} m from the wall at mid-flight "
                       f"(ocp.mid_jump_clearance_m = {mid_jump_clearance_m:g} m)")
    return True, ""
