"""The paper's jump state machine on the 9-DoF model, and the open-loop run of a plan.

Phases (time ``t`` [s] of the plan: the thrust starts at t = 0):

1. *leg orientation*, ``-T_or <= t < 0``: the rope is braked at its initial length l0 (PD on
   the rope joint plus its bias force); PD control plus the bias torques h_leg holds the leg at
   its set-points: hip pitch -pi/2 (the leg in the base's X-Y plane) and hip roll
   ``atan2(Fut, Fun)`` about the rope axis, the foot touching the lift-off surface.  The robot
   leans on its foot: the weight's component across the rope, ``F_static``, is fed forward
   through ``-J_leg^T F_static`` so that it rests at p0.  By default the robot starts at the
   set-points; with ``sweep_leg`` it starts from the paper's q0 (hip roll 0) and the PD sweeps
   the leg, the foot sliding on the surface.  With ``alignment="com"`` (the paper's remedy,
   "thrusting force oriented in the direction of the centre of mass") hip pitch and roll put
   the leg axis -- which passes through the centre of mass -- along the push F_c.
2. *thrust*, ``0 <= t < Tth``: PD off, ``tau_leg = h_leg - J_leg^T F_c`` with
   ``F_c = R_lo (Fun, Fut, 0)`` the planned push in the lift-off frame (n, t, n x t): nothing
   along the frame's third axis, the one next to the rope.  Constant over Tth for a 'dirac'
   plan (impulse F_c Tth, as in the paper's Gazebo run), the plan's gaussian pulse for a
   'gaussian' plan.  The rope is already driven with the planned Fr(t).
3. *flight*, ``Tth <= t <= tf``: the rope joint is driven with the planned piecewise-constant
   Fr(t); PD brings the leg back to its oriented pose (the knee extended during the thrust);
   the virtual dampers (and springs) of the model keep the passive base joints still.  By
   default contacts are switched off once the foot has left the surface (the landing is out of
   scope, as in the paper); the first time the robot's geometry reaches a surface is measured.

The robot's centre of mass is placed at p0 in the oriented configuration, with the foot on the
lift-off surface, or on a foothold (see :mod:`.mjcf`) when p0 is closer to the surface than the
shortest leg.  Steps: ``FullBodyParams.timestep_s`` rounded so that Tth is a whole number of
steps; the last step is shortened so that the run ends at tf exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..errors import InputError
from ..jump.ocp import gaussian_pulse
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
    F_c); orient_time_s: duration of the leg orientation [s]; thrust_profile: None (from the
    plan's impulse model: dirac -> "constant", gaussian -> "gaussian"), "constant" or "gaussian";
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
from ..jump.plan_check import PLAN_KEYS, check_plan  # noqa: E402,F401


def fr_at(plan: dict, t_s: float) -> float:
    """Planned winch force Fr(t) [N]: piecewise constant on N equal intervals of [0, tf]."""
    fr = plan["fr_N"]
    n = len(fr)
    if t_s < 0.0:
        return float(fr[0])
    k = min(int(t_s / plan["tf_s"] * n), n - 1)
    return float(fr[k])


def push_world(plan: dict) -> np.ndarray:
    """F_c = Fun n + Fut t [N] in the world frame (R_lo (Fun, Fut, 0))."""
    return plan["fun_N"] * plan["normal"] + plan["fut_N"] * plan["tangent"]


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


def place_robot(plan: dict, scene: Scene, fb: FullBodyParams, settings: ControllerSettings,
                free_start: bool = False) -> Placement:
    """Solve the initial configuration: centre of mass at p0, foot on the lift-off surface (or on a
    foothold), leg along the set-points.

    The leg lies along f (hip -> foot); the masses of the leg lie on its axis, so the hip is
    ``p0 - kappa(L) f`` with ``kappa(L) = (m_thigh lt/2 + m_shank (L - ls/2)) / M`` (M the mass
    hanging below the attachment, or the base and leg without the rope end for the "com"
    attachment, where the rope end sits at p0) and the foot at ``p0 + (L - kappa(L)) f``.
    """
    p0 = plan["p0_m"]
    F = push_world(plan)
    fnorm = float(np.linalg.norm(F))
    m_re = 0.5 * fb.rope_mass_kg
    m_body = fb.base_mass_kg + fb.leg_mass_kg
    M = m_body if fb.rope_attachment == "com" else m_body + m_re

    def kappa(L):
        return (fb.thigh_mass_kg * 0.5 * fb.thigh_length_m
                + fb.shank_mass_kg * (L - 0.5 * fb.shank_length_m)) / M

    if free_start:
        surf_i, surf_name, n, sd = -1, "", np.array([1.0, 0.0, 0.0]), None
    else:
        frame = lift_off_frame(scene, p0)
        if float(np.dot(frame.normal, plan["normal"])) < 1.0 - 1e-6:
            raise InputError("scene", [s["kind"] for s in scene.describe()],
                             "the scene the plan was made in (the plan's lift-off normal "
                             f"{[round(float(c), 4) for c in plan['normal']]} is not the normal of the nearest "
                             f"surface '{frame.surface_name}' at p0, {[round(float(c), 4) for c in frame.normal]})")
        surf_i, surf_name, n = frame.surface_index, frame.surface_name, np.asarray(plan["normal"], float)
        surf = scene.surfaces[surf_i]

        def sd(p):
            return float(surf.signed_distance(np.asarray(p, float)))

    def frames(b):
        alpha, beta = rope_angles(b)
        Rr = _rot_y(alpha) @ _rot_x(beta)
        zb = Rr[:, 2]
        xb = -(n - np.dot(n, zb) * zb)
        xb = _unit(xb) if np.linalg.norm(xb) > 1e-9 else Rr[:, 0]
        psi = math.atan2(float(np.dot(xb, Rr[:, 1])), float(np.dot(xb, Rr[:, 0])))
        return alpha, beta, psi, Rr @ _rot_z(psi)

    def leg_angles(Rb):
        if fnorm < 1e-12:
            return -0.5 * math.pi, 0.0
        if settings.alignment == "paper":
            return -0.5 * math.pi, math.atan2(plan["fut_N"], plan["fun_N"])
        d = Rb.T @ (F / fnorm)
        sr = -d[1]
        cr = math.sqrt(max(0.0, 1.0 - sr * sr))
        return math.atan2(d[0], d[2]), math.atan2(sr, cr)

    b = p0.copy()
    foothold = None
    for _ in range(50):
        alpha, beta, psi, Rb = frames(b)
        pitch, roll = leg_angles(Rb)
        fb_dir = leg_direction_in_base(pitch, roll)
        f = Rb @ fb_dir
        foothold = None
        if free_start:
            leg = fb.leg_min_m + 0.01
        else:
            def gap(L):
                return sd(p0 + (L - kappa(L)) * f) - fb.foot_radius_m

            lo, hi = fb.leg_min_m + 0.002, fb.leg_max_m - 0.03
            if gap(lo) < 0.0:
                leg = fb.leg_length_m          # too close for the leg: push on a foothold
                foothold = Foothold(tuple(p0 + (leg - kappa(leg)) * f - fb.foot_radius_m * n), tuple(n))
            elif gap(hi) > 0.0:
                raise InputError("plan.p0_m", [float(c) for c in p0],
                                 f"a lift-off point the leg reaches (the leg spans {lo:.3g}..{hi:.3g} m; "
                                 f"p0 is {sd(p0):.3g} m from '{surf_name}')")
            else:
                leg = brentq(gap, lo, hi, xtol=1e-13)
        hip = p0 - kappa(leg) * f
        b_new = p0.copy() if fb.rope_attachment == "com" else hip
        if np.linalg.norm(b_new - b) < 1e-13:
            break
        b = b_new
    hip_b = -kappa(leg) * fb_dir if fb.rope_attachment == "com" else np.zeros(3)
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
        # it there (it slides) -- knee lengths at contact along the sweep, tabulated
        q_start[j["hip_pitch"]], q_start[j["hip_roll"]] = -0.5 * math.pi, 0.0
        hip = p0 - kappa(leg) * f
        grid = np.linspace(0.0, 1.0, 41)
        lengths = []
        for s_ in grid:
            fs = Rb @ leg_direction_in_base(-0.5 * math.pi + s_ * (pitch + 0.5 * math.pi), s_ * roll)

            def gap_s(L):
                return sd(hip + L * fs) - fb.foot_radius_m

            lo, hi = fb.leg_min_m + 0.002, fb.leg_max_m - 0.03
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
        sweep_knee = (grid, np.array(lengths) - fb.leg_length_m)
        q_start[j["knee"]] = sweep_knee[1][0]
        # the start is not the oriented pose: the hip moves, so the centre of mass differs by
        # the leg's mass moment; the run reports the offset at t = 0
    ang = math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(-f, F / fnorm)))))) if fnorm > 0 else 0.0
    return Placement(q_start=q_start, q_oriented=q, rope_length_m=float(q[j["rope"]]),
                     hip_pitch_rad=pitch, hip_roll_rad=roll, leg_m=leg, hip_pos_m=hip_b,
                     surface_index=surf_i, surface_name=surf_name, foothold=foothold,
                     contact_normal=n, sweep_knee=sweep_knee, leg_push_angle_deg=ang, foot_m=p0 + (leg - kappa(leg)) * f)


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


def run_plan(plan: dict, scene: Scene, fb: FullBodyParams | None = None, mu: float | None = None,
             settings: ControllerSettings = ControllerSettings(), free_start: bool = False) -> FullBodyRun:
    """Run a plan open loop on the full-body model; ``free_start``: no leg orientation and no
    thrust, the robot starts at rest at p0 with contacts off (drop tests)."""
    import mujoco

    settings.check()
    plan = check_plan(plan)
    fb = (fb or FullBodyParams()).with_total_mass(plan["mass_kg"])
    mu = float(plan.get("mu", 0.7) if mu is None else mu)
    if not (math.isfinite(mu) and mu >= 0):
        raise InputError("mu", mu, "a finite friction coefficient >= 0")
    pl = place_robot(plan, scene, fb, settings, free_start=free_start)
    model = load_model(fb, mu, scene, pl.foothold, pl.hip_pos_m)
    data = mujoco.MjData(model)

    jq = {j: int(model.jnt_qposadr[model.joint(j).id]) for j in JOINTS}
    jv = {j: int(model.jnt_dofadr[model.joint(j).id]) for j in JOINTS}
    leg_v = np.array([jv[j] for j in LEG_JOINTS])
    leg_q = np.array([jq[j] for j in LEG_JOINTS])
    act = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a): a for a in range(model.nu)}
    a_rope, a_leg = act["rope"], np.array([act[j] for j in LEG_JOINTS])
    ids = np.array([model.body(b).id for b in HANGING_BODIES])
    masses = model.body_mass[ids].copy()
    shank = model.body("shank").id
    foot_geom = model.geom("foot").id
    foot_site = model.site("foot").id
    base_body = model.body("base").id
    env_geoms = [model.geom("wall").id] + [model.geom(o.name).id for o in scene.obstacles]
    foothold_geom = model.geom("foothold").id if pl.foothold is not None else -1
    robot_geoms = [model.geom(g).id for g in ROBOT_GEOMS]
    kp = np.array([fb.hip_kp, fb.hip_kp, fb.knee_kp])
    kd = np.array([fb.hip_kd, fb.hip_kd, fb.knee_kd])

    # contacts before lift-off: the foot against the lift-off surface (or the foothold) only
    if free_start:
        for g in env_geoms:
            model.geom_conaffinity[g] = 0
    elif pl.foothold is not None:
        for g in env_geoms:
            model.geom_conaffinity[g] = 0

    # steps: dt divides Tth; the orientation is a whole number of steps; the last flight step is
    # shortened so that the run ends at tf exactly.  Step z = n_or is t = 0, the thrust's start.
    tth, tf = plan["tth_s"], plan["tf_s"]
    n_th = max(1, int(math.ceil(tth / fb.timestep_s - 1e-9)))
    dt = tth / n_th
    if free_start:
        n_th = 0
    n_or = 0 if free_start else max(int(round(float(settings.orient_time_s) / dt)), 0)
    z = n_or
    n_full = int(math.floor(tf / dt + 1e-9))
    dt_last = tf - n_full * dt
    if dt_last > 1e-9 * dt:
        n_steps = z + n_full + 1
    else:
        n_steps, dt_last = z + n_full, dt
    T_or = z * dt
    model.opt.timestep = dt
    profile = settings.thrust_profile or ("gaussian" if plan["impulse_model"] == "gaussian" else "constant")
    Fc = np.zeros(3) if free_start else push_world(plan)
    n_c = pl.contact_normal
    # while the rope is braked the surface carries the weight's component across the rope:
    # feed it forward so that the robot rests at p0 with the PD errors at zero
    r_hat = _unit(plan["p0_m"])
    w = model.opt.gravity * fb.total_mass_kg
    F_static = -(w - np.dot(w, r_hat) * r_hat)

    # the placement is solved analytically: check it on the compiled model
    data.qpos[:] = pl.q_oriented
    mujoco.mj_kinematics(model, data)
    if np.linalg.norm(hanging_com(model, data, ids, masses) - plan["p0_m"]) > 1e-7 or \
            np.linalg.norm(data.site_xpos[foot_site] - pl.foot_m) > 1e-7:
        raise RuntimeError("full-body placement does not match the compiled model")
    for name in ("base_yaw", "base_pitch", "base_roll"):
        model.qpos_spring[jq[name]] = pl.q_oriented[jq[name]]
    data.qpos[:] = pl.q_start if n_or > 0 else pl.q_oriented
    data.qvel[:] = 0.0
    data.time = -T_or
    mujoco.mj_forward(model, data)
    q_sp = pl.q_oriented[leg_q].copy()
    q_from = data.qpos[leg_q].copy()
    l0 = pl.rope_length_m

    jacp = np.zeros((3, model.nv))
    f6 = np.zeros(6)
    rec_t, rec_com, rec_ph, rec_q = [], [], [], []
    impulse = np.zeros(3)
    max_slip = 0.0
    liftoff = math.nan
    contacts_live = not free_start
    body_contact, body_geom = None, ""
    clear = {g: False for g in robot_geoms}
    max_rate = 0.0
    every = int(settings.record_every)
    com0 = v0 = None
    prev_com = None

    for step in range(n_steps + 1):
        if step == n_steps - 1:
            model.opt.timestep = dt_last
        mujoco.mj_step1(model, data)
        t = (step - z) * dt if step < n_steps else tf
        com = hanging_com(model, data, ids, masses)
        if step < n_or:
            phase = PHASE_ORIENT
        elif step < n_or + n_th:
            phase = PHASE_THRUST
        else:
            phase = PHASE_FLIGHT
        if step == n_or:
            com0 = com.copy()
            v0 = (com - prev_com) / dt if prev_com is not None else np.zeros(3)
        prev_com = com
        if step % every == 0 or step == n_steps:
            rec_t.append(t)
            rec_com.append(com)
            rec_ph.append(phase)
            rec_q.append(data.qpos.copy())
        if step == n_steps:
            break

        h_leg = data.qfrc_bias[leg_v]
        if phase == PHASE_ORIENT:
            if settings.sweep_leg:   # sweep in the first 40 % with the foot sliding on the surface
                sw = _smooth(step / (0.4 * n_or))
                sp = q_from + (q_sp - q_from) * sw
                sp[2] = float(np.interp(sw, *pl.sweep_knee)) + settings.knee_preload_m
            else:
                sp = q_sp.copy()
                sp[2] += settings.knee_preload_m
            tau = h_leg + kp * (sp - data.qpos[leg_q]) - kd * data.qvel[leg_v]
            point = data.site_xpos[foot_site] - fb.foot_radius_m * n_c
            mujoco.mj_jac(model, data, jacp, None, point, shank)
            tau = tau - jacp[:, leg_v].T @ F_static
            l, ld = data.qpos[jq["rope"]], data.qvel[jv["rope"]]
            fr = data.qfrc_bias[jv["rope"]] + fb.brake_kp * (l0 - l) - fb.brake_kd * ld
        elif phase == PHASE_THRUST:
            tau_th = (step - n_or + 0.5) * dt      # time since the thrust started, mid-step
            fc = Fc if profile == "constant" else Fc * tth * float(gaussian_pulse(tau_th, tth))
            point = data.site_xpos[foot_site] - fb.foot_radius_m * n_c
            mujoco.mj_jac(model, data, jacp, None, point, shank)
            tau = h_leg - jacp[:, leg_v].T @ fc
            fr = fr_at(plan, t)
        else:
            # back to the oriented pose (the knee retracts: the centre of mass returns to the
            # rope attachment)
            tau = h_leg + kp * (q_sp - data.qpos[leg_q]) - kd * data.qvel[leg_v]
            fr = fr_at(plan, t)
        data.ctrl[a_rope] = fr
        data.ctrl[a_leg] = tau
        mujoco.mj_step2(model, data)

        # --- contact bookkeeping (forces of the step just taken) ---
        if contacts_live:
            in_contact = False
            for i in range(data.ncon):
                c = data.contact[i]
                if c.geom1 != foot_geom and c.geom2 != foot_geom:
                    continue
                in_contact = True
                if phase != PHASE_FLIGHT or math.isnan(liftoff):
                    mujoco.mj_contactForce(model, data, i, f6)
                    fw = c.frame.reshape(3, 3).T @ f6[0:3]
                    if c.geom1 == foot_geom:
                        fw = -fw
                    if step >= n_or:
                        impulse += fw * model.opt.timestep
            if phase == PHASE_THRUST and in_contact:
                vel = np.zeros(6)
                mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, foot_site, vel, 0)
                vt = vel[3:6] - np.dot(vel[3:6], n_c) * n_c
                max_slip = max(max_slip, float(np.linalg.norm(vt)))
            if phase == PHASE_FLIGHT and math.isnan(liftoff) and (not in_contact or t > tth + 0.2):
                liftoff = t
                contacts_live = bool(settings.flight_contacts)
                if foothold_geom >= 0:
                    model.geom_conaffinity[foothold_geom] = 0
                for g in env_geoms:
                    model.geom_conaffinity[g] = FOOT_BIT if settings.flight_contacts else 0
                # with flight contacts, a robot geom collides once it is clear of every surface
                # (the foot may be inside the pillar behind a foothold, the base on its flank)
                for g in robot_geoms:
                    model.geom_contype[g] = 0
        if not math.isnan(liftoff) or free_start:
            w = data.cvel[base_body][0:3]
            max_rate = max(max_rate, float(np.linalg.norm(w)))
            if step % 20 == 0 and (body_contact is None or not all(clear.values())):
                for g in robot_geoms:
                    dmin = min(mujoco.mj_geomDistance(model, data, g, e, 0.5, None) for e in env_geoms)
                    if dmin > 0.0:
                        if not clear[g] and settings.flight_contacts:
                            model.geom_contype[g] = FOOT_BIT
                        clear[g] = True
                    elif clear[g] and body_contact is None:
                        body_contact = float(t)
                        body_geom = model.geom(g).name

    t_arr = np.array(rec_t)
    com_arr = np.array(rec_com)
    if com0 is None:
        com0, v0 = com_arr[-1], np.zeros(3)
    return FullBodyRun(
        t_s=t_arr, com_m=com_arr, phase=np.array(rec_ph), q=np.array(rec_q), placement=pl,
        impulse_Ns=impulse, planned_impulse_Ns=Fc * tth, liftoff_s=liftoff, max_slip_mps=max_slip,
        start_offset_m=float(np.linalg.norm(com0 - plan["p0_m"])), start_speed_mps=float(np.linalg.norm(v0)),
        body_contact_s=body_contact, body_contact_geom=body_geom, max_base_rate_radps=max_rate, params=fb)
