"""TOML configuration: parsing, validation with clear messages, presets and the config hash.

A config has the sections ``[robot]`` (:class:`~clio_reach.physics.model.RobotParams`: flat keys, or
``[[robot.anchors]]`` (position_m, fr_min_N, fr_max_N) and ``[robot.leg]`` (push, frame, pulse,
fu_max_N, tth_s, foot_offset_m, reach_m, impulse_max_Ns), see :func:`_robot_section`), ``[ocp]``
(:class:`~clio_reach.jump.ocp.OCPSettings`), ``[weights]`` (:class:`~clio_reach.jump.ocp.Weights`),
``[checks]`` (:class:`~clio_reach.jump.planner.CheckSettings`), ``[scene]`` (the wall
``[scene.wall]``, a plane or a height map, and a list of ``[[scene.obstacles]]``), ``[jump]``
(the lift-off point ``p0_m``, or ``p0_on_wall`` = {y_m, z_m, standoff_m}), ``[sweep]`` (mu list,
a box grid ``[sweep.grid]`` or a grid on a surface ``[sweep.surface_grid]``, parallel settings,
``[sweep.grow]``: growing the grid until the region closes, :mod:`clio_reach.sweeps.grow`) and, optionally, ``[[experiments]]`` (named jumps for benchmarks).  Every
key is optional except the lift-off point; unknown keys are errors with a "did you mean".
Every bad value raises :class:`~clio_reach.errors.InputError` naming the field.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .errors import InputError
from .physics.leg import PUSH_DIMS, PUSH_FRAMES, com_from_foot
from .physics.model import Anchor, RobotParams
from .jump.ocp import EFFORT_TIMES, IMPULSE_MODELS, KINETIC_COSTS, TRANSCRIPTIONS, OCPSettings, Weights
from .jump.planner import CheckSettings
from .physics.scene import HalfCone, Plane, Scene, Wall, lift_off_frame, target_exclusion
from .physics.targets import SurfaceGrid, find_surface, surface_front_x

SECTIONS = ("name", "robot", "ocp", "weights", "checks", "scene", "jump", "sweep", "experiments")

# Bounds of every numeric field, by key: (lowest, is the lowest excluded?, highest).  A field
# not listed here (e.g. one a new section adds) gets the generic bounds below, so no number can
# be unbounded: 1e308 as a mass or a time limit is refused, not carried into a sweep.
_BOUNDS = {
    # robot (Table I ranges widened by orders of magnitude)
    "mass_kg": (0.0, True, 1000.0), "fu_max_N": (0.0, True, 1e5), "fr_max_N": (0.0, True, 1e5),
    "tth_s": (0.0, True, 1.0), "g_mps2": (0.0, True, 100.0), "leg_reach_m": (0.0, True, 10.0),
    "foot_offset_m": (0.0, False, 10.0), "impulse_max_Ns": (0.0, False, 1e5),  # 0: no offset, no cap
    # ocp
    "tf_min_s": (0.0, True, 60.0), "tf_max_s": (0.0, True, 60.0), "max_wall_time_s": (0.0, True, 3600.0),
    "tol": (0.0, True, 1.0), "soft_delta_m2": (0.0, True, 100.0), "warm_mu_init": (0.0, True, 1e3),
    "warm_bound_push": (0.0, True, 1.0), "l_min_m": (0.0, True, 1000.0), "anchor_margin_m": (0.0, False, 10.0),
    "mid_jump_clearance_m": (0.0, False, 100.0),  # 0: off
    # weights
    "w_t": (0.0, False, 1e6), "w_E": (0.0, False, 1e6), "w_Fr": (0.0, False, 1e6),
    # checks
    "verify_tol_m": (0.0, True, 10.0), "violation_tol_m": (0.0, True, 10.0), "miss_tol_m": (0.0, True, 10.0),
    "wall_clearance_m": (0.0, False, 10.0), "obstacle_clearance_m": (0.0, False, 10.0),
    "landing_tol_m": (0.0, False, 10.0), "landing_radius_m": (0.0, True, 10.0),
}
FLOAT_BOUND = 1e6        # |value| of a float field without its own bounds
_INT_BOUNDS = {"n_intervals": (2, 1000), "degree": (1, 9), "substeps": (1, 20), "thrust_intervals": (1, 100),
               "max_iter": (1, 100000)}  # CasADi's Legendre collocation points exist for degrees 1..9
INT_BOUND = 1000000      # an integer field without its own bounds: 0 .. INT_BOUND
MAX_COORD_M = 1000.0     # |coordinate| of a point (p0, targets, grid values, obstacle apex) [m]
MIN_GRID_STEP_M = 1e-3   # the finest grid step [m]
MAX_AXIS_VALUES = 100000
MAX_TARGETS = 200000     # targets of a sweep (mirrored targets and every mu counted); --max-targets
MAX_MU = 10.0            # the largest friction coefficient
MAX_TIME_LIMIT_S = 3600.0
MAX_JOBS_PER_CORE = 4    # --jobs / sweep.jobs at most this many times the cores
NAME_RE = r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}"  # a config's name: one folder name under results/
_CHOICES = {"impulse_model": IMPULSE_MODELS, "terminal": ("hard", "soft"), "transcription": TRANSCRIPTIONS,
            "push": PUSH_DIMS, "push_frame": PUSH_FRAMES, "kinetic": KINETIC_COSTS, "effort_time": EFFORT_TIMES}
# [robot.leg] key -> (RobotParams field, or "ocp.impulse_model" for the pulse)
LEG_KEYS = {"push": "push", "frame": "push_frame", "pulse": "ocp.impulse_model", "fu_max_N": "fu_max_N",
            "tth_s": "tth_s", "foot_offset_m": "foot_offset_m", "reach_m": "leg_reach_m",
            "impulse_max_Ns": "impulse_max_Ns"}
_ANCHOR_KEYS = ("position_m", "fr_min_N", "fr_max_N")
# RobotParams / Weights fields that came with the robot as data: left out of the result hash at
# their defaults, so that today's configs keep their hash (and their stored sweeps)
_NEW_FIELDS = {"robot": {"anchors": (), "push": "2d", "push_frame": "surface", "foot_offset_m": 0.0,
                         "impulse_max_Ns": 0.0},
               "weights": {"kinetic": "true", "effort_time": "physical"},
               "ocp": {"mid_jump_clearance_m": 0.0}}


@dataclass(frozen=True)
class Grid:
    """Target grid [m]: the values of X, Y and Z (all combinations are targets)."""

    x_m: tuple
    y_m: tuple
    z_m: tuple

    def targets(self) -> np.ndarray:
        X, Y, Z = np.meshgrid(self.x_m, self.y_m, self.z_m, indexing="ij")
        return np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)

    def __len__(self):
        return len(self.x_m) * len(self.y_m) * len(self.z_m)


@dataclass(frozen=True)
class SweepSettings:
    """mu list [-], grid, mirroring ("auto", "yes" or "no"), jobs (0: all cores),
    per-target time limit [s], retry threshold on the screened miss distance [m], the number of
    control intervals of the screening OCP, backend ("loky" or "dask") and Dask scheduler."""

    mu: tuple = (0.7,)
    grid: Grid | SurfaceGrid | None = None  # [sweep.grid] or [sweep.surface_grid]
    mirror: str = "auto"
    jobs: int = 0
    target_time_limit_s: float = 30.0
    retry_miss_m: float = 0.15
    screen_intervals: int = 10
    backend: str = "loky"
    scheduler: str = ""
    grow: object = None  # [sweep.grow] (clio_reach.sweeps.grow.GrowSettings); not in the hash


@dataclass(frozen=True)
class Experiment:
    name: str
    p0_m: tuple
    target_m: tuple


@dataclass(frozen=True)
class Config:
    name: str
    robot: RobotParams
    ocp: OCPSettings
    weights: Weights
    checks: CheckSettings
    scene: Scene
    p0_m: tuple
    sweep: SweepSettings
    experiments: tuple = field(default_factory=tuple)
    source_text: str = ""
    study: object = None  # [sweep.study] (clio_reach.sweeps.study.Study): one sweep per value; not in the hash

    def result_hash(self) -> str:
        """Hash of everything that decides a row's result (not the mu list, jobs or backend,
        and not the grid: a row is the result of one target, whose coordinates it stores, so
        one dataset may hold the rows of several grids of the same model -- a grid grown by
        ``sweep --grow`` (:mod:`clio_reach.sweeps.grow`) or edited by hand resumes into it).
        Datasets stored before the grid left the hash carry :meth:`legacy_result_hash`; the
        store keeps reading and resuming them (:func:`clio_reach.sweeps.store.resolve_config_hash`).

        The time limits (``sweep.target_time_limit_s``, ``ocp.max_wall_time_s``) are left out on
        purpose: they bound the machine's effort, not the physics.  Only the rows stopped by
        them depend on them (``timeout``; ``error`` for a crash), and a resumed sweep solves those
        again rather than keeping them, so raising a limit and resuming is the way to give hard
        targets more time without discarding the rest.  The limits are bounded
        (``MAX_TIME_LIMIT_S``), so no value can turn every row into an error."""
        return self._hash(with_grid=False)

    def legacy_result_hash(self) -> str:
        """The result hash of clio-reach before the grid left it (the grid included): the
        hash of the datasets stored then."""
        return self._hash(with_grid=True)

    def _hash(self, with_grid: bool) -> str:
        d = {
            "robot": dataclasses.asdict(self.robot), "ocp": dataclasses.asdict(self.ocp),
            "weights": dataclasses.asdict(self.weights), "checks": dataclasses.asdict(self.checks),
            "scene": self.scene.describe(), "p0_m": list(self.p0_m),
            "grid": _grid_key(self.sweep.grid) if with_grid else _target_key(self.sweep.grid),
            "mirror": self.sweep.mirror, "retry_miss_m": self.sweep.retry_miss_m,
            "screen_intervals": self.sweep.screen_intervals,
            "version": __version__,
        }
        for section, fields in _NEW_FIELDS.items():
            for k, default in fields.items():
                if d[section].get(k) == default:
                    d[section].pop(k, None)
        if not with_grid:  # what of the grid decides a row: its targets' landing patch, if any
            g = d.pop("grid")
            if g is not None:
                d["target"] = g
        d["ocp"].pop("verbose", None)
        d["ocp"].pop("max_wall_time_s", None)
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def _grid_key(grid) -> dict | None:
    """The grid's part of the result hash: its fields, less a surface grid's patch fields when
    it has none (point targets keep the hash they had before patches)."""
    if not grid:
        return None
    d = dataclasses.asdict(grid)
    if isinstance(grid, SurfaceGrid) and grid.patch_m == 0.0:
        d.pop("patch_m")
        d.pop("foot_tol_m")
    return d


def _target_key(grid) -> dict | None:
    """What of the grid decides a row beyond the target's coordinates (which the row stores):
    a surface grid's landing patch (``patch_m``, ``foot_tol_m``) when it has one; None for point
    targets, so that every grid of point targets of one model shares a dataset."""
    if isinstance(grid, SurfaceGrid) and grid.patch_m != 0.0:
        return {"patch_m": grid.patch_m, "foot_tol_m": grid.foot_tol_m}
    return None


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
            if value not in _CHOICES[key]:
                raise InputError(fname, value, " or ".join(repr(c) for c in _CHOICES[key]))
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


def _axis(fieldname: str, spec) -> tuple:
    """Grid axis from a list or from {start, stop, step} (stop included when on the grid)."""
    if isinstance(spec, list):
        if not spec:
            raise InputError(fieldname, spec, "a non-empty list of numbers [m]")
        if len(spec) > MAX_AXIS_VALUES:
            raise InputError(fieldname, f"a list of {len(spec)} values", f"at most {MAX_AXIS_VALUES} values")
        return tuple(_coord(f"{fieldname}[{i}]", v) for i, v in enumerate(spec))
    if not isinstance(spec, dict):
        raise InputError(fieldname, spec, "a list of numbers or {start, stop, step} [m]")
    _check_keys(fieldname + ".", spec, ("start", "stop", "step"))
    for k in ("start", "stop", "step"):
        if k not in spec:
            raise InputError(f"{fieldname}.{k}", "(missing)", "a number [m]")
    a, b = (_coord(f"{fieldname}.{k}", spec[k]) for k in ("start", "stop"))
    s = float(_number(f"{fieldname}.step", spec["step"]))
    if s == 0 or (b - a) * s < 0:
        raise InputError(f"{fieldname}.step", s,
                         f"a non-zero number with the sign of stop - start = {b - a:g}")
    if abs(s) < MIN_GRID_STEP_M and a != b:
        raise InputError(f"{fieldname}.step", s, f"a step of at least {MIN_GRID_STEP_M:g} m")
    n = int(math.floor((b - a) / s + 1e-9)) + 1 if a != b else 1
    if n > MAX_AXIS_VALUES:
        raise InputError(fieldname, spec, f"at most {MAX_AXIS_VALUES} values (this gives {n})")
    return tuple(round(a + i * s, 9) for i in range(n))


def _obstacle(i: int, table) -> HalfCone:
    fname = f"scene.obstacles[{i}]"
    if not isinstance(table, dict):
        raise InputError(fname, table, "a table")
    _check_keys(fname + ".", table, ("kind", "name", "apex_m", "radius_per_depth"))
    kind = table.get("kind", "half_cone")
    if kind != "half_cone":
        raise InputError(f"{fname}.kind", kind, "'half_cone'")
    k = float(_number(f"{fname}.radius_per_depth", table.get("radius_per_depth", 0.1411)))
    _bounded(f"{fname}.radius_per_depth", k, 0.0, True, 100.0)
    apex = _vec3(f"{fname}.apex_m", table.get("apex_m", [0.0, 1.5, 0.0]))
    name = table.get("name", f"obstacle{i}")
    if not isinstance(name, str):
        raise InputError(f"{fname}.name", name, "a string")
    return HalfCone(apex_m=apex, radius_per_depth=k, name=name)


WALL_GENERATOR_KEYS = {"y_range_m": list, "z_range_m": list, "spacing_m": float, "depth_m": float,
                       "roughness_m": float, "ridges": int, "bulges": int, "seed": int}
# upper bounds of the generator's fields (a wall of a climbing site, generated in seconds):
# ranges within +-WALL_MAX_EXTENT_M, relief and noise heights, feature counts
WALL_MAX_EXTENT_M = 1000.0
WALL_GENERATOR_MAX = {"depth_m": 50.0, "roughness_m": 10.0, "ridges": 100, "bulges": 500, "spacing_m": 100.0}


def _wall(table):
    """The wall of ``[scene.wall]``: kind "plane" (X = 0, or point_m and normal) or "heightmap"
    (``file``, or a ``[scene.wall.generate]`` table: see :mod:`clio_reach.physics.heightmap`)."""
    from .physics.heightmap import MAX_NODES, HeightMap, ReliefSpec, check_grid, generate_relief, load_wall_file

    f = "scene.wall"
    if not isinstance(table, dict):
        raise InputError(f, table, "a table")
    _check_keys(f + ".", table, ("kind", "name", "point_m", "normal", "file", "generate"))
    kind = table.get("kind", "plane")
    name = table.get("name", "wall")
    if not isinstance(name, str) or not name:
        raise InputError(f"{f}.name", name, "a non-empty string")
    if kind == "plane":
        for k in ("file", "generate"):
            if k in table:
                raise InputError(f"{f}.{k}", table[k], "only with kind = 'heightmap'")
        if "point_m" not in table and "normal" not in table:
            return Wall(name=name)
        n = _vec3(f"{f}.normal", table.get("normal", [1.0, 0.0, 0.0]))
        if not 1e-9 < float(np.linalg.norm(n)) < math.inf:
            raise InputError(f"{f}.normal", list(n), "a non-zero vector")
        return Plane(point_m=_vec3(f"{f}.point_m", table.get("point_m", [0.0, 0.0, 0.0])), normal=n, name=name)
    if kind != "heightmap":
        raise InputError(f"{f}.kind", kind, "'plane' or 'heightmap'")
    for k in ("point_m", "normal"):
        if k in table:
            raise InputError(f"{f}.{k}", table[k], "only with kind = 'plane'")
    if ("file" in table) == ("generate" in table):
        raise InputError(f"{f}.file", table.get("file", "(missing)"),
                         "a wall file (.npz or .csv), or a [scene.wall.generate] table, exactly one of them")
    if "file" in table:
        if not isinstance(table["file"], str):
            raise InputError(f"{f}.file", table["file"], "a path to an .npz or .csv file")
        y, z, x = load_wall_file(table["file"], f"{f}.file")
        return HeightMap(y, z, x, name=name, source={"file": table["file"]})
    gen = table["generate"]
    fg = f"{f}.generate"
    if not isinstance(gen, dict):
        raise InputError(fg, gen, "a table")
    _check_keys(fg + ".", gen, WALL_GENERATOR_KEYS)
    kw = {}
    for k, typ in WALL_GENERATOR_KEYS.items():
        if k not in gen:
            continue
        if typ is list:
            v = gen[k]
            if not isinstance(v, list) or len(v) != 2:
                raise InputError(f"{fg}.{k}", v, "[min, max] in metres")
            lo, hi = (float(_number(f"{fg}.{k}[{i}]", c)) for i, c in enumerate(v))
            if not lo < hi:
                raise InputError(f"{fg}.{k}", v, "[min, max] with min < max [m]")
            if max(abs(lo), abs(hi)) > WALL_MAX_EXTENT_M:
                raise InputError(f"{fg}.{k}", v, f"[min, max] within +-{WALL_MAX_EXTENT_M:g} m")
            kw[k] = (lo, hi)
        elif typ is int:
            v = _number(f"{fg}.{k}", gen[k], integer=True)
            if v < 0 or (k == "seed" and v >= 2**63):
                raise InputError(f"{fg}.{k}", v, "an integer >= 0")
            if k in WALL_GENERATOR_MAX and v > WALL_GENERATOR_MAX[k]:
                raise InputError(f"{fg}.{k}", v, f"an integer from 0 to {WALL_GENERATOR_MAX[k]}")
            kw[k] = v
        else:
            v = float(_number(f"{fg}.{k}", gen[k]))
            if v < 0 or (k == "spacing_m" and v <= 0):
                raise InputError(f"{fg}.{k}", v, "a number > 0 [m]" if k == "spacing_m" else "a number >= 0 [m]")
            if v > WALL_GENERATOR_MAX[k]:
                raise InputError(f"{fg}.{k}", v, f"a number {'>' if k == 'spacing_m' else '>='} 0 and at most "
                                 f"{WALL_GENERATOR_MAX[k]:g} [m]")
            kw[k] = v
    spec = ReliefSpec(**kw)
    n = (round((spec.y_range_m[1] - spec.y_range_m[0]) / spec.spacing_m) + 1) * \
        (round((spec.z_range_m[1] - spec.z_range_m[0]) / spec.spacing_m) + 1)
    if n > MAX_NODES:
        raise InputError(f"{fg}.spacing_m", spec.spacing_m, f"a spacing giving at most {MAX_NODES} nodes (got {n})")
    y, z, x = check_grid(fg, *generate_relief(spec))
    return HeightMap(y, z, x, name=name, source={"generate": dataclasses.asdict(spec)})


def _p0_on_wall(table, scene: Scene):
    f = "jump.p0_on_wall"
    if not isinstance(table, dict):
        raise InputError(f, table, "a table {y_m, z_m, standoff_m}")
    y, z, s = _required_numbers(f, table, ("y_m", "z_m", "standoff_m"))
    return (surface_front_x(scene.wall, y, z) + s, y, z)


def _surface_grid(table, scene: Scene) -> SurfaceGrid:
    f = "sweep.surface_grid"
    if not isinstance(table, dict):
        raise InputError(f, table, "a table with y_m, z_m, standoff_m")
    _check_keys(f + ".", table, ("y_m", "z_m", "standoff_m", "surface", "patch_m", "foot_tol_m"))
    for k in ("y_m", "z_m"):
        if k not in table:
            raise InputError(f"{f}.{k}", "(missing)", "a list of numbers or {start, stop, step} [m]")
    surface = table.get("surface", scene.wall.name)
    if not isinstance(surface, str) or find_surface(scene, surface) is None:
        raise InputError(f"{f}.surface", surface, "the name of a surface: "
                         + ", ".join(repr(s.name) for s in scene.surfaces))
    standoff = float(_number(f"{f}.standoff_m", table.get("standoff_m", 0.24)))
    if standoff < 0:
        raise InputError(f"{f}.standoff_m", standoff, "a number >= 0 [m]")
    # a landing patch: the square of side patch_m around each target, the foot within foot_tol_m
    patch, foot_tol = check_patch(table.get("patch_m", 0.0), table.get("foot_tol_m", 0.02),
                                  f"{f}.patch_m", f"{f}.foot_tol_m")
    return SurfaceGrid(_axis(f"{f}.y_m", table["y_m"]), _axis(f"{f}.z_m", table["z_m"]), standoff, surface,
                       patch, foot_tol)


PATCH_MAX_M = 10.0      # the largest landing patch side [m]
FOOT_TOL_MAX_M = 1.0    # the largest foot tolerance of a patch [m]


def check_patch(side_m, foot_tol_m, side_field: str, tol_field: str) -> tuple[float, float]:
    """(side [m], foot tolerance [m]) of a landing patch: side in [0, PATCH_MAX_M] (0: a point
    target), the foot tolerance in (0, FOOT_TOL_MAX_M]; the config's fields and ``solve``'s
    options alike (InputError naming ``side_field`` / ``tol_field``)."""
    side = _bounded(side_field, float(_number(side_field, side_m)), 0.0, False, PATCH_MAX_M, "m")
    tol = _bounded(tol_field, float(_number(tol_field, foot_tol_m)), 0.0, True, FOOT_TOL_MAX_M, "m")
    return side, tol


def solve_patch(cfg: "Config", target, side_m: float, foot_tol_m: float | None,
                fields=("--patch-m", "--foot-tol-m", "--target")):
    """The landing patch of ``solve --patch-m side_m`` around ``target``: the config's surface
    grid's surface and standoff (default: the wall, 0.24 m), its foot tolerance unless
    ``--foot-tol-m`` is given (default 0.02 m); None for side 0 (a point target).  The target
    must be a point of a patch: its foot point (the target less the standoff along X) within
    the foot tolerance of the surface, as the targets of a surface grid are.  ``fields``: the
    names of the side, the tolerance and the target in errors (the API's are its arguments')."""
    g = cfg.sweep.grid
    grid = g if isinstance(g, SurfaceGrid) else SurfaceGrid((), (), surface=cfg.scene.wall.name)
    side, tol = check_patch(side_m, grid.foot_tol_m if foot_tol_m is None else foot_tol_m,
                            fields[0], fields[1])
    if side == 0.0:
        return None
    patch = dataclasses.replace(grid, patch_m=side, foot_tol_m=tol).patch()
    surf = find_surface(cfg.scene, patch.surface)
    foot = np.asarray(target, float) - np.array([patch.standoff_m, 0.0, 0.0])
    d = float(surf.signed_distance(foot))
    if not abs(d) <= tol:
        front = surface_front_x(surf, foot[1], foot[2]) + patch.standoff_m
        raise InputError(fields[2], [float(c) for c in target],
                         f"a target of a landing patch for {fields[0]}: X = {front:.4g} m at this (Y, Z) (the "
                         f"surface '{patch.surface}' plus the standoff {patch.standoff_m:g} m, within "
                         f"{fields[1]} = {tol:g} m; its foot is {d:.3g} m off)")
    return patch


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


def parse_config(data: dict, name: str, text: str = "") -> Config:
    _check_keys("", data, SECTIONS)
    robot, pulse = _robot_section(data.get("robot", {}))
    ocp = _dataclass_section("ocp", data.get("ocp", {}), OCPSettings)
    if pulse is not None:
        given = data.get("ocp", {}).get("impulse_model")
        if given is not None and given != pulse:
            raise InputError("ocp.impulse_model", given, f"the pulse of robot.leg.pulse = {pulse!r}, or leave it out")
        ocp = dataclasses.replace(ocp, impulse_model=pulse)
    weights = _dataclass_section("weights", data.get("weights", {}), Weights)
    checks = _dataclass_section("checks", data.get("checks", {}), CheckSettings)
    if ocp.tf_min_s >= ocp.tf_max_s:
        raise InputError("ocp.tf_min_s", ocp.tf_min_s, f"a number < ocp.tf_max_s = {ocp.tf_max_s:g}")
    # relative 1e-12: N tth is rounded (12 x 0.025 s = 0.30000000000000004 s), tf_min_s = 0.3 is meant
    if ocp.impulse_model in ("gaussian", "box") and ocp.tf_min_s < ocp.n_intervals * robot.tth_s * (1 - 1e-12):
        raise InputError("ocp.tf_min_s", ocp.tf_min_s,
                         f">= ocp.n_intervals * robot.tth_s = {ocp.n_intervals * robot.tth_s:g} s for the "
                         f"{ocp.impulse_model} thrust")
    scene_t = data.get("scene", {})
    if not isinstance(scene_t, dict):
        raise InputError("scene", scene_t, "a table")
    _check_keys("scene.", scene_t, ("obstacles", "wall"))
    obs_list = scene_t.get("obstacles", [])
    if not isinstance(obs_list, list):
        raise InputError("scene.obstacles", obs_list, "a list of tables [[scene.obstacles]]")
    scene = Scene(obstacles=tuple(_obstacle(i, o) for i, o in enumerate(obs_list)),
                  wall=_wall(scene_t.get("wall", {})))

    jump = data.get("jump")
    if not isinstance(jump, dict) or ("p0_m" not in jump and "p0_on_wall" not in jump):
        raise InputError("jump.p0_m", "(missing)", "the lift-off point, a list of 3 numbers [m] "
                         "(or jump.p0_on_wall = {y_m, z_m, standoff_m})")
    _check_keys("jump.", jump, ("p0_m", "p0_on_wall"))
    if "p0_m" in jump and "p0_on_wall" in jump:
        raise InputError("jump.p0_on_wall", jump["p0_on_wall"], "either jump.p0_m or jump.p0_on_wall, not both")
    p0 = _vec3("jump.p0_m", jump["p0_m"]) if "p0_m" in jump else _p0_on_wall(jump["p0_on_wall"], scene)
    check_lift_off(p0, scene, robot, tol_m=checks.landing_tol_m)

    sw = data.get("sweep", {})
    if not isinstance(sw, dict):
        raise InputError("sweep", sw, "a table")
    _check_keys("sweep.", sw, [f.name for f in dataclasses.fields(SweepSettings)] + ["surface_grid", "study"])
    mu = sw.get("mu", [0.7])
    mu = mu if isinstance(mu, list) else [mu]
    mu = tuple(check_mu(_number(f"sweep.mu[{i}]", m), f"sweep.mu[{i}]") for i, m in enumerate(mu))
    if not mu:
        raise InputError("sweep.mu", [], "a non-empty list of friction coefficients >= 0")
    if len({round(m, 6) for m in mu}) != len(mu):
        raise InputError("sweep.mu", list(mu), "distinct friction coefficients")
    grid = None
    if "grid" in sw:
        g = sw["grid"]
        if not isinstance(g, dict):
            raise InputError("sweep.grid", g, "a table with x_m, y_m, z_m")
        _check_keys("sweep.grid.", g, ("x_m", "y_m", "z_m"))
        for k in ("x_m", "y_m", "z_m"):
            if k not in g:
                raise InputError(f"sweep.grid.{k}", "(missing)", "a list of numbers or {start, stop, step} [m]")
        grid = Grid(*(_axis(f"sweep.grid.{k}", g[k]) for k in ("x_m", "y_m", "z_m")))
    if "surface_grid" in sw:
        if grid is not None:
            raise InputError("sweep.surface_grid", "(with sweep.grid)", "either sweep.grid or sweep.surface_grid")
        grid = _surface_grid(sw["surface_grid"], scene)
    mirror = sw.get("mirror", "auto")
    if mirror not in ("auto", "yes", "no"):
        raise InputError("sweep.mirror", mirror, "'auto', 'yes' or 'no'")
    jobs = check_jobs(_number("sweep.jobs", sw.get("jobs", 0), integer=True), "sweep.jobs", allow_zero=True)
    tl = float(_number("sweep.target_time_limit_s", sw.get("target_time_limit_s", 30.0)))
    _bounded("sweep.target_time_limit_s", tl, 0.0, True, MAX_TIME_LIMIT_S, "s")
    rm = float(_number("sweep.retry_miss_m", sw.get("retry_miss_m", 0.15)))
    _bounded("sweep.retry_miss_m", rm, 0.0, False, 100.0, "m")
    si = _number("sweep.screen_intervals", sw.get("screen_intervals", 10), integer=True)
    if not 2 <= si <= _INT_BOUNDS["n_intervals"][1]:
        raise InputError("sweep.screen_intervals", si, f"an integer from 2 to {_INT_BOUNDS['n_intervals'][1]}")
    backend = sw.get("backend", "loky")
    if backend not in ("loky", "dask"):
        raise InputError("sweep.backend", backend, "'loky' or 'dask'")
    scheduler = sw.get("scheduler", "")
    if not isinstance(scheduler, str):
        raise InputError("sweep.scheduler", scheduler, "a string like 'tcp://host:8786'")
    from .sweeps.grow import parse_grow  # growing the grid until the region closes

    sweep = SweepSettings(mu=mu, grid=grid, mirror=mirror, jobs=jobs, target_time_limit_s=tl,
                          retry_miss_m=rm, screen_intervals=si, backend=backend, scheduler=scheduler,
                          grow=parse_grow(sw.get("grow")))

    exps = []
    ex_list = data.get("experiments", [])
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
        check_lift_off(ep0, scene, robot, f"experiments[{i}].p0_m", checks.landing_tol_m)
        exps.append(Experiment(str(e["name"]), ep0, _vec3(f"experiments[{i}].target_m", e["target_m"])))

    cname = check_name(data.get("name", name), "name" if "name" in data else "name (the config file's name)")
    study = None
    if "study" in sw:  # one sweep per value (clio_reach.sweeps.study): each value's config checked here
        from .sweeps.study import parse_study, variant_data

        study = parse_study(sw["study"], data)
        for i, v in enumerate(study.values):
            variant = variant_data(data, study, v, f"sweep.study.values[{i}]")
            try:
                parse_config(variant, name)
            except InputError as exc:
                raise InputError(f"sweep.study.values[{i}]", v, f"{exc.field}: {exc.allowed}") from None
    return Config(name=cname, robot=robot, ocp=ocp, weights=weights, checks=checks, scene=scene,
                  p0_m=p0, sweep=sweep, experiments=tuple(exps), source_text=text, study=study)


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


def sweep_size(cfg: "Config") -> int:
    """The number of rows a sweep of ``cfg`` stores: grid targets (both Y halves) x mu values,
    counted without building the grid."""
    g = cfg.sweep.grid
    if g is None:
        return 0
    ys = {round(v, 9) + 0.0 for v in g.y_m}
    ys |= {-y + 0.0 for y in ys}
    return len(set(g.x_m)) * len(ys) * len(set(g.z_m)) * len(cfg.sweep.mu)


def check_sweep_size(cfg: "Config", max_targets: int = MAX_TARGETS) -> int:
    """InputError when a sweep would hold more than ``max_targets`` rows (before anything is
    allocated); returns the number of rows."""
    n = sweep_size(cfg)
    if n > max_targets:
        raise InputError("sweep.grid", f"{n} targets", f"at most {max_targets} targets (x values x y values, "
                         "both halves, x z values x mu values)", "a coarser grid, or --max-targets N to allow more")
    return n


def load_config_text(text: str, name: str = "config", path: str | None = None) -> Config:
    """Parse and validate a config's TOML text (``path``: where it was read, for messages)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("--config" if path else "config", path or name, "valid TOML", str(exc)) from None
    return parse_config(data, name, text)


def load_config(path) -> Config:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("--config", str(path), "a readable TOML file", exc.__class__.__name__) from None
    return load_config_text(text, path.stem, str(path))


GRID_PATCH = "grid"  # make_planner's default patch: the config's surface grid's


def make_planner(cfg: Config, verbose: bool = False, patch=GRID_PATCH):
    """The :class:`~clio_reach.jump.planner.Planner` a config describes (its NLP is built once);
    ``patch``: the landing patch of its targets (default: the surface grid's, if any; None:
    point targets; a :class:`~clio_reach.physics.targets.Patch`, e.g. ``solve --patch-m``)."""
    from .jump.planner import Planner

    ocp = dataclasses.replace(cfg.ocp, verbose=verbose) if verbose else cfg.ocp
    if isinstance(patch, str) and patch == GRID_PATCH:
        patch = cfg.sweep.grid.patch() if isinstance(cfg.sweep.grid, SurfaceGrid) else None
    return Planner(cfg.scene, cfg.robot, ocp, cfg.weights, cfg.checks, patch)
