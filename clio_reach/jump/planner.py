"""One jump, planned and proven: lift-off frame, OCP solve(s), replay and verification.

A target's verdict comes from :mod:`clio_reach.jump.pipeline` (screen, hard terminal, miss
distance, replay), which plans with two :class:`Planner` objects (fine and screening).
:class:`Planner` ties :mod:`~clio_reach.jump.ocp` (the NLP, built once), :mod:`~clio_reach.jump.guess`
(starts) and :mod:`~clio_reach.jump.simulate` (replay) together.  :meth:`Planner.plan` returns a
:class:`Plan`, whose :meth:`Plan.as_dict` is the ``solve --json`` object (SI units in every key).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import __version__
from .guess import clip_to_cone_3d, pendulum_guess, wind_in_guess
from ..physics.targets import com_point, foot_point, landing_distance
from ..physics.model import RobotParams
from .ocp import OCPSettings, Weights
from .solver import JumpSolver, Solution
from ..physics.scene import Scene, lift_off_frame, path_thresholds
from .simulate import Replay, replay_plan, verify


@dataclass(frozen=True)
class CheckSettings:
    """Verification and geometry tolerances [m].

    verify_tol_m: allowed landing error of the replay; violation_tol_m: allowed constraint
    violation on the replay; wall_clearance_m / obstacle_clearance_m: clearance the path keeps;
    landing_tol_m: a target this close to a surface (or this deep in it) is a landing on it;
    landing_radius_m: the path may enter a surface only this close to the target;
    miss_tol_m: a miss-distance phase closer than this counts as reaching the target.
    """

    verify_tol_m: float = 0.01
    violation_tol_m: float = 1e-3
    wall_clearance_m: float = 0.0
    obstacle_clearance_m: float = 0.05
    landing_tol_m: float = 0.2
    landing_radius_m: float = 0.3
    miss_tol_m: float = 1e-3


@dataclass
class Plan:
    """A planned jump and its replay.  ``status``: verified, unverified or failed (this plan's
    replay); ``verdict``: the target's status (reachable, unreachable, ..., :mod:`clio_reach.status`)
    when :func:`clio_reach.jump.pipeline.plan_target` planned it (``solve``, ``plan_jump``)."""

    status: str
    reason: str
    p0_m: np.ndarray
    target_m: np.ndarray
    mu: float
    normal: np.ndarray
    tangent: np.ndarray
    impulse_model: str
    tth_s: float
    mass_kg: float
    solution: Solution
    solve_time_s: float
    iterations: int
    solver_status: str
    tf_s: float = math.nan
    fun_N: float = math.nan
    fut_N: float = math.nan
    fub_N: float = 0.0       # the 3-D push's component along b = n x t [N]
    push_frame: str = "surface"
    fr_N: np.ndarray = field(default_factory=lambda: np.zeros((1, 0)))  # (K, n) [N], rope by rope
    t_controls_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (n + 1,) [s]: fr_N[:, k] acts on [t_k, t_k+1]
    replay: Replay | None = None
    miss_distance_m: float = math.nan
    attempts: int = 1
    warm_start: str = "cold"
    thresholds_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    path_t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))   # planned node times [s]
    path_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # planned positions [m]
    path_v_mps: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # planned velocities [m/s]
    landing_m: np.ndarray | None = None  # the planned landing point c [m]: the target, or its point of the patch
    patch_m: float = 0.0     # side of the landing patch [m] (0: a point target)
    patch: object = None     # the landing patch (clio_reach.physics.targets.Patch), None: a point target
    foot_offset_m: float = 0.0  # r_leg [m] of the robot: its foot points q have the CoM q + r_leg nu(q)
    land_foot_m: np.ndarray | None = None  # the foot point [m] of the landing land_m (itself without an offset)
    verdict: str = ""        # the target's status (clio_reach.status) when the pipeline planned it, else ""

    @property
    def verified(self) -> bool:
        return self.status == "verified"

    @property
    def land_m(self) -> np.ndarray:
        """Where the robot lands [m]: the replay's p(tf), else the planned p(tf) (NaN: no plan)."""
        if self.replay is not None:
            return self.replay.x[-1, 0:3]
        return self.path_m[-1] if len(self.path_m) else np.full(3, math.nan)

    def as_dict(self) -> dict:
        """The ``solve --json`` object.  Single-rope names hold the totals over the ropes
        (winch_*) or the first rope (fr_N); the ``*_ropes*`` keys hold every rope's."""
        r = self.replay
        nan = math.nan
        fr = np.atleast_2d(np.asarray(self.fr_N, float))
        K = fr.shape[0]
        per_rope = (lambda name: [float(c) for c in getattr(r, name)]) if r is not None \
            else (lambda name: [nan] * K)
        return {
            "status": self.status,
            "verdict": self.verdict,
            "reason": self.reason,
            "solver_status": self.solver_status,
            "tf_s": self.tf_s,
            "fun_N": self.fun_N,
            "fut_N": self.fut_N,
            "fub_N": self.fub_N,
            "push_frame": self.push_frame,
            "kf_J": r.kf_J if r else nan,
            "winch_energy_J": r.winch_energy_J if r else nan,
            "winch_motor_J": r.winch_motor_J if r else nan,
            "winch_brake_J": r.winch_brake_J if r else nan,
            "winch_effort": r.winch_effort if r else nan,
            "winch_energy_ropes_J": per_rope("winch_energy_ropes_J"),
            "winch_motor_ropes_J": per_rope("winch_motor_ropes_J"),
            "winch_brake_ropes_J": per_rope("winch_brake_ropes_J"),
            "winch_effort_ropes": per_rope("winch_effort_ropes"),
            "final_error_m": r.final_error_m if r else nan,
            "final_error_pct": (100.0 * r.final_error_m / jump_length_m(self.p0_m, self.target_m))
            if r else nan,
            "min_clearance_m": r.min_clearance_m if r else nan,
            "miss_distance_m": self.miss_distance_m,
            "iterations": self.iterations,
            "attempts": self.attempts,
            "warm_start": self.warm_start,
            "solve_time_s": self.solve_time_s,
            "p0_m": [float(c) for c in self.p0_m],
            "target_m": [float(c) for c in self.target_m],
            "landing_m": [float(c) for c in (self.target_m if self.landing_m is None else self.landing_m)],
            "land_m": [float(c) for c in self.land_m],
            "patch_m": float(self.patch_m),
            "patch": None if self.patch is None else {
                "side_m": float(self.patch.side_m), "foot_tol_m": float(self.patch.foot_tol_m),
                "standoff_m": float(self.patch.standoff_m), "surface": self.patch.surface},
            "foot_offset_m": float(self.foot_offset_m),
            "land_foot_m": [float(c) for c in (self.land_m if self.land_foot_m is None else self.land_foot_m)],
            "mu": float(self.mu),
            "normal": [float(c) for c in self.normal],
            "tangent": [float(c) for c in self.tangent],
            "impulse_model": self.impulse_model,
            "tth_s": self.tth_s,
            "mass_kg": self.mass_kg,
            "fr_N": fr[0].tolist() if K else [],
            "fr_ropes_N": fr.tolist(),
            "t_controls_s": np.asarray(self.t_controls_s, float).tolist(),
            "thresholds_m": [float(c) for c in self.thresholds_m],
            # the same Python floats as float(c) of each, made in C (~0.3 ms a plan less)
            "path_t_s": np.asarray(self.path_t_s, float).tolist(),
            "path_m": np.asarray(self.path_m, float).tolist(),
            "path_v_mps": np.asarray(self.path_v_mps, float).tolist(),
            "clio_reach_version": __version__,
        }


def hermite_path(plan: dict):
    """t [s] -> planned position [m]: the cubic Hermite interpolant of the plan's node positions
    and velocities (``path_t_s``, ``path_m``, ``path_v_mps``), or None when the plan lacks them."""
    t = np.asarray(plan.get("path_t_s", []) or [], float).reshape(-1)
    p = np.asarray(plan.get("path_m", []) or [], float)
    v = np.asarray(plan.get("path_v_mps", []) or [], float)
    if t.size < 2 or p.shape != (t.size, 3) or v.shape != p.shape or not np.all(np.isfinite(p)) \
            or not np.all(np.isfinite(v)) or np.any(np.diff(t) < 0):
        return None
    from scipy.interpolate import CubicHermiteSpline

    ut, first = np.unique(t, return_index=True)
    if ut.size < 2:
        return None
    return CubicHermiteSpline(ut, p[first], v[first], axis=0, extrapolate=True)


def dense_path_m(plan: dict, samples: int = 400) -> np.ndarray:
    """(n, 3) planned positions [m] for drawing: ``samples`` points of :func:`hermite_path`, or
    the nodes themselves for a plan without node velocities."""
    f = hermite_path(plan)
    if f is None:
        return np.asarray(plan["path_m"], float).reshape(-1, 3)
    t = np.asarray(plan["path_t_s"], float)
    return f(np.linspace(float(t.min()), float(t.max()), samples))


def jump_length_m(p0, pf) -> float:
    """The jump's length, the normalisation of its landing error: the lift-off-to-landing
    distance |pf - p0| [m], for every robot.  (The paper normalises by its one rope's length
    change |l_f - l_0|, which is at most this distance; with several ropes no rope's change is the
    jump: the first one's was 0.84 m for a 2.5 m two-rope jump.)"""
    return float(np.linalg.norm(np.asarray(pf, float) - np.asarray(p0, float)))


class Planner:
    """Plans jumps in one scene with one set of parameters and settings (NLP built once)."""

    def __init__(self, scene: Scene, params: RobotParams = RobotParams(),
                 settings: OCPSettings = OCPSettings(), weights: Weights = Weights(),
                 checks: CheckSettings = CheckSettings(), patch=None, screening: bool = False):
        """``screening``: the planner of a sweep's screening transcription (its miss-distance
        solves only: :meth:`~clio_reach.jump.solver.JumpSolver.ipopt_rare`)."""
        self.scene = scene
        self.params = params
        self.settings = settings
        self.weights = weights
        self.checks = checks
        self.patch = patch  # a landing patch (clio_reach.physics.targets.Patch), None: point targets
        self.solver = JumpSolver(scene, params, settings, weights, checks.landing_radius_m, patch, screening)
        self._frames: dict = {}  # p0 -> its lift-off frame (a sweep plans every target from one p0)
        self.clearances_m = [checks.wall_clearance_m] + [checks.obstacle_clearance_m] * len(scene.obstacles)

    def centre_of_mass(self, q) -> np.ndarray:
        """The CoM [m] of the robot whose point q is given: q itself, or with a foot offset
        r_leg (``params.foot_offset_m``) the foot point q moved by r_leg nu(q) (the authors'
        rope normal about the first anchor, :func:`clio_reach.physics.targets.com_point`)."""
        return com_point(self.params, q)

    # --- pieces --------------------------------------------------------------------------------

    def frame(self, p0):
        """The lift-off frame at p0 (:func:`~clio_reach.physics.scene.lift_off_frame`; a frozen
        value, kept per p0: ~0.6 ms a call, once per target of a sweep)."""
        key = tuple(float(v) for v in np.asarray(p0, float).ravel())
        if key not in self._frames:
            if len(self._frames) >= 64:
                self._frames.clear()
            frame = lift_off_frame(self.scene, key)
            for a in (frame.normal, frame.tangent, frame.binormal):
                a.setflags(write=False)  # shared by every plan from p0: never changed in place
            self._frames[key] = frame
        return self._frames[key]

    def thresholds(self, p0, pf) -> np.ndarray:
        """Clearance thresholds [m] of the path away from pf (relaxed near pf by the OCP)."""
        return path_thresholds(self.scene, p0, self.clearances_m)

    def cold_starts(self, p0, pf, frame, mu):
        """Named cold starts, tried in this order."""
        yield "cold", lambda: pendulum_guess(self.solver, p0, pf, frame.normal, frame.tangent, mu)
        yield "cold_tf0.6", lambda: pendulum_guess(self.solver, p0, pf, frame.normal, frame.tangent, mu, tf_factor=0.6)
        yield "wind_in", lambda: wind_in_guess(self.solver, p0, pf, frame.normal, frame.tangent, mu)
        yield "cold_tf1.5", lambda: pendulum_guess(self.solver, p0, pf, frame.normal, frame.tangent, mu, tf_factor=1.5)
        yield "wind_in_long", lambda: wind_in_guess(self.solver, p0, pf, frame.normal, frame.tangent, mu, wind_fraction=0.5, tf_factor=1.4)

    def finish(self, p0, pf, mu, frame, thr, sol: Solution, mode: str, t_total: float,
               iterations: int, attempts: int, warm: str, miss: float = math.nan) -> Plan:
        """Turn a solution into a Plan: unpack, replay, verify."""
        plan = Plan(status="failed", reason="", p0_m=np.asarray(p0, float), target_m=np.asarray(pf, float),
                    mu=mu, normal=frame.normal, tangent=frame.tangent, push_frame=self.params.push_frame,
                    impulse_model=self.settings.impulse_model, tth_s=self.params.tth_s,
                    mass_kg=self.params.mass_kg, solution=sol, solve_time_s=t_total,
                    iterations=iterations, solver_status=sol.solver_status, attempts=attempts,
                    warm_start=warm, thresholds_m=thr)
        u = self.solver.unpack(sol.w)
        ropes = self.params.ropes
        lo = np.array([[-a.fr_max_N] for a in ropes])
        hi = np.array([[-a.fr_min_N] for a in ropes]) + 0.0
        plan.tf_s, plan.fr_N = u["tf_s"], np.clip(u["fr_N"], lo, hi)
        plan.t_controls_s = u["t_controls_s"]
        # IPOPT meets the cone to its tolerance (~1e-5 N); the returned plan meets it exactly,
        # and it is this projected plan that the replay verifies
        plan.fun_N, plan.fut_N, plan.fub_N = clip_to_cone_3d(u["fun_N"], u["fut_N"], u["fub_N"], mu,
                                                             self.params.fu_max_N)
        order = np.argsort(u["t_nodes_s"], kind="stable")
        plan.path_t_s, plan.path_m = u["t_nodes_s"][order], u["x_nodes"][order, 0:3]
        plan.path_v_mps = u["x_nodes"][order, 3:6]
        plan.landing_m = self.solver.landing_point(sol.w, pf)
        plan.patch_m = self.patch.side_m if self.patch is not None else 0.0
        plan.patch, plan.foot_offset_m = self.patch, float(self.params.foot_offset_m)
        miss_here = self.solver.miss_m(sol.w, pf)
        plan.miss_distance_m = miss_here if not math.isfinite(miss) else miss
        if not sol.success:
            plan.reason = f"solver: {sol.solver_status}"
        else:
            plan.replay, plan.status, plan.reason = replay_and_verify(
                plan.as_dict(), self.scene, self.params, self.checks, self.settings, thr, self.patch)
        plan.land_foot_m = foot_point(self.params, plan.land_m)
        return plan

    # --- the entry points -----------------------------------------------------------------------

    def plan(self, p0, pf, mu: float, warm: Solution | None = None, warm_label: str = "warm",
             mode: str | None = None, try_cold: bool = True) -> Plan:
        """Plan p0 -> pf at friction coefficient mu with this planner's OCP alone (``mode``,
        default ``ocp.terminal``): the building block for studies of the OCP itself.  A target's
        verdict (what ``solve``, ``plan_jump`` and the sweep give) comes from the pipeline,
        :func:`clio_reach.jump.pipeline.plan_target`, which screens first.

        Tries the warm start (a neighbour's Solution) first when given, then the cold starts,
        and returns the first verified plan, else the best attempt.  With a foot offset, p0 and
        pf are foot points and the plan's are the CoM's (:meth:`centre_of_mass`).
        """
        mode = mode or "hard"
        p0, pf = self.centre_of_mass(p0), self.centre_of_mass(pf)
        frame = self.frame(p0)
        thr = self.thresholds(p0, pf)
        pvec = self.solver.parameters(p0, pf, mu, frame.normal, frame.tangent, thr, mode)
        t_total, iters, attempts = 0.0, 0, 0
        best = None
        starts = []
        if warm is not None:
            starts.append((warm_label, None))
        if try_cold or warm is None:
            starts.extend(self.cold_starts(p0, pf, frame, mu))
        for label, make in starts:
            attempts += 1
            t0 = time.perf_counter()
            if make is None:
                sol = self.solver.solve(pvec, mode, warm.w, warm.lam_x, warm.lam_g)
            else:
                sol = self.solver.solve(pvec, mode, make())
            t_total += time.perf_counter() - t0
            iters += max(sol.iterations, 0)
            plan = self.finish(p0, pf, mu, frame, thr, sol, mode, t_total, iters, attempts, label)
            if plan.verified:
                return plan
            if best is None or rank_plans(plan) < rank_plans(best):
                best = plan
        best.solve_time_s, best.iterations, best.attempts = t_total, iters, attempts
        return best


def replay_and_verify(plan: dict, scene: Scene, params: RobotParams, checks: CheckSettings,
                      ocp: OCPSettings, thresholds_m, patch=None):
    """(replay or None, status, reason) of a plan dict (``solve --json``'s keys, the CoM points
    the OCP planned): replayed open loop and judged by :func:`~clio_reach.jump.simulate.verify`,
    its landing against the target -- the point ``target_m``, or with a landing ``patch`` its
    patch (:func:`~clio_reach.physics.targets.landing_distance`).  The rule of the sweep and of
    ``solve``, which ``validate`` re-applies to stored plans; ``ocp``: the settings whose path
    rows the replay must keep (anchor margin, l_min, mid-jump clearance)."""
    to_target = None if patch is None else landing_distance(scene, params, patch, plan["target_m"])
    if ocp.terminal_tol_m > 0.0:  # the target is the ball |p - c| <= terminal_tol_m
        to_target = ball_distance(to_target or landing_distance(scene, params, None, plan["target_m"]),
                                  ocp.terminal_tol_m)
    try:
        rep = replay_plan(plan, scene, params, thresholds_m, landing_radius_m=checks.landing_radius_m,
                          target_distance=to_target)
    except (RuntimeError, ValueError, FloatingPointError) as exc:
        return None, "unverified", f"replay failed: {exc}"
    ok, why = verify(rep, checks.verify_tol_m, checks.violation_tol_m, ocp.mid_jump_clearance_m,
                     ocp.anchor_margin_m, ocp.l_min_m)
    return rep, ("verified" if ok else "unverified"), why


def ball_distance(distance, radius_m: float):
    """p -> the distance [m] of p from the ball of radius ``radius_m`` [m] about a target set
    whose distance is ``distance`` (p -> [m]): 0 inside it."""
    return lambda p: max(float(distance(p)) - radius_m, 0.0)


def rank_plans(plan: Plan) -> tuple:
    """Sort key of plans, best first: verified, unverified, failed; then the smaller miss."""
    order = {"verified": 0, "unverified": 1, "failed": 2}
    return (order[plan.status], plan.miss_distance_m if math.isfinite(plan.miss_distance_m) else math.inf)
