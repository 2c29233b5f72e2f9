"""The jump's end points: the lift-off point (``[jump]``: ``p0_m``, or ``p0_on_wall`` = {y_m,
z_m, standoff_m}) and its checks, the checks of a target, and the named jumps
``[[experiments]]``.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..physics.leg import com_from_foot
from ..physics.model import RobotParams
from ..physics.scene import Scene, lift_off_frame, target_exclusion
from ..physics.targets import surface_front_x
from .settings import Config, Experiment
from .values import MAX_COORD_M, _check_keys, _required_numbers, _vec3


def _jump_section(jump, scene: Scene, robot: RobotParams, tol_m: float) -> tuple:
    """[jump]: the lift-off point [m], checked by :func:`check_lift_off`."""
    if not isinstance(jump, dict) or ("p0_m" not in jump and "p0_on_wall" not in jump):
        raise InputError("jump.p0_m", "(missing)", "the lift-off point, a list of 3 numbers [m] "
                         "(or jump.p0_on_wall = {y_m, z_m, standoff_m})")
    _check_keys("jump.", jump, ("p0_m", "p0_on_wall"))
    if "p0_m" in jump and "p0_on_wall" in jump:
        raise InputError("jump.p0_on_wall", jump["p0_on_wall"], "either jump.p0_m or jump.p0_on_wall, not both")
    p0 = _vec3("jump.p0_m", jump["p0_m"]) if "p0_m" in jump else _p0_on_wall(jump["p0_on_wall"], scene)
    check_lift_off(p0, scene, robot, tol_m=tol_m)
    return p0


def _p0_on_wall(table, scene: Scene):
    f = "jump.p0_on_wall"
    if not isinstance(table, dict):
        raise InputError(f, table, "a table {y_m, z_m, standoff_m}")
    y, z, s = _required_numbers(f, table, ("y_m", "z_m", "standoff_m"))
    return (surface_front_x(scene.wall, y, z) + s, y, z)


def check_lift_off(p0, scene: Scene, robot: RobotParams, fieldname="jump.p0_m", tol_m=0.2):
    """p0 must be in free space (obstacles: within tol_m of the surface), below the anchors, and
    within the leg's reach of a surface (with a foot offset, p0 is the foot point)."""
    p0 = np.asarray(p0, float)
    shown = [float(c) for c in p0]
    z_top = min(a.position_m[2] for a in robot.ropes)
    if p0[2] >= z_top:
        raise InputError(fieldname, shown, f"a point below the anchors (Z < {z_top:g} m)")
    if robot.push_frame == "rope":
        a = np.asarray(robot.ropes[0].position_m, float)
        com = com_from_foot(p0, a, robot.foot_offset_m)
        if math.hypot(com[0] - a[0], com[1] - a[1]) < 1e-3:
            raise InputError(fieldname, shown, "a point off the vertical through the first anchor "
                             "(robot.leg.frame = 'rope' is singular there)")
    d = scene.distances(p0)
    if d[0] < 0:
        raise InputError(fieldname, shown, f"a point in front of the wall '{scene.wall.name}' "
                         f"(signed distance >= 0 m; it is {-d[0]:.3g} m behind it)")
    for i, s in enumerate(scene.surfaces[1:], start=1):
        if d[i] < -tol_m:
            raise InputError(fieldname, shown, f"a point outside obstacle '{s.name}' "
                             f"(it is {-d[i]:.3g} m inside; tolerance {tol_m:g} m)")
    frame = lift_off_frame(scene, p0)
    if abs(frame.distance_m) > robot.leg_reach_m:
        raise InputError(fieldname, shown,
                         f"a point within the leg's reach (robot.leg_reach_m = {robot.leg_reach_m:g} m) "
                         f"of a surface; the nearest, '{frame.surface_name}', is {abs(frame.distance_m):.3g} m away")
    return frame


MIN_JUMP_M = 0.01  # the shortest jump [m]: a target this close to p0 is no jump (zero length)


def check_target(pf, cfg: "Config", fieldname="--target", p0=None):
    """pf must be a finite point within MAX_COORD_M, strictly below the anchor (Z < 0), in free
    space, and at least MIN_JUMP_M from the lift-off point ``p0`` (default: the config's)."""
    shown = [float(c) for c in pf]
    if len(shown) != 3 or not all(math.isfinite(c) and abs(c) <= MAX_COORD_M for c in shown):
        raise InputError(fieldname, shown, f"3 finite coordinates within +-{MAX_COORD_M:g} [m]")
    if shown[2] >= 0:
        raise InputError(fieldname, shown, "a target in free space below the anchor (Z < 0 m)")
    p0 = cfg.p0_m if p0 is None else p0
    if float(np.linalg.norm(np.asarray(shown) - np.asarray(p0, float))) < MIN_JUMP_M:
        raise InputError(fieldname, shown, f"a target at least {MIN_JUMP_M:g} m from the lift-off point "
                         f"p0 = {[float(c) for c in p0]}")
    reason = target_exclusion(cfg.scene, pf, [cfg.checks.wall_clearance_m]
                              + [cfg.checks.obstacle_clearance_m] * len(cfg.scene.obstacles),
                              cfg.checks.landing_tol_m)
    if reason:
        raise InputError(fieldname, shown, "a target in free space (in front of the wall, below "
                         "the anchor, outside every obstacle)", reason)


def _experiments(ex_list, p0, scene: Scene, robot: RobotParams, tol_m: float) -> tuple:
    """[[experiments]]: named jumps (name, p0_m (default: the config's), target_m)."""
    exps = []
    if not isinstance(ex_list, list):
        raise InputError("experiments", ex_list, "a list of tables [[experiments]]")
    for i, e in enumerate(ex_list):
        if not isinstance(e, dict):
            raise InputError(f"experiments[{i}]", e, "a table")
        _check_keys(f"experiments[{i}].", e, ("name", "p0_m", "target_m"))
        for k in ("name", "target_m"):
            if k not in e:
                raise InputError(f"experiments[{i}].{k}", "(missing)", "required")
        ep0 = _vec3(f"experiments[{i}].p0_m", e.get("p0_m", list(p0)))
        check_lift_off(ep0, scene, robot, f"experiments[{i}].p0_m", tol_m)
        exps.append(Experiment(str(e["name"]), ep0, _vec3(f"experiments[{i}].target_m", e["target_m"])))
    return tuple(exps)
