"""The 9-DoF CLIO robot as an MJCF model generated from :class:`FullBodyParams` (paper, Section II-A).

Kinematic chain (world frame as in :mod:`clio_reach`: anchor at the origin, X out of the wall,
Z up; SI units)::

    anchor (fixed link at the origin)
      rope        hinges anchor_pitch (world Y), anchor_roll (local X)   -- passive
        rope_end  slide  rope (local -Z, qpos = rope length l)          -- actuated: tau_R = Fr
          base    hinges base_yaw (local Z = rope axis), base_pitch (Y), base_roll (X)
                                                     -- passive, virtual dampers (and springs)
            hip   hinge  hip_pitch (base Y)                              -- actuated
              thigh  hinge hip_roll (local X)                            -- actuated
                shank  slide knee (local -Z), point foot at leg_length_m + q_K from the hip

The rope points along the rope body's -Z, so the rope end sits at ``l * R_rope (0, 0, -1)`` and
``Fr`` (the slide's generalised force) acts outwards along the rope, as in the simplified model.
The leg lies along the thigh's -Z: with ``hip_pitch = -pi/2`` it lies in the base's X-Y plane and
``hip_roll`` turns it about the rope axis.  The hip is at the base's centre of mass; the rope
attaches there or at the robot's centre of mass (:attr:`FullBodyParams.rope_attachment`).

The environment collides with the foot (a small sphere) only -- base and leg geoms are visual --
unless the controller turns flight contacts on (:mod:`.controller`).  The environment is the
wall plane X = 0 and, when the scene has one, each half-cone pillar as a convex mesh (the cone cut
by the wall plane is convex, so MuJoCo's convex-hull collision is exact up to the faceting).  An
optional *foothold* (a thin box tangent to the lift-off surface) carries the foot when the lift-off
point is closer to its surface than the shortest leg (the paper's exp. 4 starts on the pillar).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..errors import InputError
from ..physics.scene import HalfCone, Scene

#: Joint names in qpos order (the paper's q without the fixed anchor).
JOINTS = ("anchor_pitch", "anchor_roll", "rope", "base_yaw", "base_pitch", "base_roll",
          "hip_pitch", "hip_roll", "knee")
PASSIVE_JOINTS = ("anchor_pitch", "anchor_roll", "base_yaw", "base_pitch", "base_roll")
ACTUATED_JOINTS = ("rope", "hip_pitch", "hip_roll", "knee")
LEG_JOINTS = ("hip_pitch", "hip_roll", "knee")
ROBOT_BODIES = ("rope", "rope_end", "base", "hip", "thigh", "shank")
#: bodies that hang on the rope and move with it (the robot's centre of mass is theirs)
HANGING_BODIES = ("rope_end", "base", "hip", "thigh", "shank")

# contact bits: the foot has type FOOT_BIT; an environment geom collides with it when its
# conaffinity has FOOT_BIT (the controller switches geoms on and off by that bit)
FOOT_BIT = 2


@dataclass(frozen=True)
class FullBodyParams:
    """Masses [kg], inertias [kg m^2], lengths [m], gains and simulation settings.

    Defaults total 5 kg (Table I) with a 0.32 m leg at start-up (the paper's r_leg).
    ``base_inertia_kgm2`` = None takes a solid box of ``base_half_size_m``.
    ``rope_mass_kg`` is split between the pivot link and the rope end.
    ``base_damping_Nms`` are the virtual dampers on the three passive base joints [N m s/rad]
    (``base_stiffness_Nm_per_rad`` an optional spring towards the initial configuration).
    ``rope_attachment``: "com" -- the rope (and the three base joints) attach at the robot's
    centre of mass in the thrust configuration, so gravity and Fr exert no moment on the body;
    "hip" -- at the hip, the base's own centre of mass (the leg's mass then hangs off the rope
    axis and turns the body while it hangs).
    ``leg_length_m``: hip-to-foot distance at knee position 0; the knee moves within
    ``knee_range_m`` of it.  ``contact_timeconst_s``: MuJoCo solref time constant of contacts.
    """

    base_mass_kg: float = 4.499
    base_half_size_m: tuple = (0.10, 0.10, 0.06)
    base_inertia_kgm2: tuple | None = None
    rope_mass_kg: float = 0.001
    hip_mass_kg: float = 0.1
    thigh_mass_kg: float = 0.2
    shank_mass_kg: float = 0.2
    leg_length_m: float = 0.32
    thigh_length_m: float = 0.16
    shank_length_m: float = 0.16
    leg_radius_m: float = 0.015
    foot_radius_m: float = 0.01
    knee_range_m: tuple = (-0.20, 0.12)
    leg_armature: float = 1e-4
    base_damping_Nms: float = 4.0
    base_stiffness_Nm_per_rad: float = 200.0
    rope_attachment: str = "com"
    hip_kp: float = 60.0          # [N m/rad]
    hip_kd: float = 2.0           # [N m s/rad]
    knee_kp: float = 2000.0       # [N/m]
    knee_kd: float = 40.0         # [N s/m]
    brake_kp: float = 2.0e4       # rope brake during leg orientation [N/m]
    brake_kd: float = 600.0       # [N s/m]
    timestep_s: float = 2.5e-4
    integrator: str = "implicitfast"
    contact_timeconst_s: float = 1e-3
    contact_solimp: tuple = (0.95, 0.99, 0.001)
    impratio: float = 10.0
    pillar_depth_m: float = 40.0
    pillar_segments: int = 128
    wall_half_size_m: float = 40.0

    # --- derived --------------------------------------------------------------------------------

    @property
    def leg_mass_kg(self) -> float:
        return self.hip_mass_kg + self.thigh_mass_kg + self.shank_mass_kg

    @property
    def total_mass_kg(self) -> float:
        return self.base_mass_kg + self.rope_mass_kg + self.leg_mass_kg

    @property
    def leg_min_m(self) -> float:
        return self.leg_length_m + self.knee_range_m[0]

    @property
    def leg_max_m(self) -> float:
        return self.leg_length_m + self.knee_range_m[1]

    def base_inertia(self) -> tuple:
        if self.base_inertia_kgm2 is not None:
            return tuple(float(c) for c in self.base_inertia_kgm2)
        a, b, c = (2.0 * s for s in self.base_half_size_m)
        m = self.base_mass_kg
        return (m * (b * b + c * c) / 12.0, m * (a * a + c * c) / 12.0, m * (a * a + b * b) / 12.0)

    def with_total_mass(self, mass_kg: float) -> "FullBodyParams":
        """The same robot with every mass and inertia scaled so that the total is ``mass_kg``."""
        if not (math.isfinite(mass_kg) and mass_kg > 0):
            raise InputError("mass_kg", mass_kg, "a positive mass [kg]")
        s = mass_kg / self.total_mass_kg
        if abs(s - 1.0) < 1e-12:
            return self
        inertia = tuple(c * s for c in self.base_inertia())
        return replace(self, base_mass_kg=self.base_mass_kg * s, rope_mass_kg=self.rope_mass_kg * s,
                       hip_mass_kg=self.hip_mass_kg * s, thigh_mass_kg=self.thigh_mass_kg * s,
                       shank_mass_kg=self.shank_mass_kg * s, base_inertia_kgm2=inertia)

    def check(self) -> None:
        """Raise InputError for values that do not describe a robot."""
        for name in ("base_mass_kg", "rope_mass_kg", "hip_mass_kg", "thigh_mass_kg", "shank_mass_kg",
                     "leg_length_m", "thigh_length_m", "shank_length_m", "leg_radius_m",
                     "foot_radius_m", "timestep_s", "contact_timeconst_s", "impratio",
                     "pillar_depth_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"fullbody.{name}", v, "a finite number > 0")
        lo, hi = self.knee_range_m
        if not (lo < 0.0 < hi) or self.leg_length_m + lo <= self.foot_radius_m:
            raise InputError("fullbody.knee_range_m", self.knee_range_m,
                             "(lo, hi) with lo < 0 < hi and leg_length_m + lo > foot_radius_m")
        if self.rope_attachment not in ("com", "hip"):
            raise InputError("fullbody.rope_attachment", self.rope_attachment, "'com' or 'hip'")
        if self.integrator not in ("implicitfast", "implicit", "Euler"):
            raise InputError("fullbody.integrator", self.integrator, "'implicitfast', 'implicit' or 'Euler'")
        if self.pillar_segments < 8:
            raise InputError("fullbody.pillar_segments", self.pillar_segments, "an integer >= 8")

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Foothold:
    """A thin box whose top face (normal ``normal``) passes through ``point_m``, friction mu."""

    point_m: tuple
    normal: tuple
    half_size_m: float = 0.05


# --- geometry helpers ------------------------------------------------------------------------------


def _fmt(v) -> str:
    return " ".join(f"{float(c):.12g}" for c in np.atleast_1d(v))


def half_cone_vertices(cone: HalfCone, depth_m: float, segments: int) -> np.ndarray:
    """Vertices of the half-cone X >= 0: the apex and a half circle at Z = apex_z - depth_m.

    The circle's centre (apex_x, apex_y) must be on the wall plane; points of the circle behind the
    wall (X < 0) are clipped to the wall line, so the hull is the cone cut by X = 0.
    """
    ax, ay, az = (float(c) for c in cone.apex_m)
    r = cone.radius_per_depth * depth_m
    zb = az - depth_m
    pts = [(ax, ay, az)]
    # angles where the circle meets X = 0 (ax may be != 0: clip generally)
    for k in range(segments + 1):
        ang = -0.5 * math.pi + math.pi * k / segments
        x, y = ax + r * math.cos(ang), ay + r * math.sin(ang)
        pts.append((max(x, 0.0), y, zb))
    return np.array(pts, float)


def _inertia_rod(m, length, radius):
    """Diagonal inertia of a solid cylinder along local Z."""
    it = m * (3.0 * radius * radius + length * length) / 12.0
    return (it, it, 0.5 * m * radius * radius)


def _inertia_sphere(m, radius):
    i = 0.4 * m * radius * radius
    return (i, i, i)


# --- the MJCF --------------------------------------------------------------------------------------


def build_mjcf(fb: FullBodyParams = FullBodyParams(), mu: float = 0.7, scene: Scene | None = None,
               foothold: Foothold | None = None, hip_pos_m=(0.0, 0.0, 0.0)) -> str:
    """MJCF text of the robot, the wall (friction ``mu``), the scene's pillars and the foothold.

    ``hip_pos_m``: the hip (and the base's centre of mass and box) in the frame of the rope
    attachment, the base body's origin [m]; see :attr:`FullBodyParams.rope_attachment`.
    """
    fb.check()
    if not (isinstance(mu, (int, float)) and math.isfinite(mu) and mu >= 0):
        raise InputError("mu", mu, "a finite friction coefficient >= 0")
    scene = scene if scene is not None else Scene()
    fric = f"{max(float(mu), 0.0):.12g} 0.005 0.0001"
    solref = f"{fb.contact_timeconst_s:.12g} 1"
    solimp = _fmt(fb.contact_solimp)
    r_rope = fb.rope_mass_kg / 2.0
    L, lt, ls, lr = fb.leg_length_m, fb.thigh_length_m, fb.shank_length_m, fb.leg_radius_m
    hs = fb.base_half_size_m

    assets, env = [], []
    env.append(f'<geom name="wall" type="plane" pos="0 0 0" zaxis="1 0 0" '
               f'size="{fb.wall_half_size_m:.6g} {fb.wall_half_size_m:.6g} 0.1" friction="{fric}" '
               f'contype="0" conaffinity="{FOOT_BIT}" condim="3" solref="{solref}" solimp="{solimp}" rgba="0.55 0.6 0.7 0.5"/>')
    for i, ob in enumerate(scene.obstacles):
        if getattr(ob, "kind", "") != "half_cone":
            raise InputError(f"scene.obstacles[{i}]", getattr(ob, "kind", ob), "a half_cone")
        v = half_cone_vertices(ob, fb.pillar_depth_m, fb.pillar_segments)
        assets.append(f'<mesh name="mesh_{ob.name}" vertex="{_fmt(v.ravel())}"/>')
        env.append(f'<geom name="{ob.name}" type="mesh" mesh="mesh_{ob.name}" friction="{fric}" '
                   f'contype="0" conaffinity="{FOOT_BIT}" condim="3" solref="{solref}" solimp="{solimp}" '
                   f'rgba="0.6 0.5 0.4 0.6"/>')
    if foothold is not None:
        n = np.asarray(foothold.normal, float)
        n = n / np.linalg.norm(n)
        h = foothold.half_size_m
        c = np.asarray(foothold.point_m, float) - 0.2 * h * n
        env.append(f'<geom name="foothold" type="box" pos="{_fmt(c)}" zaxis="{_fmt(n)}" '
                   f'size="{h:.6g} {h:.6g} {0.2 * h:.6g}" friction="{fric}" contype="0" '
                   f'conaffinity="{FOOT_BIT}" condim="3" solref="{solref}" solimp="{solimp}" rgba="0.2 0.7 0.3 1"/>')

    ib = fb.base_inertia()
    ihip = _inertia_sphere(fb.hip_mass_kg, 0.03)
    ith = _inertia_rod(fb.thigh_mass_kg, lt, lr)
    ish = _inertia_rod(fb.shank_mass_kg, ls, lr)
    irope = _inertia_sphere(r_rope, 0.01)
    arm = fb.leg_armature
    kmin, kmax = fb.knee_range_m
    damp = fb.base_damping_Nms
    foot_z = -L
    hp = _fmt(hip_pos_m)
    stiff = fb.base_stiffness_Nm_per_rad
    shank_c = -(L - 0.5 * ls)

    xml = f"""<mujoco model="clio">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{fb.timestep_s:.12g}" gravity="0 0 -9.81" integrator="{fb.integrator}"
          cone="elliptic" impratio="{fb.impratio:.12g}"/>
  <size memory="4M"/>
  <asset>
    {''.join(assets)}
  </asset>
  <worldbody>
    <light pos="3 0 5" dir="-0.5 0 -1" directional="true"/>
    {chr(10).join('    ' + e for e in env)}
    <body name="anchor" pos="0 0 0">
      <geom name="anchor" type="sphere" size="0.05" contype="0" conaffinity="0" rgba="0 0 0 1"/>
      <body name="rope" pos="0 0 0">
        <inertial pos="0 0 0" mass="{r_rope:.12g}" diaginertia="{_fmt(irope)}"/>
        <joint name="anchor_pitch" type="hinge" axis="0 1 0"/>
        <joint name="anchor_roll" type="hinge" axis="1 0 0"/>
        <body name="rope_end" pos="0 0 0">
          <inertial pos="0 0 0" mass="{r_rope:.12g}" diaginertia="{_fmt(irope)}"/>
          <joint name="rope" type="slide" axis="0 0 -1" range="0.05 200"/>
          <geom name="rope" type="capsule" fromto="0 0 0 0 0 0.02" size="0.004" contype="0" conaffinity="0"
                rgba="0.9 0.6 0.1 1"/>
          <body name="base" pos="0 0 0">
            <inertial pos="{hp}" mass="{fb.base_mass_kg:.12g}" diaginertia="{_fmt(ib)}"/>
            <joint name="base_yaw" type="hinge" axis="0 0 1" damping="{damp:.12g}" stiffness="{stiff:.12g}"/>
            <joint name="base_pitch" type="hinge" axis="0 1 0" damping="{damp:.12g}" stiffness="{stiff:.12g}"/>
            <joint name="base_roll" type="hinge" axis="1 0 0" damping="{damp:.12g}" stiffness="{stiff:.12g}"/>
            <geom name="base" type="box" pos="{hp}" size="{_fmt(hs)}" contype="0" conaffinity="0" rgba="0.8 0.2 0.2 1"/>
            <site name="attachment" pos="0 0 0" size="0.01"/>
            <body name="hip" pos="{hp}">
              <inertial pos="0 0 0" mass="{fb.hip_mass_kg:.12g}" diaginertia="{_fmt(ihip)}"/>
              <joint name="hip_pitch" type="hinge" axis="0 1 0" armature="{arm:.12g}"/>
              <body name="thigh" pos="0 0 0">
                <inertial pos="0 0 {-0.5 * lt:.12g}" mass="{fb.thigh_mass_kg:.12g}" diaginertia="{_fmt(ith)}"/>
                <joint name="hip_roll" type="hinge" axis="1 0 0" armature="{arm:.12g}"/>
                <geom name="thigh" type="capsule" fromto="0 0 0 0 0 {-lt:.12g}" size="{lr:.12g}"
                      contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>
                <body name="shank" pos="0 0 0">
                  <inertial pos="0 0 {shank_c:.12g}" mass="{fb.shank_mass_kg:.12g}" diaginertia="{_fmt(ish)}"/>
                  <joint name="knee" type="slide" axis="0 0 -1" range="{kmin:.12g} {kmax:.12g}" armature="{arm:.12g}"/>
                  <geom name="shank" type="capsule" fromto="0 0 {-(L - ls):.12g} 0 0 {foot_z + fb.foot_radius_m:.12g}"
                        size="{0.7 * lr:.12g}" contype="0" conaffinity="0" rgba="0.5 0.5 0.5 1"/>
                  <geom name="foot" type="sphere" pos="0 0 {foot_z:.12g}" size="{fb.foot_radius_m:.12g}" mass="0"
                        friction="{fric}" contype="{FOOT_BIT}" conaffinity="0" condim="3"
                        solref="{solref}" solimp="{solimp}" rgba="0.1 0.1 0.9 1"/>
                  <site name="foot" pos="0 0 {foot_z:.12g}" size="0.005"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="rope" joint="rope" gear="1"/>
    <motor name="hip_pitch" joint="hip_pitch" gear="1"/>
    <motor name="hip_roll" joint="hip_roll" gear="1"/>
    <motor name="knee" joint="knee" gear="1"/>
  </actuator>
</mujoco>
"""
    return xml


def load_model(fb: FullBodyParams = FullBodyParams(), mu: float = 0.7, scene: Scene | None = None,
               foothold: Foothold | None = None, hip_pos_m=(0.0, 0.0, 0.0)):
    """Compile :func:`build_mjcf` into a ``mujoco.MjModel``."""
    import mujoco

    return mujoco.MjModel.from_xml_string(build_mjcf(fb, mu, scene, foothold, hip_pos_m))


def model_summary(model) -> dict:
    """Mass of the robot [kg], its joints (name, type) in qpos order and the leg length [m] at
    knee position 0, read back from a compiled model."""
    import mujoco

    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    types = {int(mujoco.mjtJoint.mjJNT_HINGE): "hinge", int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
             int(mujoco.mjtJoint.mjJNT_BALL): "ball", int(mujoco.mjtJoint.mjJNT_FREE): "free"}
    mass = sum(float(model.body_mass[model.body(b).id]) for b in ROBOT_BODIES)
    foot = model.site("foot")
    leg_len = float(np.linalg.norm(model.site_pos[foot.id] + model.body_pos[model.body("shank").id]
                                   + model.body_pos[model.body("thigh").id]))
    return {"mass_kg": mass, "joints": [(n, types[int(model.jnt_type[j])]) for j, n in enumerate(names)],
            "nq": int(model.nq), "nv": int(model.nv), "leg_length_m": leg_len,
            "actuators": [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(model.nu)]}
