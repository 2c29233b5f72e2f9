"""``[graph]``: the landing patches of a jump graph (``clio-reach graph``, :mod:`clio_reach.sweeps.graph`),
parsed and checked here (:class:`GraphSettings`, :func:`parse_graph`).

The nodes are a (Y, Z) lattice on a surface, read as ``[sweep.surface_grid]`` is (the same keys:
``y_m``, ``z_m``, ``standoff_m``, ``surface``, ``patch_m``, ``foot_tol_m``); a node's point is
the surface's front at its (Y, Z) plus the standoff along X.  Beside them:

* ``cost``: a landing cost per node, >= 0 (``inf``: a forbidden patch, never a landing, never a
  start), added to a route's objective for every landing there.  Inline as a list of rows, one
  row per Z value of the lattice (in its order) and one column per Y value, or the path of a
  ``.npz`` (its array ``cost``, or its only array) or ``.csv`` file (comma-separated, the same
  rows and columns) relative to the config's folder.  Absent: every cost 0.
* ``forbidden``: regions in (Y, Z), each a rectangle ``{ y_m = [lowest, highest], z_m = [lowest,
  highest] }`` [m] or a polygon ``{ polygon_m = [[y, z], [y, z], [y, z], ...] }`` [m] (at least 3
  finite vertices, in order, either way round; closed by its last edge back to the first); a node
  inside one (its edges included) is forbidden.
* ``objective``: what every edge's plan minimises, ``"cost"`` (the jump cost of ``[weights]``),
  ``"energy"`` (the winch energy) or ``"time"`` (tf): ``weights.objective``
  (:class:`~clio_reach.jump.ocp.Weights`) for the graph's edges.  Absent: ``weights.objective``
  (by default "cost").  A route that minimises the energy (the time) over edges planned for
  another objective says so (:func:`clio_reach.sweeps.route.objective_note`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..jump.ocp import OBJECTIVES
from ..physics.targets import SurfaceGrid
from .surface_grid import _surface_grid
from .values import _check_keys, _coord

GRAPH_KEYS = ("cost", "forbidden", "objective")
MAX_POLYGON_VERTICES = 1000   # vertices of one forbidden polygon
MAX_GRAPH_NODES = 5000    # nodes of a lattice (its pairs: N^2)
NODE_TOL_M = 1e-6         # a (Y, Z) within this of a node is that node [m]


@dataclass(frozen=True)
class GraphSettings:
    """``[graph]``: the lattice (a :class:`~clio_reach.physics.targets.SurfaceGrid`), the
    landing cost per node (``cost[iz][iy]``, one row per Z value, ``inf``: forbidden), where it
    came from (``cost_source``: "", "inline" or the file's path), the forbidden rectangles
    ``((y_lo, y_hi), (z_lo, z_hi))`` [m] and polygons ``((y, z), ...)`` [m], and the edges'
    objective (None: not given, ``weights.objective``'s)."""

    lattice: SurfaceGrid
    cost: tuple = ()
    cost_source: str = ""
    forbidden: tuple = field(default_factory=tuple)
    polygons: tuple = field(default_factory=tuple)
    objective: str | None = None

    @property
    def y_m(self) -> tuple:
        return tuple(self.lattice.y_m)

    @property
    def z_m(self) -> tuple:
        return tuple(self.lattice.z_m)

    def costs(self) -> np.ndarray:
        """The landing cost of every node, shape (len(z_m), len(y_m)), inf where forbidden (by the
        cost map or a rectangle)."""
        ny, nz = len(self.y_m), len(self.z_m)
        c = np.zeros((nz, ny)) if not self.cost else np.array(self.cost, float)
        for iz, z in enumerate(self.z_m):
            for iy, y in enumerate(self.y_m):
                if self.in_forbidden_region(y, z):
                    c[iz, iy] = math.inf
        return c

    def in_forbidden_region(self, y: float, z: float) -> bool:
        """Is (y, z) [m] inside (or within NODE_TOL_M of) a forbidden rectangle or polygon? (The
        test of :meth:`costs`, also for a point off the lattice: the joint route check's.)"""
        for (ylo, yhi), (zlo, zhi) in self.forbidden:
            if ylo - NODE_TOL_M <= y <= yhi + NODE_TOL_M and zlo - NODE_TOL_M <= z <= zhi + NODE_TOL_M:
                return True
        return any(in_polygon(poly, y, z) for poly in self.polygons)

    def nodes(self) -> list:
        """[(iy, iz, y [m], z [m])] of every node, Z outer, Y inner."""
        return [(iy, iz, y, z) for iz, z in enumerate(self.z_m) for iy, y in enumerate(self.y_m)]

    def node_of(self, y: float, z: float, fieldname: str = "--from") -> tuple:
        """(iy, iz) of the node at (y, z) [m]; InputError naming ``fieldname`` when it is off the
        lattice."""
        iy = _index(self.y_m, y)
        iz = _index(self.z_m, z)
        if iy is None or iz is None:
            ys, zs = self.y_m, self.z_m
            raise InputError(fieldname, [y, z], f"a node of the [graph] lattice: Y in {_axis_text(ys)}, "
                             f"Z in {_axis_text(zs)} [m]")
        return iy, iz


def in_polygon(poly, y: float, z: float, tol_m: float = NODE_TOL_M) -> bool:
    """(y, z) [m] inside the polygon ``poly`` ((y, z) vertices [m], in order) or within ``tol_m``
    [m] of its boundary (the edges are inside, as a rectangle's)."""
    n = len(poly)
    inside = False
    for k in range(n):
        (ya, za), (yb, zb) = poly[k], poly[(k + 1) % n]
        dy, dz = yb - ya, zb - za
        L2 = dy * dy + dz * dz
        t = 0.0 if L2 == 0.0 else min(1.0, max(0.0, ((y - ya) * dy + (z - za) * dz) / L2))
        if math.hypot(y - (ya + t * dy), z - (za + t * dz)) <= tol_m:
            return True  # on an edge
        if (za > z) != (zb > z) and y < ya + (z - za) * dy / dz:  # a crossing of the ray to +Y
            inside = not inside
    return inside


def _index(values, v) -> int | None:
    for i, x in enumerate(values):
        if abs(x - v) <= NODE_TOL_M:
            return i
    return None


def _axis_text(values) -> str:
    vs = sorted(values)
    if len(vs) > 2:
        steps = np.diff(vs)
        if np.allclose(steps, steps[0], atol=1e-9):
            return f"{vs[0]:g} .. {vs[-1]:g} every {steps[0]:g}"
    return "{" + ", ".join(f"{v:g}" for v in vs) + "}"


def parse_graph(table, scene, base=None) -> GraphSettings | None:
    """``[graph]`` (None when absent); ``base``: the folder a cost file's relative path is
    resolved against (the config's)."""
    if table is None:
        return None
    if not isinstance(table, dict):
        raise InputError("graph", table, "a table with y_m, z_m and optionally standoff_m, patch_m, cost, forbidden")
    lattice = _surface_grid({k: v for k, v in table.items() if k not in GRAPH_KEYS}, scene, "graph", GRAPH_KEYS)
    n = len(lattice.y_m) * len(lattice.z_m)
    if n > MAX_GRAPH_NODES:
        raise InputError("graph", f"{len(lattice.y_m)} x {len(lattice.z_m)} = {n} nodes",
                         f"at most {MAX_GRAPH_NODES} nodes (Y values x Z values)", "a coarser lattice")
    if len(set(lattice.y_m)) != len(lattice.y_m) or len(set(lattice.z_m)) != len(lattice.z_m):
        raise InputError("graph.y_m" if len(set(lattice.y_m)) != len(lattice.y_m) else "graph.z_m",
                         list(lattice.y_m if len(set(lattice.y_m)) != len(lattice.y_m) else lattice.z_m),
                         "distinct values [m]")
    cost, source = (), ""
    if "cost" in table:
        arr, source = _cost(table["cost"], base)
        shape = (len(lattice.z_m), len(lattice.y_m))
        if arr.shape != shape:
            raise InputError("graph.cost", f"{' x '.join(str(s) for s in arr.shape)} values",
                             f"one row per Z value and one column per Y value of the lattice: "
                             f"{shape[0]} x {shape[1]}")
        cost = tuple(tuple(float(v) for v in row) for row in arr)
    forbidden, polygons = _forbidden(table.get("forbidden", []))
    objective = table.get("objective")
    if objective is not None and objective not in OBJECTIVES:
        raise InputError("graph.objective", objective, ", ".join(repr(o) for o in OBJECTIVES))
    return GraphSettings(lattice=lattice, cost=cost, cost_source=source, forbidden=forbidden, polygons=polygons,
                         objective=objective)


def _cost(value, base) -> tuple:
    """(array, source) of ``graph.cost``: inline rows, or an .npz / .csv file; every value a
    number >= 0 or inf."""
    f = "graph.cost"
    if isinstance(value, str):
        arr = _cost_file(value, base)
        source = value
    elif isinstance(value, list) and value and all(isinstance(r, list) for r in value):
        if len({len(r) for r in value}) != 1:
            raise InputError(f, f"rows of {sorted({len(r) for r in value})} values", "rows of one length")
        for i, row in enumerate(value):
            for j, v in enumerate(row):
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise InputError(f"{f}[{i}][{j}]", v, "a number >= 0, or inf (a forbidden patch)")
        arr, source = np.array(value, float), "inline"
    else:
        raise InputError(f, value, "a list of rows (one per Z value of the lattice, one column per Y "
                         "value), or the path of an .npz or .csv file")
    bad = np.argwhere(~(arr >= 0))  # NaN and negative values (inf >= 0 holds)
    if bad.size:
        i, j = (int(k) for k in bad[0])
        raise InputError(f"{f}[{i}][{j}]", float(arr[i, j]), "a number >= 0, or inf (a forbidden patch)")
    return arr, source


def _cost_file(name: str, base) -> np.ndarray:
    f = "graph.cost"
    p = Path(name).expanduser()
    tried = [p] if p.is_absolute() or base is None else [Path(base) / p, p]
    path = next((t for t in tried if t.is_file()), None)
    if path is None:
        raise InputError(f, name, "an existing .npz or .csv file, relative to the config's folder (tried "
                         + " or ".join(str(t) for t in dict.fromkeys(tried)) + ")")
    try:
        if path.stat().st_size > 50_000_000:
            raise InputError(f, name, "a cost file of at most 50 MB")
        if path.suffix.lower() == ".npz":
            with np.load(path, allow_pickle=False) as z:
                keys = list(z.keys())
                key = "cost" if "cost" in keys else (keys[0] if len(keys) == 1 else None)
                if key is None:
                    raise InputError(f, name, "an .npz file with an array 'cost' (or a single array)")
                arr = np.asarray(z[key], float)
        elif path.suffix.lower() == ".csv":
            arr = np.loadtxt(path, delimiter=",", ndmin=2, dtype=float)
        else:
            raise InputError(f, name, "an .npz or .csv file")
    except InputError:
        raise
    except (OSError, ValueError) as exc:
        raise InputError(f, name, "a readable .npz or .csv file of numbers", type(exc).__name__ + ": "
                         + str(exc)[:120]) from None
    if arr.ndim != 2:
        raise InputError(f, name, "a 2-D array (one row per Z value, one column per Y value)")
    return arr


FORBIDDEN_FORMS = "a rectangle { y_m = [lowest, highest], z_m = [lowest, highest] } or a polygon { polygon_m = [[y, z], ...] }"


def _forbidden(value) -> tuple:
    """(rectangles, polygons) of ``graph.forbidden``."""
    f = "graph.forbidden"
    if not isinstance(value, list):
        raise InputError(f, value, "a list of tables, each " + FORBIDDEN_FORMS)
    rects, polys = [], []
    for i, r in enumerate(value):
        fi = f"{f}[{i}]"
        if not isinstance(r, dict):
            raise InputError(fi, r, FORBIDDEN_FORMS)
        if "polygon_m" in r:
            _check_keys(fi + ".", r, ("polygon_m",))
            polys.append(_polygon(fi + ".polygon_m", r["polygon_m"]))
            continue
        _check_keys(fi + ".", r, ("y_m", "z_m", "polygon_m"))
        box = []
        for k in ("y_m", "z_m"):
            b = r.get(k)
            if not isinstance(b, list) or len(b) != 2:
                raise InputError(f"{fi}.{k}", "(missing)" if b is None else b, "[lowest, highest] [m]")
            lo, hi = (_coord(f"{fi}.{k}[{j}]", v) for j, v in enumerate(b))
            if lo > hi:
                raise InputError(f"{fi}.{k}", b, "[lowest, highest] with lowest <= highest [m]")
            box.append((lo, hi))
        rects.append(tuple(box))
    return tuple(rects), tuple(polys)


def _polygon(f: str, value) -> tuple:
    """The vertices ((y, z) [m], finite) of a forbidden polygon: at least 3, not all on one line."""
    allowed = "a list of at least 3 vertices [y, z] [m] (finite numbers), not all on one line"
    if not isinstance(value, list) or len(value) < 3:
        raise InputError(f, value, allowed)
    if len(value) > MAX_POLYGON_VERTICES:
        raise InputError(f, f"{len(value)} vertices", f"at most {MAX_POLYGON_VERTICES} vertices")
    pts = []
    for j, v in enumerate(value):
        if not isinstance(v, list) or len(v) != 2:
            raise InputError(f"{f}[{j}]", v, "a vertex [y, z] [m]")
        pts.append(tuple(float(_coord(f"{f}[{j}][{k}]", c)) for k, c in enumerate(v)))
    a = np.array(pts)
    area2 = float(np.sum(a[:, 0] * np.roll(a[:, 1], -1) - np.roll(a[:, 0], -1) * a[:, 1]))
    if abs(area2) <= 1e-12:
        raise InputError(f, value, allowed + " (this one has no area)")
    return tuple(pts)
