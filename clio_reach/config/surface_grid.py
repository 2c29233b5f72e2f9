"""The grid axes and the surface grid of a config (``[sweep.grid]``'s axes, ``[sweep.surface_grid]``,
``[graph]``'s lattice) and a landing patch's checks: parsed here, used by :mod:`.sweep` and
:mod:`.graph` (which must not import each other's modules: :mod:`.sweep` needs the settings)."""

from __future__ import annotations

import math

from ..errors import InputError
from ..physics.scene import Scene
from ..physics.targets import SurfaceGrid, find_surface
from .values import _bounded, _check_keys, _coord, _number

MIN_GRID_STEP_M = 1e-3   # the finest grid step [m]
MAX_AXIS_VALUES = 100000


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


SURFACE_GRID_KEYS = ("y_m", "z_m", "standoff_m", "surface", "patch_m", "foot_tol_m")


def _surface_grid(table, scene: Scene, f: str = "sweep.surface_grid", extra_keys=()) -> SurfaceGrid:
    """The :class:`SurfaceGrid` of the table ``f`` (``[sweep.surface_grid]``, or ``[graph]``'s
    lattice, whose own keys ``extra_keys`` are read by :mod:`clio_reach.config.graph`)."""
    if not isinstance(table, dict):
        raise InputError(f, table, "a table with y_m, z_m, standoff_m")
    _check_keys(f + ".", table, SURFACE_GRID_KEYS + tuple(extra_keys))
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
