"""The checks of single values of a config (and of the command line's options): numbers within
their bounds, coordinates, keys with a "did you mean", a section read into a settings dataclass
(:func:`_dataclass_section`), a config's name, a friction coefficient, a number of workers.
Every bad value raises :class:`~clio_reach.errors.InputError` naming the field.
"""

from __future__ import annotations

import dataclasses
import difflib
import math

from ..errors import InputError
from ..jump.ocp import EFFORT_TIMES, IMPULSE_MODELS, KINETIC_COSTS, OBJECTIVES, SOLVERS, TRANSCRIPTIONS
from ..physics.leg import PUSH_DIMS, PUSH_FRAMES

# Bounds of every numeric field, by key: (lowest, is the lowest excluded?, highest).  A field
# not listed here (e.g. one a new section adds) gets the generic bounds below, so no number can
# be unbounded: 1e308 as a mass or a time limit is refused, not carried into a sweep.
_BOUNDS = {
    # robot (Table I ranges widened by orders of magnitude; the lowest: a meaningful robot, so
    # that 1e-300 kg or N is refused rather than turned into a dataset of errors)
    "mass_kg": (0.01, False, 1000.0), "fu_max_N": (0.01, False, 1e5), "fr_max_N": (0.01, False, 1e5),
    "tth_s": (1e-4, False, 1.0), "g_mps2": (0.01, False, 100.0), "leg_reach_m": (1e-3, False, 10.0),
    "foot_offset_m": (0.0, False, 10.0), "impulse_max_Ns": (0.0, False, 1e5),  # 0: no offset, no cap
    # ocp (times: at least a millisecond of flight, 10 ms of a solver's time)
    "tf_min_s": (1e-3, False, 60.0), "tf_max_s": (1e-3, False, 60.0), "max_cpu_time_s": (0.01, False, 3600.0),
    "tol": (1e-16, False, 1.0),
    "l_min_m": (1e-3, False, 1000.0), "anchor_margin_m": (0.0, False, 10.0),
    "mid_jump_clearance_m": (0.0, False, 100.0), "terminal_tol_m": (0.0, False, 10.0),  # 0: off
    # weights
    "w_t": (0.0, False, 1e6), "w_E": (0.0, False, 1e6), "w_Fr": (0.0, False, 1e6), "w_dFr": (0.0, False, 1e6),
    # checks (tolerances: at least a nanometre, far below any replay's error)
    "verify_tol_m": (1e-9, False, 10.0), "violation_tol_m": (1e-9, False, 10.0), "miss_tol_m": (1e-9, False, 10.0),
    "wall_clearance_m": (0.0, False, 10.0), "obstacle_clearance_m": (0.0, False, 10.0),
    "landing_tol_m": (0.0, False, 10.0), "landing_radius_m": (1e-4, False, 10.0),
}
FLOAT_BOUND = 1e6        # |value| of a float field without its own bounds
_INT_BOUNDS = {"n_intervals": (2, 1000), "degree": (1, 9), "substeps": (1, 20), "thrust_intervals": (1, 100),
               "max_iter": (1, 100000)}  # CasADi's Legendre collocation points exist for degrees 1..9
INT_BOUND = 1000000      # an integer field without its own bounds: 0 .. INT_BOUND
MAX_COORD_M = 1000.0     # |coordinate| of a point (p0, targets, grid values, obstacle apex) [m]
MAX_MU = 10.0            # the largest friction coefficient
MAX_JOBS_PER_CORE = 4    # --jobs / sweep.jobs at most this many times the cores
NAME_RE = r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}"  # a config's name: one folder name under results/
_CHOICES = {"impulse_model": IMPULSE_MODELS, "transcription": TRANSCRIPTIONS,
            "solver": SOLVERS, "compiled": (True, False, "cached"),
            "push": PUSH_DIMS, "push_frame": PUSH_FRAMES, "kinetic": KINETIC_COSTS, "effort_time": EFFORT_TIMES,
            "objective": OBJECTIVES}


def _toml_text(value) -> str:
    """A choice as a message shows it: true / false as TOML writes them, strings quoted."""
    return ("true" if value else "false") if isinstance(value, bool) else repr(value)


def _suggest(key, allowed):
    m = difflib.get_close_matches(key, list(allowed), n=1)
    return f"did you mean '{m[0]}'?" if m else ""


def _check_keys(section: str, table: dict, allowed):
    for key in table:
        if key not in allowed:
            raise InputError(f"{section}{key}" if section else key, "(unknown key)",
                             ", ".join(sorted(allowed)), _suggest(key, allowed))


def _number(fieldname: str, value, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(fieldname, value, "an integer" if integer else "a number")
    if integer and not isinstance(value, int):
        raise InputError(fieldname, value, "an integer")
    if not math.isfinite(value):
        raise InputError(fieldname, value, "a finite number")
    return value


def _bounded(fieldname: str, value, lo, lo_strict: bool, hi, unit: str = ""):
    """``value`` (already a finite number) within [lo, hi] (lo excluded when ``lo_strict``)."""
    u = f" [{unit}]" if unit else ""
    if (value <= lo if lo_strict else value < lo) or value > hi:
        raise InputError(fieldname, value, f"a number {'>' if lo_strict else '>='} {lo:g} and <= {hi:g}{u}")
    return value


def _unit(key: str) -> str:
    for suffix, unit in (("_kg", "kg"), ("_N", "N"), ("_s", "s"), ("_mps2", "m/s^2"), ("_m2", "m^2"), ("_m", "m")):
        if key.endswith(suffix):
            return unit
    return ""


def _vec3(fieldname: str, value):
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise InputError(fieldname, value, "a list of 3 numbers [m]")
    return tuple(_coord(f"{fieldname}[{i}]", v) for i, v in enumerate(value))


def _coord(fieldname: str, v) -> float:
    """A coordinate [m]: a finite number within +-MAX_COORD_M."""
    v = float(_number(fieldname, v))
    if abs(v) > MAX_COORD_M:
        raise InputError(fieldname, v, f"a coordinate from {-MAX_COORD_M:g} to {MAX_COORD_M:g} [m]")
    return v


def _dataclass_section(section: str, table, cls):
    if not isinstance(table, dict):
        raise InputError(section, table, "a table")
    names = {f.name: f for f in dataclasses.fields(cls)}
    _check_keys(section + ".", table, names)
    kwargs = {}
    for key, value in table.items():
        fname = f"{section}.{key}"
        default = names[key].default
        if key in _CHOICES:
            # by type too: 1 == True, but compiled = 1 is not compiled = true
            if not any(type(value) is type(c) and value == c for c in _CHOICES[key]):
                raise InputError(fname, value, " or ".join(_toml_text(c) for c in _CHOICES[key]))
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise InputError(fname, value, "true or false")
        elif isinstance(default, int):
            value = _number(fname, value, integer=True)
            lo, hi = _INT_BOUNDS.get(key, (0, INT_BOUND))
            if not lo <= value <= hi:
                raise InputError(fname, value, f"an integer from {lo} to {hi}")
        elif isinstance(default, float):
            value = float(_number(fname, value))
            _bounded(fname, value, *_BOUNDS.get(key, (-FLOAT_BOUND, False, FLOAT_BOUND)), _unit(key))
        elif isinstance(default, str) and not isinstance(value, str):
            raise InputError(fname, value, "a string")
        kwargs[key] = value
    return cls(**kwargs)


def _required_numbers(fieldname: str, table: dict, keys) -> tuple:
    """The values [m] of exactly the keys ``keys`` of a table, each a finite number."""
    _check_keys(fieldname + ".", table, keys)
    for k in keys:
        if k not in table:
            raise InputError(f"{fieldname}.{k}", "(missing)", "a number [m]")
    return tuple(float(_number(f"{fieldname}.{k}", table[k])) for k in keys)


def check_name(name, fieldname="name") -> str:
    """A config's name names its results folder (results/<name>): a name, never a path."""
    import re

    if not isinstance(name, str) or not re.fullmatch(NAME_RE, name) or set(name) <= {"."}:
        raise InputError(fieldname, name, "a name of 1 to 100 letters, digits and _ . + - (not a path), "
                         "starting with a letter, a digit or _")
    return name


def check_mu(mu, fieldname="--mu") -> float:
    if isinstance(mu, bool) or not isinstance(mu, (int, float)) or not math.isfinite(mu) or not 0 <= mu <= MAX_MU:
        raise InputError(fieldname, mu, f"a finite friction coefficient >= 0 and <= {MAX_MU:g}")
    return float(mu)


def max_jobs() -> int:
    """The most worker processes a sweep may start: MAX_JOBS_PER_CORE per core.  More only
    contend for the cores (a solve is single-threaded) while each worker holds ~250 MB."""
    import os

    return MAX_JOBS_PER_CORE * (os.cpu_count() or 1)


def check_jobs(jobs, fieldname="--jobs", allow_zero=False) -> int:
    lo, hi = (0 if allow_zero else 1), max_jobs()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not lo <= jobs <= hi:
        raise InputError(fieldname, jobs, f"an integer from {lo} to {hi} ({MAX_JOBS_PER_CORE} x the cores)"
                         + (" (0: all cores)" if allow_zero else ""))
    return jobs
