"""``[robot]``: flat :class:`~clio_reach.physics.model.RobotParams` keys, or a list of
``[[robot.anchors]]`` (position_m, fr_min_N, fr_max_N) and a ``[robot.leg]`` table (push, frame,
pulse, fu_max_N, tth_s, foot_offset_m, reach_m, impulse_max_Ns).
"""

from __future__ import annotations

import dataclasses

from ..errors import InputError
from ..jump.ocp import IMPULSE_MODELS
from ..physics.model import Anchor, RobotParams
from .values import _BOUNDS, _bounded, _check_keys, _dataclass_section, _number, _vec3

# [robot.leg] key -> (RobotParams field, or "ocp.impulse_model" for the pulse)
LEG_KEYS = {"push": "push", "frame": "push_frame", "pulse": "ocp.impulse_model", "fu_max_N": "fu_max_N",
            "tth_s": "tth_s", "foot_offset_m": "foot_offset_m", "reach_m": "leg_reach_m",
            "impulse_max_Ns": "impulse_max_Ns"}
_ANCHOR_KEYS = ("position_m", "fr_min_N", "fr_max_N")


def _anchor(i: int, table) -> Anchor:
    fname = f"robot.anchors[{i}]"
    if not isinstance(table, dict):
        raise InputError(fname, table, "a table [[robot.anchors]] with position_m, fr_min_N, fr_max_N")
    _check_keys(fname + ".", table, _ANCHOR_KEYS)
    if "position_m" not in table:
        raise InputError(f"{fname}.position_m", "(missing)", "the anchor's position, a list of 3 numbers [m]")
    pos = _vec3(f"{fname}.position_m", table["position_m"])
    fr_min = float(_number(f"{fname}.fr_min_N", table.get("fr_min_N", 0.0)))
    fr_max = float(_number(f"{fname}.fr_max_N", table.get("fr_max_N", 200.0)))
    _bounded(f"{fname}.fr_max_N", fr_max, *_BOUNDS["fr_max_N"], "N")
    if fr_min < 0 or fr_min >= fr_max:
        raise InputError(f"{fname}.fr_min_N", fr_min, f"a number >= 0 and < fr_max_N = {fr_max:g} [N]")
    return Anchor(position_m=pos, fr_min_N=fr_min, fr_max_N=fr_max)


def _robot_section(table) -> tuple[RobotParams, str | None]:
    """[robot]: flat RobotParams keys (the single-anchor shorthand: one anchor at the origin,
    Fr in [-fr_max_N, 0]), or ``[[robot.anchors]]`` and ``[robot.leg]`` (a key given in both
    the leg table and flat is an error).  Returns the parameters and the leg's pulse (None when
    not given; it sets ``ocp.impulse_model``)."""
    if not isinstance(table, dict):
        raise InputError("robot", table, "a table")
    flat = {k: v for k, v in table.items() if k not in ("anchors", "leg")}
    anchors = table.get("anchors")
    pulse = None
    if "leg" in table:
        leg = table["leg"]
        if not isinstance(leg, dict):
            raise InputError("robot.leg", leg, "a table [robot.leg]")
        _check_keys("robot.leg.", leg, LEG_KEYS)
        for key, value in leg.items():
            target = LEG_KEYS[key]
            if target == "ocp.impulse_model":
                if value not in IMPULSE_MODELS:
                    raise InputError("robot.leg.pulse", value, " or ".join(repr(c) for c in IMPULSE_MODELS))
                pulse = value
                continue
            if target in flat:
                raise InputError(f"robot.{target}", flat[target], f"one of robot.{target} and robot.leg.{key}")
            flat[target] = value
    robot = _dataclass_section("robot", flat, RobotParams)
    if anchors is not None:
        if not isinstance(anchors, list) or not anchors:
            raise InputError("robot.anchors", anchors, "a non-empty list of tables [[robot.anchors]]")
        if "fr_max_N" in flat:
            raise InputError("robot.fr_max_N", flat["fr_max_N"],
                             "no flat fr_max_N beside [[robot.anchors]] (give each anchor its fr_max_N)")
        parsed = tuple(_anchor(i, a) for i, a in enumerate(anchors))
        # fr_max_N: the largest rope bound (what the plots draw as -Fr,max)
        robot = dataclasses.replace(robot, anchors=parsed, fr_max_N=max(a.fr_max_N for a in parsed))
    return robot, pulse
