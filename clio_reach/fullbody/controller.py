"""The paper's jump state machine on the 9-DoF model, and the open-loop run of a plan.

Phases (time ``t`` [s] of the plan: the thrust starts at t = 0):

1. *leg orientation*, ``-T_or <= t < 0``: the rope is braked at its initial length l0 (PD on
   the rope joint plus its bias force); PD control plus the bias torques h_leg holds the leg at
   its set-points: hip pitch -pi/2 (the leg in the base's X-Y plane) and hip roll
   ``atan2(F.t, F.n)`` about the rope axis (``atan2(Fut, Fun)`` for the paper's push), the foot
   touching the lift-off surface.  The robot
   leans on its foot: the weight's component across the rope, ``F_static``, is fed forward
   through ``-J_leg^T F_static`` so that it rests at p0.  By default the robot starts at the
   set-points; with ``sweep_leg`` it starts from the paper's q0 (hip roll 0) and the PD sweeps
   the leg, the foot sliding on the surface.  With ``alignment="com"`` (the paper's remedy,
   "thrusting force oriented in the direction of the centre of mass") hip pitch and roll put
   the leg axis -- which passes through the centre of mass -- along the push F_c at p0.
2. *thrust*, ``0 <= t < T_push``: PD off, ``tau_leg = h_leg - J_leg^T F_c(t)`` with
   ``F_c(t) = s(t) F(CoM(t))`` the planned push as the simplified model applies it
   (:class:`Thrust`, :mod:`clio_reach.physics.leg`): its components (Fun, Fut, Fub) along the
   fixed lift-off frame (n, t, n x t) or along the rope frame at the current centre of mass,
   the leg's pulse s(t) (``T_push`` = Tth; 0.05 tf for "gaussian_fraction").  Constant over Tth
   for a 'dirac' plan (impulse F_c Tth, as in the paper's Gazebo run).  The rope is already
   driven with the planned Fr(t).
3. *flight*, ``T_push <= t <= tf``: the rope joint is driven with the planned piecewise-constant
   Fr(t); PD brings the leg back to its oriented pose (the knee extended during the thrust);
   the virtual dampers (and springs) of the model keep the passive base joints still.  By
   default contacts are switched off once the foot has left the surface (the landing is out of
   scope, as in the paper); the first time the robot's geometry reaches a surface is measured.

The robot's centre of mass is placed at p0 in the oriented configuration, with the foot on the
lift-off surface, or on a foothold (see :mod:`.mjcf`) when p0 is closer to the surface than the
shortest leg.  Steps: ``FullBodyParams.timestep_s`` rounded so that T_push is a whole number
of steps; the last step is shortened so that the run ends at tf exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..errors import InputError
from ..physics.leg import impulse_time_s, pulse_profile, push_world, thrust_end_s
from ..physics.scene import Scene, lift_off_frame
from .mjcf import (FOOT_BIT, HANGING_BODIES, JOINTS, LEG_JOINTS, Foothold, FullBodyParams,
                   load_model)

ALIGNMENTS = ("paper", "com")
THRUST_PROFILES = ("constant", "gaussian")
ROBOT_GEOMS = ("base", "thigh", "shank", "foot")

PHASE_ORIENT, PHASE_THRUST, PHASE_FLIGHT = 0, 1, 2


@dataclass(frozen=True)
class ControllerSettings:
    """alignment: "paper" (hip pitch -pi/2, hip roll atan2(Fut, Fun)) or "com" (leg axis along
    F_c); orient_time_s: duration of the leg orientation [s]; thrust_profile: None (the plan's
    pulse: dirac -> "constant" over Tth), "constant" or "gaussian" (over Tth, the plan's impulse);
    flight_contacts: keep contacts (foot, base, leg against wall and pillars) in flight;
    knee_preload_m: the knee set-point goes this far past first contact [m];
    sweep_leg: start the orientation from the paper's q0 (hip pitch -pi/2, hip roll 0, the foot
    on the surface) and sweep the leg to its set-points under PD in the first 40 % of
    ``orient_time_s``, the foot sliding on the surface; otherwise start at the set-points with
    the foot on the surface and let the PD settle (the robot leans on its foot);
    record_every: keep every k-th sample of the trajectory."""

    alignment: str = "paper"
    orient_time_s: float = 0.6
    thrust_profile: str | None = None
    flight_contacts: bool = False
    knee_preload_m: float = 5e-4
    sweep_leg: bool = False
    record_every: int = 4

    def check(self) -> None:
        if self.alignment not in ALIGNMENTS:
            raise InputError("alignment", self.alignment, " or ".join(ALIGNMENTS))
        if self.thrust_profile is not None and self.thrust_profile not in THRUST_PROFILES:
            raise InputError("thrust_profile", self.thrust_profile, " or ".join(THRUST_PROFILES))
        if not (math.isfinite(self.orient_time_s) and self.orient_time_s >= 0):
            raise InputError("orient_time_s", self.orient_time_s, "a number >= 0 [s]")
        if int(self.record_every) < 1:
            raise InputError("record_every", self.record_every, "an integer >= 1")


# --- plans ---------------------------------------------------------------------------------------

# the plan check is shared with `plot jump` (clio_reach.jump.plan_check): the same keys, types and bounds
from ..jump.plan_check import PLAN_KEYS, check_plan, plan_controls_s  # noqa: E402,F401


def fr_at(plan: dict, t_s: float) -> float:
    """Planned winch force Fr(t) [N]: piecewise constant on the plan's control intervals
    (:func:`clio_reach.jump.simulate.plan_controls_s`: its ``t_controls_s``, else N equal
    intervals of [0, tf]); Fr_0 before t = 0, the last one after tf."""
    fr = plan["fr_N"]
    k = int(np.searchsorted(plan_controls_s(plan), t_s, side="right")) - 1
    return float(fr[min(max(k, 0), len(fr) - 1)])


ANCHOR_M = (0.0, 0.0, 0.0)   # the 9-DoF model's anchor (:mod:`.mjcf`): the rope frame turns about it


@dataclass(frozen=True)
class Thrust:
    """The planned push as the leg delivers it: ``F(t, p) = profile(t) F(p)`` [N] on
    [0, ``duration_s``] (t since the thrust started [s], p the centre of mass [m]).

    ``F(p)`` is :func:`clio_reach.physics.leg.push_world` of the plan's (Fun, Fut, Fub) [N] in
    its frame (the fixed lift-off frame, or the rope frame at p, turning with the rope about
    :data:`ANCHOR_M`), the simplified model's push; ``profile`` the leg's pulse
    (:func:`clio_reach.physics.leg.pulse_profile`; a dirac plan pushes with a constant force over
    Tth, its impulse F Tth, as in the paper's Gazebo run) or, overridden by
    ``ControllerSettings.thrust_profile``, a constant or gaussian pulse over Tth scaled to the
    plan's impulse (:func:`clio_reach.physics.leg.impulse_time_s`)."""

    comps_N: tuple          # (Fun, Fut, Fub) [N]
    frame: str              # "surface" or "rope"
    normal: tuple           # the lift-off frame's n [-]
    tangent: tuple          # ... and t [-]
    shape: str              # the leg's pulse the profile follows: "box", "gaussian", "gaussian_fraction"
    scale: float            # profile factor [-] (1 unless an override rescales the impulse)
    duration_s: float       # the push's length [s]
    impulse_time_s: float   # the plan's impulse is F T with this T [s]
    tth_s: float
    tf_s: float

    @property
    def profile_name(self) -> str:
        """"constant" (box), "gaussian" or "gaussian_fraction"."""
        return "constant" if self.shape == "box" else self.shape

    def force_N(self, p_m) -> np.ndarray:
        """F(p) [N] at unit profile, world frame."""
        return np.asarray(push_world(self.comps_N, p_m, self.frame, self.normal, self.tangent, ANCHOR_M), float)

    def profile(self, t_s: float) -> float:
        """The pulse's factor [-] at t [s] since the thrust started (0 outside the push)."""
        return self.scale * float(pulse_profile(self.shape, t_s, self.tth_s, self.tf_s))


def plan_thrust(plan: dict, settings: ControllerSettings | None = None) -> Thrust:
    """The :class:`Thrust` of a checked plan (``thrust_profile`` of ``settings``: None, the plan's
    own pulse; "constant" or "gaussian" over Tth, the plan's impulse)."""
    pulse = plan["impulse_model"]
    tth, tf = float(plan["tth_s"]), float(plan["tf_s"])
    override = None if settings is None else settings.thrust_profile
    t_imp = float(impulse_time_s(pulse, tth, tf))
    if override is None:
        shape = "box" if pulse == "dirac" else pulse
        scale, duration = 1.0, (tth if pulse == "dirac" else float(thrust_end_s(pulse, tth, tf)))
    else:
        shape = "box" if override == "constant" else "gaussian"
        scale, duration = t_imp / tth, tth
    comps = (float(plan["fun_N"]), float(plan["fut_N"]), float(plan.get("fub_N", 0.0) or 0.0))
    return Thrust(comps_N=comps, frame=plan.get("push_frame") or "surface",
                  normal=tuple(float(c) for c in plan["normal"]), tangent=tuple(float(c) for c in plan["tangent"]),
                  shape=shape, scale=scale, duration_s=duration, impulse_time_s=t_imp, tth_s=tth, tf_s=tf)


# --- kinematics of the placement -----------------------------------------------------------------


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rope_angles(b):
    """(anchor_pitch, anchor_roll) [rad] putting the rope end at direction b/|b|."""
    u = _unit(b)
    beta = math.asin(max(-1.0, min(1.0, u[1])))
    alpha = math.atan2(-u[0], -u[2])
    return alpha, beta


def leg_direction_in_base(pitch, roll):
    """Unit vector hip -> foot in the base frame."""
    return _rot_y(pitch) @ _rot_x(roll) @ np.array([0.0, 0.0, -1.0])


@dataclass
class Placement:
    """Initial configuration: qpos at the start of the orientation and the leg set-points."""

    q_start: np.ndarray          # (9,) at t = -T_or
    q_oriented: np.ndarray       # (9,) the oriented configuration (CoM at p0) at t = 0
    rope_length_m: float         # l0 [m] (braked during the orientation)
    hip_pitch_rad: float
    hip_roll_rad: float
    leg_m: float                 # hip-foot distance at the start of the thrust [m]
    hip_pos_m: np.ndarray        # hip in the base body's frame (rope attachment at the origin) [m]
    surface_index: int
    surface_name: str
    foothold: Foothold | None
    contact_normal: np.ndarray   # normal of the surface the foot pushes on
    sweep_knee: tuple | None     # (s grid, knee positions at contact) of the sweep, or None
    leg_push_angle_deg: float    # angle between the leg axis and F_c [deg]
    foot_m: np.ndarray           # foot centre at t = 0 [m]


def hanging_com(model, data, ids, masses):
    """Centre of mass [m] of the bodies ``ids`` (xipos weighted by ``masses``)."""
    return (masses[:, None] * data.xipos[ids]).sum(axis=0) / masses.sum()


class _LegMass:
    """Where the leg's mass puts the hip: the masses of the leg lie on its axis, so for a leg of
    length L [m] along f (hip -> foot) the hip is ``p0 - kappa(L) f`` and the foot
    ``p0 + (L - kappa(L)) f``, ``kappa(L) = (m_thigh lt/2 + m_shank (L - ls/2)) / M`` [m] (M
    the mass hanging below the attachment, or the base and leg without the rope end for the
    "com" attachment, where the rope end sits at p0)."""

    def __init__(self, fb: FullBodyParams):
        m_body = fb.base_mass_kg + fb.leg_mass_kg
        self.fb = fb
        self.mass_kg = m_body if fb.rope_attachment == "com" else m_body + 0.5 * fb.rope_mass_kg

    def kappa(self, leg_m: float) -> float:
        fb = self.fb
        return (fb.thigh_mass_kg * 0.5 * fb.thigh_length_m
                + fb.shank_mass_kg * (leg_m - 0.5 * fb.shank_length_m)) / self.mass_kg


def _lift_off_surface(plan: dict, scene: Scene):
    """(index, name, normal n, signed distance d(p) [m]) of the surface the plan lifts off
    (InputError when the plan's normal is not that surface's: another scene)."""
    p0 = plan["p0_m"]
    frame = lift_off_frame(scene, p0)
    if float(np.dot(frame.normal, plan["normal"])) < 1.0 - 1e-6:
        raise InputError("scene", [s["kind"] for s in scene.describe()],
                         "the scene the plan was made in (the plan's lift-off normal "
                         f"{[round(float(c), 4) for c in plan['normal']]} is not the normal of the nearest "
                         f"surface '{frame.surface_name}' at p0, {[round(float(c), 4) for c in frame.normal]})")
    surf = scene.surfaces[frame.surface_index]

    def sd(p):
        return float(surf.signed_distance(np.asarray(p, float)))

    return frame.surface_index, frame.surface_name, np.asarray(plan["normal"], float), sd


def _base_frame(b, n):
    """(anchor pitch, anchor roll, base yaw [rad], base rotation) with the rope end at b [m] and
    the base's X axis against the surface normal n, across the rope."""
    alpha, beta = rope_angles(b)
    Rr = _rot_y(alpha) @ _rot_x(beta)
    zb = Rr[:, 2]
    xb = -(n - np.dot(n, zb) * zb)
    xb = _unit(xb) if np.linalg.norm(xb) > 1e-9 else Rr[:, 0]
    psi = math.atan2(float(np.dot(xb, Rr[:, 1])), float(np.dot(xb, Rr[:, 0])))
    return alpha, beta, psi, Rr @ _rot_z(psi)


def _leg_angles(Rb, F, plan: dict, alignment: str):
    """(hip pitch, hip roll) [rad] of the set-points for the push F [N] at p0: "paper" -- the
    leg in the base's X-Y plane, rolled to the push's direction in the lift-off plane (n, t),
    ``atan2(F.t, F.n)`` (``atan2(Fut, Fun)`` for the paper's 2-D surface-frame push); "com" --
    the leg axis along F."""
    fnorm = float(np.linalg.norm(F))
    if fnorm < 1e-12:
        return -0.5 * math.pi, 0.0
    if alignment == "paper":
        return -0.5 * math.pi, math.atan2(float(np.dot(F, plan["tangent"])), float(np.dot(F, plan["normal"])))
    d = Rb.T @ (F / fnorm)
    sr = -d[1]
    cr = math.sqrt(max(0.0, 1.0 - sr * sr))
    return math.atan2(d[0], d[2]), math.atan2(sr, cr)


def _leg_on_surface(p0, f, n, sd, legm: _LegMass, surf_name: str):
    """(leg length [m], foothold or None): the leg along f that puts the foot on the surface
    (its distance ``sd``), or a foothold at the nominal leg length when p0 is too close."""
    fb = legm.fb

    def gap(L):
        return sd(p0 + (L - legm.kappa(L)) * f) - fb.foot_radius_m

    lo, hi = fb.leg_min_m + 0.002, fb.leg_max_m - 0.03
    if gap(lo) < 0.0:
        leg = fb.leg_length_m          # too close for the leg: push on a foothold
        return leg, Foothold(tuple(p0 + (leg - legm.kappa(leg)) * f - fb.foot_radius_m * n), tuple(n))
    if gap(hi) > 0.0:
        raise InputError("plan.p0_m", [float(c) for c in p0],
                         f"a lift-off point the leg reaches (the leg spans {lo:.3g}..{hi:.3g} m; "
                         f"p0 is {sd(p0):.3g} m from '{surf_name}')")
    return brentq(gap, lo, hi, xtol=1e-13), None


def _sweep_knee(hip, Rb, pitch, roll, leg, foothold, n, sd, fb: FullBodyParams):
    """(s grid, knee positions [m]) keeping the foot on the surface (or the foothold's plane)
    while the leg sweeps from the paper's q0 (hip pitch -pi/2, hip roll 0) to its set-points."""
    grid = np.linspace(0.0, 1.0, 41)
    lengths = []
    lo, hi = fb.leg_min_m + 0.002, fb.leg_max_m - 0.03
    for s_ in grid:
        fs = Rb @ leg_direction_in_base(-0.5 * math.pi + s_ * (pitch + 0.5 * math.pi), s_ * roll)

        def gap_s(L):
            return sd(hip + L * fs) - fb.foot_radius_m

        if foothold is not None:
            # the foothold's plane through the foot point, normal n
            c = np.asarray(foothold.point_m)
            den = float(np.dot(fs, -n))
            L = (float(np.dot(hip - c, n)) - fb.foot_radius_m) / den if den > 1e-6 else leg
        elif gap_s(lo) < 0.0 or gap_s(hi) > 0.0:
            L = leg
        else:
            L = brentq(gap_s, lo, hi, xtol=1e-12)
        lengths.append(min(max(L, fb.leg_min_m + 1e-3), fb.leg_max_m - 0.03))
    return grid, np.array(lengths) - fb.leg_length_m


def place_robot(plan: dict, scene: Scene, fb: FullBodyParams, settings: ControllerSettings,
                free_start: bool = False) -> Placement:
    """Solve the initial configuration: centre of mass at p0, foot on the lift-off surface (or on a
    foothold), leg along the set-points (:class:`_LegMass` puts the hip and the foot)."""
    p0 = plan["p0_m"]
    F = plan_thrust(plan).force_N(p0)
    legm = _LegMass(fb)
    if free_start:
        surf_i, surf_name, n, sd = -1, "", np.array([1.0, 0.0, 0.0]), None
    else:
        surf_i, surf_name, n, sd = _lift_off_surface(plan, scene)
    b = p0.copy()
    for _ in range(50):   # the rope end (at the hip for the "hip" attachment) and the leg, to a fixed point
        alpha, beta, psi, Rb = _base_frame(b, n)
        pitch, roll = _leg_angles(Rb, F, plan, settings.alignment)
        fb_dir = leg_direction_in_base(pitch, roll)
        f = Rb @ fb_dir
        if free_start:
            leg, foothold = fb.leg_min_m + 0.01, None
        else:
            leg, foothold = _leg_on_surface(p0, f, n, sd, legm, surf_name)
        hip = p0 - legm.kappa(leg) * f
        b_new = p0.copy() if fb.rope_attachment == "com" else hip
        if np.linalg.norm(b_new - b) < 1e-13:
            break
        b = b_new
    hip_b = -legm.kappa(leg) * fb_dir if fb.rope_attachment == "com" else np.zeros(3)
    q = np.zeros(len(JOINTS))
    j = {name: i for i, name in enumerate(JOINTS)}
    q[j["anchor_pitch"]], q[j["anchor_roll"]] = alpha, beta
    q[j["rope"]] = float(np.linalg.norm(b))
    q[j["base_yaw"]] = psi
    q[j["hip_pitch"]], q[j["hip_roll"]] = pitch, roll
    q[j["knee"]] = leg - fb.leg_length_m
    q_start = q.copy()
    sweep_knee = None
    if settings.sweep_leg and not free_start:
        # the paper's q0: hip pitch -pi/2, hip roll 0, the foot on the surface; the sweep keeps
        # it there (it slides).  The start is not the oriented pose: the hip moves, so the centre
        # of mass differs by the leg's mass moment; the run reports the offset at t = 0
        q_start[j["hip_pitch"]], q_start[j["hip_roll"]] = -0.5 * math.pi, 0.0
        sweep_knee = _sweep_knee(hip, Rb, pitch, roll, leg, foothold, n, sd, fb)
        q_start[j["knee"]] = sweep_knee[1][0]
    fnorm = float(np.linalg.norm(F))
    ang = math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(-f, F / fnorm)))))) if fnorm > 0 else 0.0
    return Placement(q_start=q_start, q_oriented=q, rope_length_m=float(q[j["rope"]]),
                     hip_pitch_rad=pitch, hip_roll_rad=roll, leg_m=leg, hip_pos_m=hip_b,
                     surface_index=surf_i, surface_name=surf_name, foothold=foothold,
                     contact_normal=n, sweep_knee=sweep_knee, leg_push_angle_deg=ang,
                     foot_m=p0 + (leg - legm.kappa(leg)) * f)


def _smooth(s):
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


# --- the run --------------------------------------------------------------------------------------


@dataclass
class FullBodyRun:
    """Samples of a full-body run (t in plan time [s]) and the figures of the thrust."""

    t_s: np.ndarray
    com_m: np.ndarray            # (n, 3) centre of mass of the hanging robot [m]
    phase: np.ndarray            # (n,) 0 orientation, 1 thrust, 2 flight
    q: np.ndarray                # (n, 9)
    placement: Placement
    impulse_Ns: np.ndarray       # contact impulse on the foot during orientation end .. lift-off [N s]
    planned_impulse_Ns: np.ndarray
    liftoff_s: float             # first time after Tth without foot contact [s]
    max_slip_mps: float          # largest tangential foot speed while in contact during the thrust
    start_offset_m: float        # |CoM(0) - p0| [m]
    start_speed_mps: float       # |v_CoM(0)| [m/s]
    body_contact_s: float | None  # first time in flight the robot geometry reaches a surface
    body_contact_geom: str = ""
    max_base_rate_radps: float = 0.0  # largest base angular speed in flight [rad/s]
    params: FullBodyParams = field(default_factory=FullBodyParams)
    thrust: Thrust | None = None      # the push the leg delivered


@dataclass(frozen=True)
class _Steps:
    """The run's time steps: dt [s] divides the push (``n_th`` steps), the orientation takes
    ``n_or`` steps (step ``n_or`` is t = 0, the thrust's start), the last step is shortened to
    ``dt_last_s`` so that the run ends at tf exactly; ``n_steps`` in all."""

    dt_s: float
    n_th: int
    n_or: int
    n_steps: int
    dt_last_s: float

    @classmethod
    def of(cls, thrust: Thrust, fb: FullBodyParams, settings: ControllerSettings, free_start: bool):
        push_s, tf = thrust.duration_s, thrust.tf_s
        n_th = max(1, int(math.ceil(push_s / fb.timestep_s - 1e-9)))
        dt = push_s / n_th
        if free_start:
            n_th = 0
        n_or = 0 if free_start else max(int(round(float(settings.orient_time_s) / dt)), 0)
        n_full = int(math.floor(tf / dt + 1e-9))
        dt_last = tf - n_full * dt
        if dt_last > 1e-9 * dt:
            return cls(dt, n_th, n_or, n_or + n_full + 1, dt_last)
        return cls(dt, n_th, n_or, n_or + n_full, dt)

    def phase(self, step: int) -> int:
        if step < self.n_or:
            return PHASE_ORIENT
        return PHASE_THRUST if step < self.n_or + self.n_th else PHASE_FLIGHT


class _Sim:
    """One run of a plan on the compiled model: its indices, the leg's control per phase and the
    contact bookkeeping (:func:`run_plan` steps it)."""

    def __init__(self, plan, scene, fb, mu, settings, free_start):
        import mujoco

        self.mj = mujoco
        self.plan, self.fb, self.settings, self.free_start = plan, fb, settings, free_start
        self.pl = pl = place_robot(plan, scene, fb, settings, free_start=free_start)
        self.model = model = load_model(fb, mu, scene, pl.foothold, pl.hip_pos_m)
        self.data = mujoco.MjData(model)
        self.jq = {j: int(model.jnt_qposadr[model.joint(j).id]) for j in JOINTS}
        self.jv = {j: int(model.jnt_dofadr[model.joint(j).id]) for j in JOINTS}
        self.leg_v = np.array([self.jv[j] for j in LEG_JOINTS])
        self.leg_q = np.array([self.jq[j] for j in LEG_JOINTS])
        act = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a): a for a in range(model.nu)}
        self.a_rope, self.a_leg = act["rope"], np.array([act[j] for j in LEG_JOINTS])
        self.ids = np.array([model.body(b).id for b in HANGING_BODIES])
        self.masses = model.body_mass[self.ids].copy()
        self.shank, self.foot_geom = model.body("shank").id, model.geom("foot").id
        self.foot_site, self.base_body = model.site("foot").id, model.body("base").id
        self.env_geoms = [model.geom("wall").id] + [model.geom(o.name).id for o in scene.obstacles]
        self.foothold_geom = model.geom("foothold").id if pl.foothold is not None else -1
        self.robot_geoms = [model.geom(g).id for g in ROBOT_GEOMS]
        self.kp = np.array([fb.hip_kp, fb.hip_kp, fb.knee_kp])
        self.kd = np.array([fb.hip_kd, fb.hip_kd, fb.knee_kd])
        self.thrust = plan_thrust(plan, settings)
        self.steps = _Steps.of(self.thrust, fb, settings, free_start)
        # while the rope is braked the surface carries the weight's component across the rope:
        # feed it forward so that the robot rests at p0 with the PD errors at zero
        r_hat = _unit(plan["p0_m"])
        w = model.opt.gravity * fb.total_mass_kg
        self.F_static = -(w - np.dot(w, r_hat) * r_hat)
        self.jacp = np.zeros((3, model.nv))
        self.f6 = np.zeros(6)
        self.impulse = np.zeros(3)
        self.max_slip, self.liftoff, self.max_rate = 0.0, math.nan, 0.0
        self.contacts_live = not free_start
        self.body_contact, self.body_geom = None, ""
        self.clear = {g: False for g in self.robot_geoms}

    def start(self):
        """Contacts before lift-off, the placement checked on the compiled model, the state at
        the orientation's start."""
        mujoco, model, data, pl = self.mj, self.model, self.data, self.pl
        if self.free_start or pl.foothold is not None:  # the foot against the foothold only
            for g in self.env_geoms:
                model.geom_conaffinity[g] = 0
        model.opt.timestep = self.steps.dt_s
        data.qpos[:] = pl.q_oriented
        mujoco.mj_kinematics(model, data)
        if np.linalg.norm(self.com() - self.plan["p0_m"]) > 1e-7 or \
                np.linalg.norm(data.site_xpos[self.foot_site] - pl.foot_m) > 1e-7:
            raise RuntimeError("full-body placement does not match the compiled model")
        for name in ("base_yaw", "base_pitch", "base_roll"):
            model.qpos_spring[self.jq[name]] = pl.q_oriented[self.jq[name]]
        data.qpos[:] = pl.q_start if self.steps.n_or > 0 else pl.q_oriented
        data.qvel[:] = 0.0
        data.time = -self.steps.n_or * self.steps.dt_s
        mujoco.mj_forward(model, data)
        self.q_sp = pl.q_oriented[self.leg_q].copy()
        self.q_from = data.qpos[self.leg_q].copy()

    def com(self) -> np.ndarray:
        return hanging_com(self.model, self.data, self.ids, self.masses)

    def _foot_jacobian(self):
        point = self.data.site_xpos[self.foot_site] - self.fb.foot_radius_m * self.pl.contact_normal
        self.mj.mj_jac(self.model, self.data, self.jacp, None, point, self.shank)
        return self.jacp[:, self.leg_v]

    def control(self, step: int, t: float, phase: int, com) -> None:
        """The leg torques and the rope force of this step (module docstring, phases 1-3)."""
        data, st, settings = self.data, self.steps, self.settings
        h_leg = data.qfrc_bias[self.leg_v]
        q_leg, v_leg = data.qpos[self.leg_q], data.qvel[self.leg_v]
        if phase == PHASE_ORIENT:
            sp = self.q_sp.copy()
            if settings.sweep_leg:   # sweep in the first 40 % with the foot sliding on the surface
                sw = _smooth(step / (0.4 * st.n_or))
                sp = self.q_from + (self.q_sp - self.q_from) * sw
                sp[2] = float(np.interp(sw, *self.pl.sweep_knee))
            sp[2] += settings.knee_preload_m
            tau = h_leg + self.kp * (sp - q_leg) - self.kd * v_leg - self._foot_jacobian().T @ self.F_static
            l, ld = data.qpos[self.jq["rope"]], data.qvel[self.jv["rope"]]
            fr = data.qfrc_bias[self.jv["rope"]] + self.fb.brake_kp * (self.pl.rope_length_m - l) - self.fb.brake_kd * ld
        elif phase == PHASE_THRUST:
            tau_th = (step - st.n_or + 0.5) * st.dt_s      # time since the thrust started, mid-step
            fc = self.thrust.profile(tau_th) * self.thrust.force_N(com)
            tau = h_leg - self._foot_jacobian().T @ fc
            fr = fr_at(self.plan, t)
        else:
            # back to the oriented pose (the knee retracts: the centre of mass returns to the
            # rope attachment)
            tau = h_leg + self.kp * (self.q_sp - q_leg) - self.kd * v_leg
            fr = fr_at(self.plan, t)
        data.ctrl[self.a_rope] = fr
        data.ctrl[self.a_leg] = tau

    def foot_contacts(self, step: int, t: float, phase: int) -> None:
        """The contact impulse on the foot, its slip in the thrust, and lift-off (the step just
        taken); at lift-off the contacts switch to the flight's."""
        mujoco, model, data = self.mj, self.model, self.data
        in_contact = False
        for i in range(data.ncon):
            c = data.contact[i]
            if c.geom1 != self.foot_geom and c.geom2 != self.foot_geom:
                continue
            in_contact = True
            if (phase != PHASE_FLIGHT or math.isnan(self.liftoff)) and step >= self.steps.n_or:
                mujoco.mj_contactForce(model, data, i, self.f6)
                fw = c.frame.reshape(3, 3).T @ self.f6[0:3]
                self.impulse += (-fw if c.geom1 == self.foot_geom else fw) * model.opt.timestep
        if phase == PHASE_THRUST and in_contact:
            vel = np.zeros(6)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, self.foot_site, vel, 0)
            n_c = self.pl.contact_normal
            vt = vel[3:6] - np.dot(vel[3:6], n_c) * n_c
            self.max_slip = max(self.max_slip, float(np.linalg.norm(vt)))
        if phase == PHASE_FLIGHT and math.isnan(self.liftoff) and \
                (not in_contact or t > self.thrust.duration_s + 0.2):
            self.liftoff = t
            flight = bool(self.settings.flight_contacts)
            self.contacts_live = flight
            if self.foothold_geom >= 0:
                model.geom_conaffinity[self.foothold_geom] = 0
            for g in self.env_geoms:
                model.geom_conaffinity[g] = FOOT_BIT if flight else 0
            # with flight contacts, a robot geom collides once it is clear of every surface
            # (the foot may be inside the pillar behind a foothold, the base on its flank)
            for g in self.robot_geoms:
                model.geom_contype[g] = 0

    def body_contacts(self, step: int, t: float) -> None:
        """In flight: the base's angular speed and the first time a robot geom that was clear of
        every surface reaches one again."""
        model, data = self.model, self.data
        self.max_rate = max(self.max_rate, float(np.linalg.norm(data.cvel[self.base_body][0:3])))
        if step % 20 or (self.body_contact is not None and all(self.clear.values())):
            return
        for g in self.robot_geoms:
            dmin = min(self.mj.mj_geomDistance(model, data, g, e, 0.5, None) for e in self.env_geoms)
            if dmin > 0.0:
                if not self.clear[g] and self.settings.flight_contacts:
                    model.geom_contype[g] = FOOT_BIT
                self.clear[g] = True
            elif self.clear[g] and self.body_contact is None:
                self.body_contact = float(t)
                self.body_geom = model.geom(g).name


def run_plan(plan: dict, scene: Scene, fb: FullBodyParams | None = None, mu: float | None = None,
             settings: ControllerSettings = ControllerSettings(), free_start: bool = False) -> FullBodyRun:
    """Run a plan open loop on the full-body model; ``free_start``: no leg orientation and no
    thrust, the robot starts at rest at p0 with contacts off (drop tests)."""
    settings.check()
    plan = check_plan(plan)
    fb = (fb or FullBodyParams()).with_total_mass(plan["mass_kg"])
    mu = float(plan.get("mu", 0.7) if mu is None else mu)
    if not (math.isfinite(mu) and mu >= 0):
        raise InputError("mu", mu, "a finite friction coefficient >= 0")
    sim = _Sim(plan, scene, fb, mu, settings, free_start)
    sim.start()
    mujoco, model, data, st = sim.mj, sim.model, sim.data, sim.steps
    tf = plan["tf_s"]
    rec_t, rec_com, rec_ph, rec_q = [], [], [], []
    every = int(settings.record_every)
    com0 = v0 = prev_com = None
    for step in range(st.n_steps + 1):
        if step == st.n_steps - 1:
            model.opt.timestep = st.dt_last_s
        mujoco.mj_step1(model, data)
        t = (step - st.n_or) * st.dt_s if step < st.n_steps else tf
        com = sim.com()
        phase = st.phase(step)
        if step == st.n_or:
            com0 = com.copy()
            v0 = (com - prev_com) / st.dt_s if prev_com is not None else np.zeros(3)
        prev_com = com
        if step % every == 0 or step == st.n_steps:
            rec_t.append(t)
            rec_com.append(com)
            rec_ph.append(phase)
            rec_q.append(data.qpos.copy())
        if step == st.n_steps:
            break
        sim.control(step, t, phase, com)
        mujoco.mj_step2(model, data)
        if sim.contacts_live:
            sim.foot_contacts(step, t, phase)
        if not math.isnan(sim.liftoff) or free_start:
            sim.body_contacts(step, t)
    com_arr = np.array(rec_com)
    if com0 is None:
        com0, v0 = com_arr[-1], np.zeros(3)
    planned = np.zeros(3) if free_start else sim.thrust.force_N(plan["p0_m"]) * sim.thrust.impulse_time_s
    return FullBodyRun(
        t_s=np.array(rec_t), com_m=com_arr, phase=np.array(rec_ph), q=np.array(rec_q), placement=sim.pl,
        impulse_Ns=sim.impulse, planned_impulse_Ns=planned, liftoff_s=sim.liftoff, max_slip_mps=sim.max_slip,
        start_offset_m=float(np.linalg.norm(com0 - plan["p0_m"])), start_speed_mps=float(np.linalg.norm(v0)),
        body_contact_s=sim.body_contact, body_contact_geom=sim.body_geom, max_base_rate_radps=sim.max_rate,
        params=fb, thrust=sim.thrust)
