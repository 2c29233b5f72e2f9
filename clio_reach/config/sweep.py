"""``[sweep]``: the mu list, the targets (a box grid ``[sweep.grid]`` or a grid on a surface
``[sweep.surface_grid]``, with an optional landing patch), the parallel settings, the time
limit, ``[sweep.grow]`` (:mod:`clio_reach.config.grow`); the landing patch of ``solve
--patch-m``; the size of a sweep (bounded by ``MAX_TARGETS``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import InputError
from ..physics.scene import Scene
from ..physics.targets import SurfaceGrid, find_surface, surface_front_x
from .settings import Config, Grid, SweepSettings
from .grow import parse_grow
from .values import _INT_BOUNDS, _bounded, _check_keys, _coord, _number, check_jobs, check_mu

MIN_GRID_STEP_M = 1e-3   # the finest grid step [m]
MAX_AXIS_VALUES = 100000
MAX_TARGETS = 200000     # targets of a sweep (mirrored targets and every mu counted); --max-targets
MAX_TIME_LIMIT_S = 3600.0
MIN_TIME_LIMIT_S = 0.1     # the shortest per-target time limit [s]: a solve takes longer than that


def _sweep_section(sw, scene: Scene) -> SweepSettings:
    """[sweep] (its ``study`` table is read by :func:`~clio_reach.config.load.parse_config`)."""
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
    _bounded("sweep.target_time_limit_s", tl, MIN_TIME_LIMIT_S, False, MAX_TIME_LIMIT_S, "s")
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
    every = float(_number("sweep.store_every_s", sw.get("store_every_s", 2.0)))
    _bounded("sweep.store_every_s", every, 0.0, False, MAX_TIME_LIMIT_S, "s")
    return SweepSettings(mu=mu, grid=grid, mirror=mirror, jobs=jobs, target_time_limit_s=tl,
                         retry_miss_m=rm, screen_intervals=si, backend=backend, scheduler=scheduler,
                         store_every_s=every, grow=parse_grow(sw.get("grow")))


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
