"""The reachable region's frontier between grid targets: which grid edges it crosses, where the
bisection of ``sweep --refine K`` (:mod:`clio_reach.sweeps.refine`) puts it, and the area and
outline it gives.  Imports only numpy, pandas and the verdicts (the summary and the maps use it).

Notation
--------
The *map* is the plane of a sweep's figures: X-Y (the top view) for a box grid, whose targets
are stacked over Z levels; Y-Z (the front view of the wall) for a surface grid
(:class:`~clio_reach.physics.targets.SurfaceGrid`: one target per (Y, Z), its X on the surface).
u, v are the two map axes and s the stack axis (box: u = X, v = Y, s = Z; surface: u = Y,
v = Z, no s).  The grid lines u_i, v_j, s_k are the sorted coordinates of the *grid rows*
(``refine_level`` 0 or null); rows with ``refine_level`` l >= 1 are the bisection's targets.
A *column* (i, j) is reachable when a grid target (u_i, v_j, s_k) of some level k is: the
map shows the projection over s.

Edges (the pairs that are bisected)
-----------------------------------
An edge joins a reachable grid target R and an axis neighbour U on the map at the same stack
level, (i +- 1, j, k) or (i, j +- 1, k), whose verdict is ``unreachable``: a converged
miss-distance solve misses U by more than the tolerance, so the frontier lies between.  The
other verdicts (:mod:`clio_reach.status`) are not bisected: ``solver_failed``, ``timeout`` and
``error`` prove nothing about the target (the region may go on through it) and ``excluded``
ends the region by admissibility (the wall, the anchor, an obstacle), not by the dynamics; the
frontier there stays half-way, as on the grid.  :func:`edges` lists the edges; with
``projection_only`` (what the refinement plans) it leaves out, on a box grid, edges whose U
column is reachable at another Z level: the projection covers such an edge whatever its
bisection finds.

Bisection
---------
Level l = 1, 2, ... plans the midpoint m of the edge's bracket [lo, hi] (lo proven reachable,
hi proven unreachable; level 0: R and U): reachable -> lo = m, unreachable -> hi = m;
``solver_failed`` or ``excluded`` ends the edge (the bracket stays: both ends are proven);
``timeout`` / ``error`` are planned again by a resumed run, as in the sweep.  The midpoints
follow from the grid alone (rounded to 1e-6 m, the store's key precision), so a refinement
killed half-way is resumed by walking every edge through the rows already stored
(:func:`walk`).  The frontier is placed at the middle of the final bracket: after K levels
within h / 2^(K+1) of the crossing (one crossing per edge), h the grid step.

Area (``summary``'s ``reachable_area_m2`` with refined rows)
--------------------------------------------------------------
Along every grid line the region's *chord* is the union, over the line's reachable grid targets
(and, on a box grid, over the Z levels), of their grid cells [u_i^-, u_i^+] (half-way to the
neighbours, half a step beyond the grid's ends), except that a side facing an edge ends at the
edge's frontier (:func:`chords`).  The ends of the chords are thus the frontier's crossings of
the grid lines, within h / 2^(K+1).  :func:`refined_area` is

    A = (area of the frontier polygon inside the grid's hull)
      + (the half cells beyond the outermost lines, along those lines' chords),

the polygon being that of marching squares over the grid squares, its vertices the reachable
corners and the crossings (two diagonal reachable corners are kept apart), i.e. the region
with its frontier drawn straight between consecutive crossings.  The second term is the grid's
own convention at its edges, so the refined area and the grid's measure the same domain.

Convergence: as K grows every vertex converges to a point of the true frontier (error
h / 2^(K+1)), so A converges to the area of a polygon inscribed in the frontier with vertices
on every grid line, whose error is of second order, O(h^2 curvature) per unit of frontier
length, where the grid's staircase (the union of cells) errs by first order, up to half a cell
per boundary cell.  Measured (tests/test_refine.py, a disk of radius 1.7 m): h = 0.2 m, K = 0,
2, 6: -5.1 %, -1.6 %, -0.28 %; h = 0.1 m: -1.9 %, -0.63 %, -0.07 %.  A tip of the region
between two grid lines is what no refinement along them can see.  Without refined rows the
summary keeps the grid's area (the union of cells).

Outline
-------
:func:`frontier_polylines`: marching squares over the map's grid squares with the columns'
reachability at the corners and, on every edge between a reachable and an unreachable column,
the crossing at the end of the chord inside it (the refined frontier, half-way when not
bisected); a square with two diagonal reachable corners separates them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..status import REACHABLE as _REACHABLE, RETRIED_ON_RESUME as _RETRIED, UNREACHABLE as _UNREACHABLE
from ..keys import KEY_DECIMALS, key_round as _r

REFINE_COLUMN = "refine_level"
MAX_LEVELS = 12  # h / 2^12 of a 0.25 m grid is 61 um, well above the 1 um key precision


def midpoint(lo: float, hi: float) -> float:
    """The target coordinate [m] between ``lo`` and ``hi`` that the bisection plans (rounded to
    the key precision, so that a resumed run finds it)."""
    return _r(0.5 * (float(lo) + float(hi)))


def refine_levels(df: pd.DataFrame) -> np.ndarray:
    """The refinement level of every row (0: a grid row; null and datasets without the column
    read as 0)."""
    if REFINE_COLUMN not in df.columns:
        return np.zeros(len(df), int)
    return pd.to_numeric(df[REFINE_COLUMN], errors="coerce").fillna(0).to_numpy(int)


def split_refined(df: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(grid rows, refined rows) of sweep rows."""
    lv = refine_levels(df)
    return df[lv == 0], df[lv > 0]


def grid_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The grid rows (``refine_level`` 0) of sweep rows: what grid-based views and counts use."""
    return split_refined(df)[0]


@dataclass(frozen=True)
class MapGrid:
    """The grid of one mu's grid rows on the map (module docstring): the map axes' column names
    ``axes`` (u, v), the stack axis' ``stack`` (None on a surface), the lines ``u``, ``v``,
    ``s`` [m] (``s`` = [nan] without a stack) and the verdict ``status[i, j, k]`` ("" where no
    row is stored)."""

    axes: tuple
    stack: str | None
    u: np.ndarray
    v: np.ndarray
    s: np.ndarray
    status: np.ndarray

    def key(self, u, v, s) -> tuple:
        """The lookup key of a map point (rounded; no s on a surface)."""
        return (_r(u), _r(v)) if self.stack is None else (_r(u), _r(v), _r(s))

    def point(self, node, axis: int | None = None, at: float | None = None) -> tuple:
        """(u, v, s) [m] of grid node (i, j, k), with coordinate ``axis`` replaced by ``at``."""
        i, j, k = node
        p = [float(self.u[i]), float(self.v[j]), float(self.s[k])]
        if axis is not None:
            p[axis] = float(at)
        return tuple(p)

    def reachable_columns(self) -> np.ndarray:
        return np.any(self.status == _REACHABLE, axis=2)


def is_surface(rows: pd.DataFrame) -> bool:
    """Whether one mu's grid rows are a surface grid (one X per (Y, Z); also a box grid of a
    single X line, whose map is the Y-Z plane)."""
    yz = pd.DataFrame({"y": np.round(rows["y_m"].to_numpy(float), KEY_DECIMALS),
                       "z": np.round(rows["z_m"].to_numpy(float), KEY_DECIMALS)})
    return bool(len(rows)) and int(yz.groupby(["y", "z"]).size().max()) == 1


def map_grid(rows: pd.DataFrame, surface: bool | None = None) -> MapGrid:
    """The :class:`MapGrid` of one mu's grid rows (refined rows must be split off first)."""
    surface = is_surface(rows) if surface is None else surface
    axes, stack = (("y_m", "z_m"), None) if surface else (("x_m", "y_m"), "z_m")
    cu = np.round(rows[axes[0]].to_numpy(float), KEY_DECIMALS) + 0.0
    cv = np.round(rows[axes[1]].to_numpy(float), KEY_DECIMALS) + 0.0
    cs = np.round(rows[stack].to_numpy(float), KEY_DECIMALS) + 0.0 if stack else np.zeros(len(rows))
    u, v = np.unique(cu), np.unique(cv)
    s = np.unique(cs) if stack else np.array([math.nan])
    status = np.full((len(u), len(v), len(s)), "", dtype=object)
    iu, iv = np.searchsorted(u, cu), np.searchsorted(v, cv)
    ks = np.searchsorted(s, cs) if stack else np.zeros(len(rows), int)
    status[iu, iv, ks] = rows["status"].astype(str).to_numpy()
    return MapGrid(axes, stack, u, v, s, status)


@dataclass(frozen=True)
class Edge:
    """A reachable grid node ``reach`` (i, j, k) and its unreachable neighbour ``other`` along
    map axis ``axis`` (0: u, 1: v)."""

    axis: int
    reach: tuple
    other: tuple


def edges(g: MapGrid, projection_only: bool = False, keep=None) -> list[Edge]:
    """The edges of ``g`` (module docstring), in a fixed order; ``keep(node)``: a filter on the
    reachable end (e.g. the +Y half of a mirrored sweep)."""
    out = []
    cols = g.reachable_columns() if projection_only and g.stack is not None else None
    shape = g.status.shape
    for i, j, k in zip(*np.nonzero(g.status == _REACHABLE)):
        node = (int(i), int(j), int(k))
        if keep is not None and not keep(node):
            continue
        for axis in (0, 1):
            for step in (-1, 1):
                n = list(node)
                n[axis] += step
                if not 0 <= n[axis] < shape[axis] or g.status[tuple(n)] != _UNREACHABLE:
                    continue
                if cols is not None and cols[n[0], n[1]]:
                    continue
                out.append(Edge(axis, node, tuple(n)))
    return out


@dataclass(frozen=True)
class Bracket:
    """Where an edge's bisection stands: ``lo`` (reachable) and ``hi`` (unreachable)
    coordinates [m] along the edge's axis, the next midpoint to plan (None: the edge is done or
    ended) and its ``level`` (1-based); ``los``: the reachable ends it went through, in order
    (the edge's reachable grid end first)."""

    lo: float
    hi: float
    next: float | None
    level: int
    los: tuple = ()

    @property
    def frontier(self) -> float:
        """The frontier's position [m] along the edge: the middle of the bracket."""
        return 0.5 * (self.lo + self.hi)


def edge_ends(g: MapGrid, e: Edge) -> tuple[float, float]:
    """The coordinates [m] of an edge's reachable and unreachable ends along its axis."""
    lines = (g.u, g.v)[e.axis]
    return float(lines[e.reach[e.axis]]), float(lines[e.other[e.axis]])


def walk(g: MapGrid, e: Edge, status_at, levels: int = MAX_LEVELS, lo=None, hi=None,
         level: int = 1) -> Bracket:
    """Follow edge ``e``'s bisection through stored verdicts (module docstring):
    ``status_at(key)`` returns the stored status of a map key (:meth:`MapGrid.key`) or None;
    ``levels``: the deepest level to walk to; ``lo``, ``hi``, ``level``: a bracket to go on
    from (default: the edge's ends, level 1)."""
    a, b = edge_ends(g, e)
    lo = a if lo is None else lo
    hi = b if hi is None else hi
    los = [lo]
    while level <= levels:
        m = midpoint(lo, hi)
        if m in (_r(lo), _r(hi)):  # the bracket is below the key precision
            return Bracket(lo, hi, None, level, tuple(los))
        st = status_at(g.key(*g.point(e.reach, e.axis, m)))
        if st is None or st in _RETRIED:
            return Bracket(lo, hi, m, level, tuple(los))
        if st == _REACHABLE:
            lo = m
            los.append(m)
        elif st == _UNREACHABLE:
            hi = m
        else:  # solver_failed, excluded: nothing proven at m, the edge ends here
            return Bracket(lo, hi, None, level, tuple(los))
        level += 1
    return Bracket(lo, hi, None, level, tuple(los))


def status_lookup(g: MapGrid, refined: pd.DataFrame):
    """``status_at(key)`` over refined rows (of the same mu; the last row of a key wins)."""
    if not len(refined):
        return lambda key: None
    cols = [refined[c].to_numpy(float) for c in (*g.axes, *((g.stack,) if g.stack else ()))]
    table = {tuple(_r(c) for c in vals): st
             for *vals, st in zip(*cols, refined["status"].astype(str).to_numpy())}
    return table.get


def cell_bounds(lines) -> tuple[np.ndarray, np.ndarray]:
    """Low and high edges [m] of the grid cells of the ascending ``lines`` (half-way to the
    neighbours, half a step beyond the ends; a single line has no cell: NaN)."""
    lines = np.asarray(lines, float)
    if len(lines) < 2:
        return np.full(len(lines), math.nan), np.full(len(lines), math.nan)
    mid = 0.5 * (lines[1:] + lines[:-1])
    lo = np.concatenate([[lines[0] - 0.5 * (lines[1] - lines[0])], mid])
    hi = np.concatenate([mid, [lines[-1] + 0.5 * (lines[-1] - lines[-2])]])
    return lo, hi


def _union(intervals) -> list:
    out = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1] + 1e-12:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [tuple(x) for x in out]


def chords(g: MapGrid, refined: pd.DataFrame) -> tuple[dict, dict]:
    """The region's chords in the projection (module docstring): ({j: [(lo, hi), ...] along u
    on line v_j}, {i: [...] along v on line u_i}) [m], each a sorted union of intervals."""
    status_at = status_lookup(g, refined)
    ends = {}  # (reachable node, axis, side) -> the frontier's coordinate
    for e in edges(g):
        side = 1 if e.other[e.axis] > e.reach[e.axis] else -1
        ends[(e.reach, e.axis, side)] = walk(g, e, status_at).frontier
    cells = (cell_bounds(g.u), cell_bounds(g.v))
    along = ({}, {})
    for i, j, k in zip(*np.nonzero(g.status == _REACHABLE)):
        node = (int(i), int(j), int(k))
        for axis in (0, 1):
            lo, hi = cells[axis][0][node[axis]], cells[axis][1][node[axis]]
            lo = ends.get((node, axis, -1), lo)
            hi = ends.get((node, axis, 1), hi)
            along[axis].setdefault(node[1 - axis], []).append((lo, hi))
    return ({j: _union(iv) for j, iv in along[0].items()}, {i: _union(iv) for i, iv in along[1].items()})


def _crossing(chord, a: float, b: float) -> float:
    """The end of a chord strictly inside (a, b) (a < b), else the middle."""
    for lo, hi in chord:
        for c in (lo, hi):
            if a < c < b:
                return float(c)
    return 0.5 * (a + b)


def frontier_polylines(g: MapGrid, refined: pd.DataFrame) -> list[np.ndarray]:
    """The frontier of the projection as polylines, each a (k, 2) array of (u, v) [m]
    (module docstring: marching squares with the refined crossings)."""
    cu, cv = chords(g, refined)
    P = g.reachable_columns()
    nu, nv = P.shape
    segs = []
    for i in range(nu - 1):
        for j in range(nv - 1):
            c = (P[i, j], P[i + 1, j], P[i + 1, j + 1], P[i, j + 1])  # counter-clockwise
            if all(c) or not any(c):
                continue
            u0, u1, v0, v1 = g.u[i], g.u[i + 1], g.v[j], g.v[j + 1]
            # crossing points of the square's sides: bottom, right, top, left
            pts = {}
            if c[0] != c[1]:
                pts[0] = (_crossing(cu.get(j, []), u0, u1), v0)
            if c[1] != c[2]:
                pts[1] = (u1, _crossing(cv.get(i + 1, []), v0, v1))
            if c[2] != c[3]:
                pts[2] = (_crossing(cu.get(j + 1, []), u0, u1), v1)
            if c[3] != c[0]:
                pts[3] = (u0, _crossing(cv.get(i, []), v0, v1))
            sides = sorted(pts)
            if len(sides) == 2:
                segs.append((pts[sides[0]], pts[sides[1]]))
            elif len(sides) == 4:  # a saddle: cut off each reachable corner on its own
                for corner in (k for k in range(4) if c[k]):
                    segs.append((pts[(corner - 1) % 4], pts[corner]))
    return _chain(segs)


def _chain(segs) -> list[np.ndarray]:
    """Join segments sharing end points into polylines."""
    key = lambda p: (round(p[0], 9), round(p[1], 9))  # noqa: E731
    at: dict = {}
    for n, (a, b) in enumerate(segs):
        at.setdefault(key(a), []).append(n)
        at.setdefault(key(b), []).append(n)
    used = [False] * len(segs)
    lines = []
    for n in range(len(segs)):
        if used[n]:
            continue
        used[n] = True
        line = [segs[n][0], segs[n][1]]
        for forward in (True, False):
            while True:
                end = line[-1] if forward else line[0]
                nxt = next((m for m in at.get(key(end), ()) if not used[m]), None)
                if nxt is None:
                    break
                used[nxt] = True
                a, b = segs[nxt]
                p = b if key(a) == key(end) else a
                if forward:
                    line.append(p)
                else:
                    line.insert(0, p)
        lines.append(np.array(line, float))
    return lines


def _clip(chord, a: float, b: float) -> float:
    """The length [m] of a chord's intervals inside [a, b]."""
    return float(sum(max(0.0, min(hi, b) - max(lo, a)) for lo, hi in chord))


def _shoelace(pts) -> float:
    p = np.asarray(pts, float)
    return 0.5 * abs(float(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(p[:, 1], np.roll(p[:, 0], -1))))


def refined_area(g: MapGrid, refined: pd.DataFrame) -> float:
    """The reachable area [m^2] of the map from one mu's grid (``g``) and refined rows (module
    docstring): inside the grid's hull the frontier polygon, beyond the outermost lines their
    half cells along the lines' chords."""
    cu, cv = chords(g, refined)
    P = g.reachable_columns()
    nu, nv = P.shape
    if nu < 2 or nv < 2:
        return math.nan
    area = 0.0
    for i in range(nu - 1):
        for j in range(nv - 1):
            c = (P[i, j], P[i + 1, j], P[i + 1, j + 1], P[i, j + 1])
            if not any(c):
                continue
            u0, u1, v0, v1 = g.u[i], g.u[i + 1], g.v[j], g.v[j + 1]
            if all(c):
                area += (u1 - u0) * (v1 - v0)
                continue
            corners = ((u0, v0), (u1, v0), (u1, v1), (u0, v1))
            cross = ((_crossing(cu.get(j, []), u0, u1), v0), (u1, _crossing(cv.get(i + 1, []), v0, v1)),
                     (_crossing(cu.get(j + 1, []), u0, u1), v1), (u0, _crossing(cv.get(i, []), v0, v1)))
            if c == (True, False, True, False) or c == (False, True, False, True):  # a saddle: apart
                for k in (k for k in range(4) if c[k]):
                    area += _shoelace([cross[(k - 1) % 4], corners[k], cross[k]])
                continue
            poly = []
            for k in range(4):
                if c[k]:
                    poly.append(corners[k])
                if c[k] != c[(k + 1) % 4]:
                    poly.append(cross[k])
            area += _shoelace(poly)
    (ulo, uhi), (vlo, vhi) = cell_bounds(g.u), cell_bounds(g.v)
    for i, w in ((0, g.u[0] - ulo[0]), (nu - 1, uhi[-1] - g.u[-1])):      # beyond the first / last u line
        area += w * _clip(cv.get(i, []), -math.inf, math.inf)
    for j, w in ((0, g.v[0] - vlo[0]), (nv - 1, vhi[-1] - g.v[-1])):      # beyond the first / last v line
        area += w * _clip(cu.get(j, []), g.u[0], g.u[-1])
    return float(area)
