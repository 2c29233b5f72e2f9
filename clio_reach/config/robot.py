"""``[robot]``: the robot as data -- its mass and gravity (``mass_kg``, ``g_mps2``), a list of
``[[robot.anchors]]`` (position_m, fr_min_N, fr_max_N) and a ``[robot.leg]`` table (push, frame,
pulse, fu_max_N, tth_s, foot_offset_m, reach_m, impulse_max_Ns).

The older flat keys (``robot.fu_max_N``, ``robot.fr_max_N``, ``robot.tth_s``, ...: the
single-anchor shorthand) still parse into exactly the same robot (:data:`FLAT_KEYS` names the key
that replaces each; :func:`flat_robot_notice` is the one-line notice a config file that uses them
gets); a quantity given in both forms is refused.  One anchor at the origin with
``fr_min_N = 0`` *is* the shorthand: it parses to the same :class:`RobotParams` (``anchors = ()``),
so the same robot has one result hash whichever way it is written.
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
# the flat (deprecated) [robot] keys -> the key of the one robot syntax that replaces each
FLAT_KEYS = {**{field: f"robot.leg.{key}" for key, field in LEG_KEYS.items() if not field.startswith("ocp.")},
             "fr_max_N": "[[robot.anchors]] position_m = [0.0, 0.0, 0.0], fr_max_N"}
# [ocp] keys that belong to the robot: the leg's pulse
ROBOT_OCP_KEYS = {"impulse_model": "robot.leg.pulse"}


def flat_robot_keys(data) -> list[str]:
    """The deprecated spellings a config's parsed TOML ``data`` uses: its flat ``[robot]`` keys
    (``robot.fu_max_N``, ...), ``ocp.impulse_model`` (the leg's pulse) and a study of one of them
    (``sweep.study.parameter``), in file order."""
    robot, ocp, sweep = (data.get(k) if isinstance(data, dict) else None for k in ("robot", "ocp", "sweep"))
    used = [f"robot.{k}" for k in (robot if isinstance(robot, dict) else {}) if k in FLAT_KEYS]
    used += [f"ocp.{k}" for k in (ocp if isinstance(ocp, dict) else {}) if k in ROBOT_OCP_KEYS]
    study = sweep.get("study") if isinstance(sweep, dict) else None
    parameter = study.get("parameter") if isinstance(study, dict) else None
    section, _, key = parameter.partition(".") if isinstance(parameter, str) else ("", "", "")
    if key in {"robot": FLAT_KEYS, "ocp": ROBOT_OCP_KEYS}.get(section, ()) and parameter not in used:
        used.append(parameter)  # a study of a flat key: sweep.study.parameter = "robot.fu_max_N"
    return used


def flat_robot_notice(where: str, keys) -> str:
    """The one-line deprecation notice of a config ``where`` that uses the flat ``keys``."""
    replaced = "; ".join(f"{k} -> {FLAT_KEYS.get(k.removeprefix('robot.')) or ROBOT_OCP_KEYS[k.removeprefix('ocp.')]}"
                         for k in keys)
    return (f"{where}: the flat robot keys are deprecated (read as before, the same robot and result hash); "
            f"write them as {replaced} (docs/config.md, [robot])")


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


def canonical_robot(robot: RobotParams) -> RobotParams:
    """``robot`` with a single anchor at the origin and ``fr_min_N = 0`` written as the shorthand
    it equals (``anchors = ()``, ``fr_max_N`` its bound): one robot, one value, one hash."""
    if len(robot.anchors) == 1 and robot.anchors[0] == Anchor(fr_max_N=robot.anchors[0].fr_max_N):
        return dataclasses.replace(robot, anchors=(), fr_max_N=robot.anchors[0].fr_max_N)
    return robot


def _leg_table(table: dict, flat: dict) -> str | None:
    """Move ``[robot.leg]``'s keys into ``flat`` (RobotParams fields); the pulse, or None."""
    leg = table["leg"]
    if not isinstance(leg, dict):
        raise InputError("robot.leg", leg, "a table [robot.leg]")
    _check_keys("robot.leg.", leg, LEG_KEYS)
    pulse = None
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
    return pulse


def _robot_section(table) -> tuple[RobotParams, str | None]:
    """[robot]: ``mass_kg``, ``g_mps2``, ``[[robot.anchors]]`` and ``[robot.leg]`` (or the flat
    shorthand's keys: one anchor at the origin, Fr in [-fr_max_N, 0]; a key given in both the
    leg table and flat is an error, so is a flat fr_max_N beside anchors).  Returns the
    parameters (:func:`canonical_robot`) and the leg's pulse (None when not given; it sets
    ``ocp.impulse_model``)."""
    if not isinstance(table, dict):
        raise InputError("robot", table, "a table")
    flat = {k: v for k, v in table.items() if k not in ("anchors", "leg")}
    anchors = table.get("anchors")
    flat_keys = set(flat)
    pulse = _leg_table(table, flat) if "leg" in table else None
    try:
        robot = _dataclass_section("robot", flat, RobotParams)
    except InputError as exc:  # a [robot.leg] value: named as it is written
        leg = {f"robot.{field}": f"robot.leg.{key}" for key, field in LEG_KEYS.items() if field not in flat_keys}
        if exc.field in leg:
            raise InputError(leg[exc.field], exc.value, exc.allowed, exc.hint) from None
        raise
    if anchors is not None:
        if not isinstance(anchors, list) or not anchors:
            raise InputError("robot.anchors", anchors, "a non-empty list of tables [[robot.anchors]]")
        if "fr_max_N" in flat:
            raise InputError("robot.fr_max_N", flat["fr_max_N"],
                             "no flat fr_max_N beside [[robot.anchors]] (give each anchor its fr_max_N)")
        parsed = tuple(_anchor(i, a) for i, a in enumerate(anchors))
        # fr_max_N: the largest rope bound (what the plots draw as -Fr,max)
        robot = dataclasses.replace(robot, anchors=parsed, fr_max_N=max(a.fr_max_N for a in parsed))
    return canonical_robot(robot), pulse
