"""``[sweep.study]``: one sweep per value of any config field, parsed and checked here
(:class:`Study`, :func:`parse_study`); running and reading a study is
:mod:`clio_reach.sweeps.study`'s.

Paths are dotted keys with ``[i]`` list indices into the config's TOML (``robot.fr_max_N``,
``robot.mass_kg``, ``robot.leg.fu_max_N``, ``ocp.n_intervals``, ``jump.p0_m[2]``); named
parameters: ``ropes`` (the first k of ``[[robot.anchors]]``).  Every value's config is parsed
once, by :func:`~clio_reach.config.load.parse_config`, and kept in :attr:`Study.variants` with
its own TOML text (:func:`to_toml`, what the workers parse).
"""

from __future__ import annotations

import copy
import json
import math
import re
from dataclasses import dataclass, field

from ..errors import InputError
from ..keys import key_round

MAX_STUDY_VALUES = 100
NAMED = {"ropes": "the number of ropes: the first k of [[robot.anchors]]"}
# sections a study may change (sweep, name and experiments describe the study itself)
STUDY_SECTIONS = ("robot", "ocp", "weights", "checks", "scene", "jump", "sweep")
PATH_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\[\d+\])*(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+\])*)*$")
# sweep fields a study may not change: they describe the study itself or its grid
STUDY_FIXED_SWEEP = ("study", "mu", "grid", "surface_grid", "grow")
# the columns of a dataset's rows (clio_reach.sweeps.dataset.COLUMNS) a study column may not
# take: the study's value is a float64 column of its datasets' files, beside these
TAKEN_COLUMNS = (
    "mu", "x_m", "y_m", "z_m", "status", "reason", "solver_status", "iterations", "attempts", "warm_start",
    "solve_time_s", "tf_s", "fun_N", "fut_N", "kf_J", "winch_energy_J", "winch_motor_J", "winch_brake_J",
    "winch_effort", "final_error_m", "miss_distance_m", "min_clearance_m", "plan_source", "miss_source",
    "fr_N", "impulse_model", "tth_s", "mass_kg", "p0_m", "normal", "tangent", "mirrored", "config_hash",
    "clio_reach_version", "casadi_version", "fub_N", "push_frame", "fr_ropes_N", "winch_energy_ropes_J",
    "winch_motor_ropes_J", "winch_brake_ropes_J", "winch_effort_ropes", "patch_m", "land_x_m", "land_y_m",
    "land_z_m", "refine_level", "t_controls_s", "p0_x_m", "p0_y_m", "p0_z_m", "sol_w", "sol_lam_x", "sol_lam_g")
COLUMN_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")


@dataclass(frozen=True)
class Study:
    """``[sweep.study]``: the config field ``parameter`` (a path or a named parameter), its
    ``values`` (in run order), the ``column`` that holds the value in the study's rows and
    ``variants``: (value, :class:`~clio_reach.config.Config`) of every value, parsed once."""

    parameter: str
    values: tuple
    column: str
    variants: tuple = field(default=(), compare=False, repr=False)

    def folder(self, value) -> str:
        """The value's dataset folder name, ``<column>_<value>``: not a Hive ``column=value``
        name, since the value is a column of the dataset's files (a reader that sees a column
        both in the files and in the folder names refuses the dataset), as ``mu_<value>`` is."""
        return f"{self.column}_{value_text(value)}"


def value_text(value) -> str:
    """A study value as its folder names it (rounded as a target's key, :mod:`clio_reach.keys`)."""
    if isinstance(value, int):
        return str(value)
    return repr(key_round(value))


def parse_path(parameter: str, fieldname: str = "sweep.study.parameter") -> list:
    """``"robot.anchors[1].position_m[1]"`` -> ``["robot", "anchors", 1, "position_m", 1]``."""
    allowed = (f"a config field as a path, e.g. robot.leg.fu_max_N or robot.anchors[1].position_m[1], "
               f"in {', '.join(STUDY_SECTIONS)}; or one of: {', '.join(NAMED)}")
    if not isinstance(parameter, str) or not PATH_RE.match(parameter):
        raise InputError(fieldname, parameter, allowed)
    steps = []
    for part in parameter.split("."):
        key, *idx = re.split(r"\[", part)
        steps.append(key)
        steps.extend(int(i.rstrip("]")) for i in idx)
    if parameter not in NAMED and (steps[0] not in STUDY_SECTIONS or len(steps) < 2):
        raise InputError(fieldname, parameter, allowed)
    if steps[0] == "sweep" and steps[1] in STUDY_FIXED_SWEEP:
        raise InputError(fieldname, parameter, allowed + "; not " + ", ".join(f"sweep.{k}" for k in STUDY_FIXED_SWEEP)
                         + " (they describe the study)")
    return steps


def default_column(parameter: str) -> str:
    """The study column of ``parameter`` when ``name`` is not given: the field's last key
    (``robot.fr_max_N`` -> ``fr_max_N``), the path's keys joined by ``_`` when deeper
    (``robot.anchors[1].position_m[1]`` -> ``anchors_1_position_m_1``), prefixed with ``study_``
    when a dataset column has that name (``robot.mass_kg`` -> ``study_mass_kg``)."""
    if parameter in NAMED:
        return parameter
    steps = parse_path(parameter)
    name = str(steps[-1]) if len(steps) == 2 else re.sub(r"\W+", "_", parameter.split(".", 1)[1]).strip("_")
    return "study_" + name if name in TAKEN_COLUMNS else name


def parse_study(table, data: dict) -> Study:
    """The ``[sweep.study]`` table of the config ``data`` (the parsed TOML), without its
    variants (:func:`~clio_reach.config.load.parse_config` parses those)."""
    f = "sweep.study"
    if not isinstance(table, dict):
        raise InputError(f, table, "a table with parameter, values and optionally name")
    unknown = sorted(set(table) - {"parameter", "values", "name"})
    if unknown:
        raise InputError(f"{f}.{unknown[0]}", table[unknown[0]], "one of parameter, values, name")
    if "parameter" not in table:
        raise InputError(f"{f}.parameter", "(missing)", "a config field, e.g. robot.leg.fu_max_N")
    parameter = table["parameter"]
    parse_path(parameter)
    values = table.get("values")
    if not isinstance(values, list) or not values or len(values) > MAX_STUDY_VALUES:
        raise InputError(f"{f}.values", values, f"a list of 1 to {MAX_STUDY_VALUES} numbers")
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{f}.values[{i}]", v, "a finite number")
    if len({value_text(v) for v in values}) != len(values):
        raise InputError(f"{f}.values", values, "distinct values (to 1e-6)")
    column = table.get("name", default_column(parameter))
    if not isinstance(column, str) or not COLUMN_RE.fullmatch(column) or column in TAKEN_COLUMNS:
        raise InputError(f"{f}.name", column, "a column name of letters, digits and _ that no dataset "
                         "column has (not mu, x_m, y_m, z_m, status, mass_kg, tth_s, ...)")
    return Study(parameter, tuple(values), column)


def variant_data(data: dict, study: Study, value, fieldname: str = "sweep.study.values") -> dict:
    """A copy of the config ``data`` with the study's field set to ``value`` and without the
    study table (an ordinary config of one sweep)."""
    out = copy.deepcopy(data)
    out["sweep"].pop("study", None)
    if study.parameter == "ropes":
        anchors = out.get("robot", {}).get("anchors")
        if not isinstance(anchors, list) or not anchors:
            raise InputError("sweep.study.parameter", "ropes", "a study of a robot with [[robot.anchors]]")
        if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= len(anchors):
            raise InputError(fieldname, value, f"an integer from 1 to {len(anchors)} (the anchors listed)")
        out["robot"]["anchors"] = anchors[:value]
        return out
    steps = parse_path(study.parameter)
    node, where = out, steps[0]
    for step, nxt in zip(steps[:-1], steps[1:]):
        if isinstance(step, int):
            ok = isinstance(node, list) and step < len(node)
        else:
            ok = isinstance(node, dict)
            if ok and step not in node and not isinstance(nxt, int):
                node[step] = {}  # a table the config leaves at its defaults
            ok = ok and step in node
        if not ok:
            raise InputError("sweep.study.parameter", study.parameter,
                             f"a field of this config ({where} is not in it)")
        node = node[step]
        where += f"[{nxt}]" if isinstance(nxt, int) else f".{nxt}"
    last = steps[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise InputError("sweep.study.parameter", study.parameter, f"a field of this config ({where} is not in it)")
    elif not isinstance(node, dict):
        raise InputError("sweep.study.parameter", study.parameter, f"a field of this config ({where} is not a table)")
    old = node[last] if isinstance(last, int) or last in node else None
    if isinstance(old, (dict, list)) or isinstance(old, str):
        raise InputError("sweep.study.parameter", study.parameter, "a numeric field (not a table, list or string)")
    node[last] = float(value) if isinstance(old, float) else value
    return out


def variant_text(name: str, study: Study, value, data: dict) -> str:
    """The TOML text of one value's config (what its dataset records and the workers parse)."""
    return (f"# {name}: the study {study.parameter} = {value!r} (made from the config below by "
            f"clio_reach.sweeps.study)\n" + to_toml(data))


# --- a TOML writer for the parsed config (tables, arrays of tables, numbers, strings, bools) ---

def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if not isinstance(v, float) or math.isfinite(v) else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_scalar(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def to_toml(data: dict, prefix: str = "") -> str:
    """TOML text of ``data`` (what :mod:`tomllib` reads back as ``data``)."""
    lines, tables = [], []
    for k, v in data.items():
        key = json.dumps(k)
        if isinstance(v, dict):
            tables.append((f"{prefix}{key}", v, False))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            tables.extend((f"{prefix}{key}", x, True) for x in v)
        else:
            lines.append(f"{key} = {_scalar(v)}")
    for name, t, array in tables:
        lines.append(f"\n[[{name}]]" if array else f"\n[{name}]")
        lines.append(to_toml(t, name + ".").strip("\n"))
    return "\n".join(x for x in lines if x != "") + "\n"
