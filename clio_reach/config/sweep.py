"""``[sweep]``: the mu list, the targets (a box grid ``[sweep.grid]`` or a grid on a surface
``[sweep.surface_grid]``, with an optional landing patch), the parallel settings, the time
limit, ``[sweep.grow]`` (:mod:`clio_reach.config.grow`); the landing patch of ``solve
--patch-m``; the size of a sweep (bounded by ``MAX_TARGETS``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import InputError
from ..keys import key_round
from ..physics.scene import Scene
from ..physics.targets import SurfaceGrid, find_surface, surface_front_x
from .settings import Config, Grid, SweepSettings
from .grow import parse_grow
from .surface_grid import (FOOT_TOL_MAX_M, MAX_AXIS_VALUES, MIN_GRID_STEP_M, PATCH_MAX_M,  # noqa: F401 - re-exported
                           SURFACE_GRID_KEYS, _axis, _surface_grid, check_patch)
from .values import _INT_BOUNDS, _bounded, _check_keys, _number, check_jobs, check_mu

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
    if len({key_round(m) for m in mu}) != len(mu):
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


def grid_y_m(y) -> float:
    """A grid's (or a graph lattice's) Y value [m] as it is compared: rounded to 1e-9 m, -0.0
    made 0.0 (the mirror about Y = 0 pairs Y with -Y so)."""
    return round(float(y), 9) + 0.0


def sweep_size(cfg: "Config") -> int:
    """The number of rows a sweep of ``cfg`` stores: grid targets (both Y halves) x mu values,
    counted without building the grid."""
    g = cfg.sweep.grid
    if g is None:
        return 0
    ys = {grid_y_m(v) for v in g.y_m}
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
