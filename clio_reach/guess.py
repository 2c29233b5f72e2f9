"""Initial guesses and warm starts for the jump OCP.

* :func:`pendulum_guess` -- the paper's guess: tf from the time constant of the pendulum
  linearised at p0, a path from p0 to pf bowed away from the lift-off surface, the rope holding
  the weight, and a push that starts the path (clipped into the friction cone).
* :func:`rollout_guess` -- a dynamically consistent guess: chosen controls integrated on the model
  (used for the "wind in first" starts that reach far lateral targets, as the paper explains).
* A warm start is a previous :class:`~clio_reach.ocp.Solution` (primal and duals) of the same NLP.

All forces in N, times in s, lengths in m.
"""

from __future__ import annotations

import math

import numpy as np

from .model import RobotParams, pendulum_time_constant_s
from .ocp import JumpSolver
from .simulate import rollout


def clip_to_cone(fun_N: float, fut_N: float, mu: float, fu_max_N: float) -> tuple[float, float]:
    """Project a push (Fun, Fut) [N] into the friction cone |Fut| <= mu Fun, |Fu| <= Fu_max."""
    fun = max(float(fun_N), 0.0)
    fut = float(np.clip(fut_N, -mu * fun, mu * fun))
    norm = math.hypot(fun, fut)
    if norm > fu_max_N:
        fun, fut = fun * fu_max_N / norm, fut * fu_max_N / norm
    return fun, fut


def pendulum_tf_s(p0, params: RobotParams, factor: float = 1.0) -> float:
    """tf guess [s]: factor * pi * sqrt(l0/g), the half period of the linearised pendulum."""
    return factor * math.pi * pendulum_time_constant_s(float(np.linalg.norm(p0)), params)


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
    push = params.mass_kg * v0 / params.tth_s
    fun, fut = clip_to_cone(float(push @ n), float(push @ t), mu, params.fu_max_N)
    l0 = np.linalg.norm(p0)
    fr_hold = -min(params.mass_kg * params.g_mps2 * abs(p0[2]) / l0, params.fr_max_N)
    fr = np.full(s.n_intervals, fr_hold)
    return solver.pack(tf, fun, fut, fr, state_at)


def rollout_guess(solver: JumpSolver, p0, normal, tangent, tf_s: float, fun_N: float,
                  fut_N: float, fr_N) -> np.ndarray:
    """Decision vector of the trajectory that the given controls produce on the model."""
    params = solver.params
    n, t = np.asarray(normal, float), np.asarray(tangent, float)
    push = fun_N * n + fut_N * t
    ts, ys, _ = rollout(np.asarray(p0, float), push, fr_N, tf_s, params,
                        solver.settings.impulse_model, t_eval_per_step=12, rtol=1e-6, atol=1e-6,
                        stop_at_wall=False)
    ts_u, keep = np.unique(ts, return_index=True)
    ys_u = ys[keep]
    v_plus = push * params.tth_s / params.mass_kg if solver.settings.impulse_model == "dirac" else 0 * push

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
    fu = min(params.mass_kg * speed / params.tth_s, params.fu_max_N)
    fun = fu / math.sqrt(1.0 + mu * mu)
    fun, fut = clip_to_cone(fun, side * mu * fun, mu, params.fu_max_N)
    N = s.n_intervals
    k_wind = max(1, int(round(wind_fraction * N)))
    fr = np.full(N, -0.5 * params.mass_kg * params.g_mps2)
    fr[:k_wind] = -params.fr_max_N
    return rollout_guess(solver, p0, n, t, tf, fun, fut, fr)
