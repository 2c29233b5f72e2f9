"""The check of a plan dict (the keys of ``solve --json``) before it is replayed or drawn.

One check serves ``validate`` (simplified and full-body replays) and ``plot jump``: every value
is of the right type (a JSON number, not a string such as ``"1.6"``; a list of three numbers,
not nested lists), finite and within bounds that keep a replay short (``tf_s`` at most
``MAX_TF_S``, ``fr_N`` at most ``MAX_CONTROLS`` values, ``fr_ropes_N`` one list as long as
``fr_N`` per rope, the pulse one of the leg's, the path at most ``MAX_NODES`` nodes), and
a plan file is at most ``MAX_PLAN_BYTES``.  Every violation is an
:class:`~clio_reach.errors.InputError` naming the key (exit code 2).  Only numpy is imported.
"""

from __future__ import annotations

import json
import math
import numbers
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..physics.leg import PULSES, PUSH_FRAMES

PLAN_KEYS = ("p0_m", "target_m", "normal", "tangent", "fun_N", "fut_N", "fr_N", "tf_s", "tth_s", "mass_kg")
PATH_KEYS = ("mu", "path_t_s", "path_m")   # also needed to draw a plan
IMPULSE_MODELS = PULSES     # the leg's pulses: dirac, gaussian, gaussian_fraction, box
MAX_ROPES = 16
MAX_TF_S = 60.0           # the longest jump [s] (the OCP's tf bound is at most 60 s too)
MAX_TTH_S = 1.0           # the longest thrust [s]
MAX_MASS_KG = 1000.0
MAX_FORCE_N = 1e6
MAX_COORD_M = 1000.0
MAX_MU = 10.0
MAX_CONTROLS = 10000      # values of fr_N
MAX_NODES = 100000        # nodes of the planned path
MAX_PLAN_BYTES = 50_000_000
MAX_PATCH_M = 10.0        # a landing patch's side [m] (as [sweep.surface_grid] patch_m)
MIN_JUMP_M = 0.01         # p0 and the target closer than this: no jump to replay


def _is_real(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _as_list(v):
    """Lists as they come from JSON; tuples and numpy arrays (plans built in code) alike."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, tuple):
        return [_as_list(x) for x in v]
    if isinstance(v, list) and any(isinstance(x, (tuple, np.ndarray)) for x in v):
        return [_as_list(x) for x in v]
    return v


def _real(key, v, lo=-math.inf, hi=math.inf, lo_strict=False, unit=""):
    if not _is_real(v):
        raise InputError(f"plan.{key}", v, "a JSON number" + (f" [{unit}]" if unit else ""))
    v = float(v)
    if not math.isfinite(v):
        raise InputError(f"plan.{key}", v, "a finite number")
    if (v <= lo if lo_strict else v < lo) or v > hi:
        u = f" [{unit}]" if unit else ""
        raise InputError(f"plan.{key}", v, f"a number {'>' if lo_strict else '>='} {lo:g} and <= {hi:g}{u}")
    return v


def _short(v):
    """A value for a message: long lists are summarised."""
    if isinstance(v, list) and len(v) > 6:
        return f"a list of {len(v)} values"
    return v


def _numbers(key, v, n_min=1, n_max=MAX_CONTROLS, bound=MAX_FORCE_N, unit="") -> np.ndarray:
    v = _as_list(v)
    if not isinstance(v, list) or not n_min <= len(v) <= n_max:
        raise InputError(f"plan.{key}", _short(v), f"a list of {n_min} to {n_max} numbers" + (f" [{unit}]" if unit else ""))
    for i, x in enumerate(v):
        if not _is_real(x) or not math.isfinite(x) or abs(x) > bound:
            raise InputError(f"plan.{key}[{i}]", x, f"a finite number within +-{bound:g}" + (f" [{unit}]" if unit else ""))
    return np.asarray(v, float)


def _vec3(key, v, bound=MAX_COORD_M) -> np.ndarray:
    v = _as_list(v)
    if not isinstance(v, list) or len(v) != 3:
        raise InputError(f"plan.{key}", _short(v), "a list of 3 numbers")
    return _numbers(key, v, 3, 3, bound)


def _points(key, v, n, bound) -> np.ndarray:
    v = _as_list(v)
    if not isinstance(v, list) or len(v) != n:
        raise InputError(f"plan.{key}", _short(v), f"a list of {n} points (one per path_t_s), 3 numbers each")
    for i, row in enumerate(v):
        if not isinstance(row, list) or len(row) != 3:
            raise InputError(f"plan.{key}[{i}]", _short(row), "a list of 3 numbers")
    if not all(_is_real(x) and math.isfinite(x) and abs(x) <= bound for row in v for x in row):
        raise InputError(f"plan.{key}", "a non-numeric, non-finite or huge value", f"finite numbers within +-{bound:g}")
    return np.asarray(v, float)


def check_plan(plan, need_path: bool = False, need_jump: bool = False) -> dict:
    """A normalised copy of ``plan`` (vectors and ``fr_N`` as numpy arrays, numbers as floats);
    ``need_path``: also the keys that drawing needs (``mu``, ``path_t_s``, ``path_m``);
    ``need_jump``: the target at least ``MIN_JUMP_M`` from p0 (a user's plan, whose error is
    reported per jump length; a drop from p0, as tests replay, is no jump)."""
    if not isinstance(plan, dict):
        raise InputError("plan", type(plan).__name__, "a JSON object with the keys of 'solve --json'")
    keys = PLAN_KEYS + (PATH_KEYS if need_path else ())
    missing = [k for k in keys if k not in plan]
    if missing:
        raise InputError("plan", f"missing {', '.join(missing)}", "a plan with " + ", ".join(keys))
    out = dict(plan)
    for k in ("p0_m", "target_m"):
        out[k] = _vec3(k, plan[k])
    for k in ("normal", "tangent"):
        out[k] = _vec3(k, plan[k], bound=2.0)
        if abs(np.linalg.norm(out[k]) - 1.0) > 1e-6:
            raise InputError(f"plan.{k}", plan[k], "a unit vector")
    out["fun_N"] = _real("fun_N", plan["fun_N"], 0.0, MAX_FORCE_N, unit="N (the foot can only push)")
    out["fut_N"] = _real("fut_N", plan["fut_N"], -MAX_FORCE_N, MAX_FORCE_N, unit="N")
    out["tf_s"] = _real("tf_s", plan["tf_s"], 0.0, MAX_TF_S, lo_strict=True, unit="s")
    out["tth_s"] = _real("tth_s", plan["tth_s"], 0.0, MAX_TTH_S, lo_strict=True, unit="s")
    out["mass_kg"] = _real("mass_kg", plan["mass_kg"], 0.0, MAX_MASS_KG, lo_strict=True, unit="kg")
    out["fr_N"] = _numbers("fr_N", plan["fr_N"], unit="N")
    if out["tth_s"] >= out["tf_s"]:
        raise InputError("plan.tth_s", out["tth_s"], f"a thrust shorter than the jump (tf = {out['tf_s']:g} s)")
    out["impulse_model"] = plan.get("impulse_model", "dirac")
    if out["impulse_model"] not in IMPULSE_MODELS:
        raise InputError("plan.impulse_model", out["impulse_model"], " or ".join(repr(m) for m in IMPULSE_MODELS))
    if plan.get("fub_N") is not None:
        out["fub_N"] = _real("fub_N", plan["fub_N"], -MAX_FORCE_N, MAX_FORCE_N, unit="N")
    if plan.get("push_frame") is not None and plan["push_frame"] not in PUSH_FRAMES:
        raise InputError("plan.push_frame", plan["push_frame"], " or ".join(repr(f) for f in PUSH_FRAMES))
    if plan.get("fr_ropes_N") is not None:
        ropes = _as_list(plan["fr_ropes_N"])
        if not isinstance(ropes, list) or not 1 <= len(ropes) <= MAX_ROPES:
            raise InputError("plan.fr_ropes_N", _short(ropes), f"a list of 1 to {MAX_ROPES} ropes' Fr lists [N]")
        n = out["fr_N"].size
        out["fr_ropes_N"] = [_numbers(f"fr_ropes_N[{k}]", r, n, n, unit="N (as many as fr_N)")
                             for k, r in enumerate(ropes)]
    if plan.get("t_controls_s") is not None and _as_list(plan["t_controls_s"]) != []:  # [] : no plan, the equal grid
        n = out["fr_N"].size + 1
        t = _numbers("t_controls_s", plan["t_controls_s"], n, n, MAX_TF_S, "s (one more than fr_N)")
        if t[0] != 0.0 or np.any(np.diff(t) <= 0) or abs(t[-1] - out["tf_s"]) > 1e-9 * out["tf_s"]:
            raise InputError("plan.t_controls_s", _short(plan["t_controls_s"]),
                             f"increasing times [s] from 0 to tf = {out['tf_s']:g} s")
        out["t_controls_s"] = t
    if "mu" in plan and plan["mu"] is not None:
        out["mu"] = _real("mu", plan["mu"], 0.0, MAX_MU)
    jump = float(np.linalg.norm(out["target_m"] - out["p0_m"]))
    if need_jump and jump < MIN_JUMP_M:
        raise InputError("plan.target_m", plan["target_m"], f"a target at least {MIN_JUMP_M:g} m from p0_m "
                         f"(this plan's jump is {jump:.3g} m long)")
    if plan.get("landing_m") is not None:
        out["landing_m"] = _vec3("landing_m", plan["landing_m"])
    if plan.get("patch_m") is not None:
        out["patch_m"] = _real("patch_m", plan["patch_m"], 0.0, MAX_PATCH_M, unit="m")
    if plan.get("patch") is not None:
        out["patch"] = _patch(plan["patch"])
    if plan.get("foot_offset_m") is not None:
        out["foot_offset_m"] = _real("foot_offset_m", plan["foot_offset_m"], 0.0, 10.0, unit="m")
    if "thresholds_m" in plan and plan["thresholds_m"] is not None:
        _numbers("thresholds_m", plan["thresholds_m"], 1, 1000, MAX_COORD_M, "m")
    if need_path or plan.get("path_t_s") is not None:
        t = _numbers("path_t_s", plan.get("path_t_s"), 2, MAX_NODES, MAX_TF_S, "s")
        if np.any(np.diff(t) < 0):
            raise InputError("plan.path_t_s", _short(plan["path_t_s"]), "non-decreasing times [s]")
        out["path_m"] = _points("path_m", plan.get("path_m"), t.size, MAX_COORD_M)
        if plan.get("path_v_mps") is not None:
            _points("path_v_mps", plan["path_v_mps"], t.size, 1e4)
    return out


def equal_controls_s(tf_s: float, n_intervals: int) -> np.ndarray:
    """The boundaries [s] of N equal control intervals of [0, tf]: the grid of a plan that does
    not carry its own (``t_controls_s``; plans made before the push of a box or gaussian pulse
    had its own control interval, and the dirac and gaussian_fraction plans)."""
    return np.linspace(0.0, tf_s, n_intervals + 1)


def plan_controls_s(plan: dict) -> np.ndarray:
    """The boundaries [s] of the plan's control intervals (fr_N[k] acts on [t_k, t_k+1]): its
    ``t_controls_s`` (the OCP's grid, :func:`clio_reach.jump.ocp.control_times_s`), or N
    equal intervals of [0, tf] (N = len(fr_N)) for a plan without them (one made before plans
    carried them, when every grid was that)."""
    n = len(plan["fr_N"])
    t = plan.get("t_controls_s")
    if t is not None and len(t) > 0:
        t = np.asarray(t, float).reshape(-1)
        if len(t) != n + 1:
            raise ValueError(f"t_controls_s has {len(t)} times for {n} controls (fr_N): {n + 1} expected")
        return t
    return equal_controls_s(float(plan["tf_s"]), n)


def _patch(v) -> dict:
    """The landing patch of a plan (``solve --json``'s ``patch``: side_m, foot_tol_m, standoff_m,
    surface), checked as the config checks ``[sweep.surface_grid]``'s patch fields."""
    keys = ("side_m", "foot_tol_m", "standoff_m", "surface")
    if not isinstance(v, dict) or set(v) != set(keys):
        raise InputError("plan.patch", _short(v), "null or an object with " + ", ".join(keys))
    if not isinstance(v["surface"], str):
        raise InputError("plan.patch.surface", v["surface"], "the name of a surface of the scene")
    return {"side_m": _real("patch.side_m", v["side_m"], 0.0, MAX_PATCH_M, unit="m"),
            "foot_tol_m": _real("patch.foot_tol_m", v["foot_tol_m"], 0.0, 1.0, lo_strict=True, unit="m"),
            "standoff_m": _real("patch.standoff_m", v["standoff_m"], 0.0, MAX_COORD_M, unit="m"),
            "surface": v["surface"]}


def check_ropes(plan: dict, params, fieldname: str = "--config") -> None:
    """InputError when the plan's ropes (``fr_ropes_N``; one rope without it) are not the
    robot's (``params.ropes``): a two-rope plan replayed by a one-rope robot lands metres off."""
    ropes = plan.get("fr_ropes_N")
    k = 1 if ropes is None else len(ropes)
    if k != len(params.ropes):
        raise InputError(fieldname, f"a robot with {len(params.ropes)} rope(s)",
                         f"the robot the plan was made for ({k} rope(s), one Fr profile each): "
                         "give its config")


def check_foot_offset(plan: dict, params, fieldname: str = "--config") -> None:
    """InputError when the plan's foot offset (``foot_offset_m``, absent: not recorded) is not the
    robot's: its landing's foot point, which a landing patch judges, would be another."""
    r = plan.get("foot_offset_m")
    if r is not None and float(r) != float(params.foot_offset_m):
        raise InputError(fieldname, f"a robot with robot.foot_offset_m = {params.foot_offset_m:g} m",
                         f"the robot the plan was made for (foot_offset_m = {float(r):g} m): give its config")


def read_plan_json(path, fieldname: str = "PLAN.json"):
    """The JSON value of a plan file (an object, a list, or JSON lines as a list), bounded in
    size and nesting; InputError for anything unreadable."""
    path = Path(path)
    if not path.is_file():
        raise InputError(fieldname, str(path), "an existing plan file written by solve --json")
    size = path.stat().st_size
    if size > MAX_PLAN_BYTES:
        raise InputError(fieldname, str(path), f"a plan file of at most {MAX_PLAN_BYTES // 1_000_000} MB "
                         f"(this one has {size / 1e6:.0f} MB)")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(fieldname, str(path), "a readable UTF-8 JSON file", exc.__class__.__name__) from None
    try:
        return json.loads(text)
    except RecursionError:
        raise InputError(fieldname, str(path), "a plan as printed by solve --json", "nested too deeply") from None
    except json.JSONDecodeError as exc:
        try:  # JSON lines: one plan per line
            return [json.loads(line) for line in text.splitlines() if line.strip()]
        except RecursionError:
            raise InputError(fieldname, str(path), "a plan as printed by solve --json", "nested too deeply") from None
        except json.JSONDecodeError:
            raise InputError(fieldname, str(path), "a JSON plan written by solve --json", str(exc)) from None
