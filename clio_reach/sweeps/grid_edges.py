"""Where the tried grid cuts the reachable region off.

A sweep tries the targets of a finite grid.  When reachable targets lie on one of the grid's
outer faces (its smallest or largest X, Y or Z), the region goes on beyond the grid, and its
counts and areas are lower bounds.  :func:`touched_faces` says which faces the reachable
targets of each mu touch, :func:`edge_warning` turns that into one line for the end of a sweep
or a summary, with the grid lines one step beyond each face (where to extend the grid) and the
config table that holds them (``sweep.grid``, or ``sweep.surface_grid`` for targets on a surface).

A face is named ``x_min``, ``x_max``, ``y_min``, ``y_max``, ``z_min`` or ``z_max``.  Targets on
a surface (one X per (Y, Z): the rock's X plus the standoff) have no X faces.  The plane
Y = 0 of a half grid that the sweep mirrors (all Y >= 0 and the lift-off point at Y = 0) is a
plane of symmetry, not a face.  A face is *extendable* when the grid could physically grow
beyond it by one step: not behind the wall (X > 0) and not above the anchor (Z < 0).

A *wall grid* is mapped as seen facing the wall (Y, Z): targets on a surface, or a box grid of a
single X line (targets on a plane parallel to the wall, e.g. configs/two-ropes.toml's X = 0.24 m):
:func:`frontier.is_surface <clio_reach.sweeps.frontier.is_surface>` of its rows.  ``sweep
--refine`` bisects its Y and Z edges (:func:`wall_target` places the midpoints) and the summary
reports its reachable (Y, Z) cells and wall area (:func:`wall_cells_area`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .frontier import cell_bounds, grid_rows, map_grid, refined_area

FACES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
_ROUND = 6  # grid coordinates are compared after rounding to 1 um


@dataclass(frozen=True)
class Face:
    """A grid face touched by reachable targets: ``name`` (one of :data:`FACES`), the face's
    coordinate ``at_m`` [m], the number of reachable targets on it and whether the grid could
    grow beyond it (``extendable``, see the module docstring)."""

    name: str
    at_m: float
    reachable: int
    extendable: bool
    beyond_m: float = float("nan")   # the next grid line beyond the face [m] (one step out)


def _p0(df: pd.DataFrame):
    if "p0_m" not in df.columns:
        return None
    for v in df["p0_m"]:
        try:
            a = np.asarray(v, float).reshape(-1)
        except (TypeError, ValueError):
            continue
        if a.shape == (3,) and np.all(np.isfinite(a)):
            return a
    return None


def touched_faces(df: pd.DataFrame, grid: pd.DataFrame | None = None) -> dict:
    """{mu: [Face, ...]} for the sweep rows ``df`` (columns mu, x_m, y_m, z_m, status): the
    outer faces of the grid (the targets tried at that mu, since a grid grown by ``sweep
    --grow`` may reach farther at one mu than at another; those of ``grid`` when given, e.g.
    the whole sweep of which ``df`` is a Z band) that reachable targets of that mu lie on; mu
    without such a face map to an empty list.  Rows of the frontier's refinement
    (:mod:`clio_reach.sweeps.frontier`) are not grid targets and are left out."""
    df = grid_rows(df)
    grid = None if grid is None else grid_rows(grid)
    coords = {k: np.round(df[f"{k}_m"].astype(float).to_numpy(), _ROUND) for k in "xyz"}
    grid_coords = None if grid is None else \
        {k: np.round(grid[f"{k}_m"].astype(float).to_numpy(), _ROUND) for k in "xyz"}
    reach = df["status"].astype(str).to_numpy() == "reachable"
    mu_col = df["mu"].astype(float).to_numpy()
    p0 = _p0(df)
    out = {}
    for mu in sorted(set(mu_col.tolist())):
        at_mu = np.abs(mu_col - mu) <= 1e-9
        sel = reach & at_mu
        faces = []
        src = coords if grid_coords is None else grid_coords
        pick = at_mu if grid_coords is None else slice(None)
        for k in "xyz":
            lines = np.unique(src[k][pick])
            if len(lines) < 2:
                continue
            if k == "x" and _one_x_per_yz(src["x"][pick], src["y"][pick], src["z"][pick]):
                continue  # targets on a surface (a height map): X follows the rock, it is no grid axis
            step = round(float(np.min(np.diff(lines))), _ROUND)  # 0.377, not 0.3769999999999998
            for side, at in (("min", float(lines[0])), ("max", float(lines[-1]))):
                if k == "y" and side == "min" and at == 0.0 and p0 is not None and abs(p0[1]) < 1e-9:
                    continue  # the symmetry plane of a mirrored half grid
                n = int(np.sum(sel & (coords[k] == at)))
                if not n:
                    continue
                beyond = round(at - step if side == "min" else at + step, _ROUND) + 0.0
                extendable = not ((k == "x" and beyond <= 0.0) or (k == "z" and beyond >= 0.0))
                faces.append(Face(f"{k}_{side}", at, n, extendable, beyond))
        out[float(mu)] = faces
    return out


def _one_x_per_yz(x, y, z) -> bool:
    """True when no (Y, Z) of the targets holds two X values: a target set on a surface
    (:class:`~clio_reach.physics.targets.SurfaceGrid`), whose X is the surface's, not a grid line."""
    yz = pd.DataFrame({"x": x, "y": y, "z": z}).groupby(["y", "z"])["x"].nunique()
    return bool((yz <= 1).all())


#: the config tables of the two kinds of target grid (:mod:`clio_reach.config`)
BOX_GRID, SURFACE_GRID = "sweep.grid", "sweep.surface_grid"


def grid_table(cfg) -> str:
    """The config table that holds the axes of ``cfg``'s target grid: ``sweep.surface_grid``
    for targets on a surface (:class:`~clio_reach.physics.targets.SurfaceGrid`), else ``sweep.grid``."""
    from ..physics.targets import SurfaceGrid

    return SURFACE_GRID if isinstance(getattr(cfg.sweep, "grid", None), SurfaceGrid) else BOX_GRID


def _guess_table(df: pd.DataFrame) -> str:
    """The grid's table from the rows alone: a surface grid when X varies but no (Y, Z) holds two
    X values (a height map's rock plus the standoff); a single X line is taken for ``sweep.grid``
    (on a plane wall both kinds look alike: pass the table, :func:`grid_table`)."""
    rows = grid_rows(df)
    if not len(rows):
        return BOX_GRID
    x, y, z = (np.round(rows[f"{k}_m"].astype(float).to_numpy(), _ROUND) for k in "xyz")
    return SURFACE_GRID if len(np.unique(x)) > 1 and _one_x_per_yz(x, y, z) else BOX_GRID


def _mirrored(df: pd.DataFrame) -> bool:
    """Whether the rows hold the mirrored copies of a half grid (the config's Y axis is the
    half Y >= 0: its -Y face is the mirror image of the +Y one, not a line of the config)."""
    return "mirrored" in df.columns and bool(df["mirrored"].astype("boolean").fillna(False).any())


def edge_warning(df: pd.DataFrame, table: str | None = None) -> str | None:
    """One line naming the extendable grid faces the reachable region touches (the union over
    mu, with the mu where each is touched), or None when the region closes inside the grid (or
    touches only faces it cannot grow beyond: the wall side).  It ends with the config fields to
    widen by one grid step: those of ``table`` (``sweep.grid`` or ``sweep.surface_grid``,
    :func:`grid_table` of the sweep's config; default: guessed from the rows, :func:`_guess_table`);
    of a mirrored half grid, only the +Y end of ``y_m`` (the -Y face is its mirror image)."""
    table = table or _guess_table(df)
    mirrored = _mirrored(df)
    per_mu = touched_faces(df)
    seen, beyond = {}, {}
    for mu, faces in per_mu.items():
        for f in faces:
            if not f.extendable:
                continue
            seen.setdefault((f.name, f.at_m), []).append(mu)
            beyond[f.name] = f.beyond_m
    if not seen:
        return None
    parts = []
    for (name, at), mus in sorted(seen.items(), key=lambda kv: FACES.index(kv[0][0])):
        where = "every mu" if len(mus) == len(per_mu) and len(per_mu) > 1 else \
            "mu = " + ", ".join(f"{m:g}" for m in mus)
        parts.append(f"{name[0].upper()} = {at:g} m ({where})")
    half = mirrored and "y_min" in beyond and "y_max" in beyond  # the config's y_m is the +Y half
    grow = [f"{name[0]}_m {'from' if name.endswith('min') else 'up to'} {beyond[name]:g}"
            + (" (mirrored to -Y)" if half and name == "y_max" else "")
            for name in FACES if name in beyond and not (half and name == "y_min")]
    return ("warning: reachable targets lie on the grid's edge at " + "; ".join(parts)
            + ": the region goes on beyond the grid, so its counts and areas are lower bounds"
            + f" (one grid step more: {table} " + ", ".join(grow) + ")")


# --- wall grids --------------------------------------------------------------------------------


def wall_target(cfg, y_m: float, z_m: float) -> np.ndarray:
    """The 3-D target [m] at (Y, Z) of ``cfg``'s wall grid: on a surface grid the surface plus its
    standoff (:func:`clio_reach.physics.targets.target_point`; NaN where there is no surface), on
    a box grid of one X line that X."""
    from ..physics.targets import SurfaceGrid, target_point

    grid = cfg.sweep.grid
    if isinstance(grid, SurfaceGrid):
        return target_point(cfg, grid.standoff_m, y_m, z_m)
    (x,) = set(grid.x_m)
    return np.array([x, y_m, z_m], float)


def wall_cells_area(rows: pd.DataFrame, refined: pd.DataFrame | None = None) -> tuple[int, float]:
    """(reachable (Y, Z) cells, reachable wall area [m^2]) of one mu's wall-grid rows ``rows``
    (grid rows only) as seen facing the wall: the Voronoi cells (:func:`frontier.cell_bounds
    <clio_reach.sweeps.frontier.cell_bounds>`) of the reachable targets' Y and Z lines; with
    ``refined`` rows (``sweep --refine``), the area inside the refined frontier
    (:func:`~clio_reach.sweeps.frontier.refined_area`)."""
    ys, zs = (np.round(rows[f"{k}_m"].astype(float).to_numpy(), _ROUND) + 0.0 for k in "yz")
    reach = rows["status"].astype(str).to_numpy() == "reachable"
    cells = set(zip(ys[reach].tolist(), zs[reach].tolist()))
    if refined is not None and len(refined):
        return len(cells), refined_area(map_grid(rows, surface=True), refined)
    widths = []
    for v in (ys, zs):
        u = np.unique(v)
        lo, hi = cell_bounds(u)
        widths.append(dict(zip(u.tolist(), (hi - lo).tolist())))
    return len(cells), float(sum(widths[0][y] * widths[1][z] for y, z in cells))
