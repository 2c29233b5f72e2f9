"""Initial guesses and warm starts for the jump OCP.

* :func:`pendulum_guess` -- the paper's guess: tf from the time constant of the pendulum
  linearised at p0 about the nearest anchor (the shortest rope), a path from p0 to pf bowed away
  from the lift-off surface, the ropes sharing the weight, and a push that starts the path
  (clipped into the friction cone).
* :func:`rollout_guess` -- a dynamically consistent guess: chosen controls integrated on the model
  (used for the "wind in first" starts that reach far lateral targets, as the paper explains).
* A warm start is a previous :class:`~clio_reach.jump.solver.Solution` (primal and duals) of the same NLP.

All forces in N, times in s, lengths in m.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.leg import impulse_time_s
from ..physics.model import RobotParams, pendulum_time_constant_s
from .solver import JumpSolver
from .simulate import plan_push, rollout


def clip_to_cone(fun_N: float, fut_N: float, mu: float, fu_max_N: float) -> tuple[float, float]:
    """Project a push (Fun, Fut) [N] into the friction cone |Fut| <= mu Fun, |Fu| <= Fu_max."""
    fun = max(float(fun_N), 0.0)
    fut = float(np.clip(fut_N, -mu * fun, mu * fun))
    norm = math.hypot(fun, fut)
    if norm > fu_max_N:
        fun, fut = fun * fu_max_N / norm, fut * fu_max_N / norm
    return fun, fut


def clip_to_cone_3d(fun_N: float, fut_N: float, fub_N: float, mu: float,
                    fu_max_N: float) -> tuple[float, float, float]:
    """Project a 3-D push (Fun, Fut, Fub) [N] into |(Fut, Fub)| <= mu Fun, |F| <= Fu_max (the
    2-D :func:`clip_to_cone` when Fub = 0)."""
    if fub_N == 0.0:
        return (*clip_to_cone(fun_N, fut_N, mu, fu_max_N), 0.0)
    fun = max(float(fun_N), 0.0)
    fut, fub = float(fut_N), float(fub_N)
    tang = math.hypot(fut, fub)
    if tang > mu * fun:
        fut, fub = (fut * mu * fun / tang, fub * mu * fun / tang) if tang > 0 else (0.0, 0.0)
    norm = math.sqrt(fun * fun + fut * fut + fub * fub)
    if norm > fu_max_N:
        fun, fut, fub = fun * fu_max_N / norm, fut * fu_max_N / norm, fub * fu_max_N / norm
    return fun, fut, fub


def nearest_anchor(p, params: RobotParams):
    """The anchor of the shortest rope at p: the pendulum the guesses swing about."""
    p = np.asarray(p, float)
    return min(params.ropes, key=lambda a: float(np.linalg.norm(p - np.asarray(a.position_m))))


def holding_forces_N(p, params: RobotParams) -> np.ndarray:
    """Winch forces Fr_k [N] (K,) that share the weight at p: each rope holds an equal share of
    m g along its vertical component, clipped into its bounds."""
    p = np.asarray(p, float)
    K = len(params.ropes)
    out = []
    for a in params.ropes:
        r = p - np.asarray(a.position_m, float)
        l = float(np.linalg.norm(r))
        out.append(-float(np.clip(params.mass_kg * params.g_mps2 * abs(r[2]) / l / K, a.fr_min_N, a.fr_max_N)))
    return np.array(out)


def pendulum_tf_s(p0, params: RobotParams, factor: float = 1.0) -> float:
    """tf guess [s]: factor * pi * sqrt(l0/g), the half period of the linearised pendulum of
    the shortest rope at p0 (:func:`nearest_anchor`)."""
    a = np.asarray(nearest_anchor(p0, params).position_m, float)
    return factor * math.pi * pendulum_time_constant_s(float(np.linalg.norm(np.asarray(p0, float) - a)), params)


def _push_time_s(solver: JumpSolver, tf_s: float) -> float:
    return impulse_time_s(solver.settings.impulse_model, solver.params.tth_s, tf_s)


def pendulum_guess(solver: JumpSolver, p0, pf, normal, tangent, mu: float,
                   tf_factor: float = 1.0, bow: float = 0.3) -> np.ndarray:
    """The paper's cold guess as a decision vector of ``solver``'s NLP."""
    params = solver.params
    p0, pf = np.asarray(p0, float), np.asarray(pf, float)
    n, t = np.asarray(normal, float), np.asarray(tangent, float)
    s = solver.settings
    tf = float(np.clip(pendulum_tf_s(p0, params, tf_factor), s.tf_min_s, s.tf_max_s))
    delta = pf - p0
    h = bow * max(np.linalg.norm(delta), 0.5)

    def state_at(time_s):
        u = time_s / tf
        pos = p0 + delta * u + h * math.sin(math.pi * u) * n
        vel = (delta + h * math.pi * math.cos(math.pi * u) * n) / tf
        return np.concatenate([pos, vel])

    v0 = state_at(0.0)[3:6]
    push = params.mass_kg * v0 / _push_time_s(solver, tf)
    fun, fut, fub = clip_to_cone_3d(float(push @ n), float(push @ t),
                                    float(push @ np.cross(n, t)) if params.n_push == 3 else 0.0,
                                    mu, params.fu_max_N)
    fr = np.repeat(holding_forces_N(p0, params)[:, None], solver.tr.idx_fr.shape[1], axis=1)
    return solver.pack(tf, fun, fut, fr, state_at, fub_N=fub)


def rollout_guess(solver: JumpSolver, p0, normal, tangent, tf_s: float, fun_N: float,
                  fut_N: float, fr_N) -> np.ndarray:
    """Decision vector of the trajectory that the given controls produce on the model (fr_N on
    the control intervals of ``solver``'s NLP)."""
    params = solver.params
    n, t = np.asarray(normal, float), np.asarray(tangent, float)
    plan = {"fun_N": fun_N, "fut_N": fut_N, "normal": n, "tangent": t,
            "push_frame": params.push_frame}
    push = plan_push(plan, params)
    ts, ys, _ = rollout(np.asarray(p0, float), push, fr_N, tf_s, params,
                        solver.settings.impulse_model, t_eval_per_step=12, rtol=1e-6, atol=1e-6,
                        stop_at_wall=False, t_controls_s=solver.tr.control_times_s(tf_s))
    ts_u, keep = np.unique(ts, return_index=True)
    ys_u = ys[keep]
    v_plus = ys_u[0, 3:6]

    def state_at(time_s):
        if time_s <= 0.0:
            return np.concatenate([p0, v_plus])
        return np.array([np.interp(time_s, ts_u, ys_u[:, i]) for i in range(6)])

    return solver.pack(tf_s, fun_N, fut_N, fr_N, state_at)


def wind_in_guess(solver: JumpSolver, p0, pf, normal, tangent, mu: float,
                  wind_fraction: float = 0.3, tf_factor: float = 1.0) -> np.ndarray:
    """A start for far lateral targets: push at the friction boundary towards the target's side,
    wind the rope in at full force for the first ``wind_fraction`` of the jump, then brake
    against the weight so that the pendulum swings out on a shortened rope."""
    params = solver.params
    s = solver.settings
    p0, pf = np.asarray(p0, float), np.asarray(pf, float)
    n, t = np.asarray(normal, float), np.asarray(tangent, float)
    tf = float(np.clip(pendulum_tf_s(p0, params, tf_factor), s.tf_min_s, s.tf_max_s))
    side = 1.0 if float((pf - p0) @ t) >= 0.0 else -1.0
    speed = max(np.linalg.norm(pf - p0) / tf, 1.0)
    fu = min(params.mass_kg * speed / _push_time_s(solver, tf), params.fu_max_N)
    fun = fu / math.sqrt(1.0 + mu * mu)
    fun, fut = clip_to_cone(fun, side * mu * fun, mu, params.fu_max_N)
    N, n_c = s.n_intervals, solver.tr.idx_fr.shape[1]
    # the first wind_fraction of the N flight intervals, and the push's own interval if it has one
    k_wind = max(1, int(round(wind_fraction * N))) + (n_c - N)
    K = len(params.ropes)
    # every rope brakes against its share of half the weight, after winding in at full force
    fr = np.array([np.full(n_c, -float(np.clip(0.5 * params.mass_kg * params.g_mps2 / K, a.fr_min_N, a.fr_max_N)))
                   for a in params.ropes])
    for k, a in enumerate(params.ropes):
        fr[k, :k_wind] = -a.fr_max_N
    return rollout_guess(solver, p0, n, t, tf, fun, fut, fr)
