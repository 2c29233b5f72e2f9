"""Targets on a surface: a (Y, Z) grid on the wall (or a named surface), each at a standoff.

A surface target at (Y, Z) is the point ``(X_s(Y, Z) + standoff, Y, Z)`` [m], with X_s the
surface's front X at (Y, Z): the largest X where its signed distance changes sign (the face seen
from free space).  The standoff is taken *along X*, the distance the OCP constrains on a height
map (:mod:`clio_reach.physics.heightmap`): the grid stays regular in (Y, Z) -- the axes of the front-view
map -- and on a plane wall X = 0 the targets are the paper's box at that X.  Along the normal the
centre of mass stands ``standoff * cos(theta)`` off the rock, theta the local slope.

The sweep plans a surface grid as one "X layer": its chains (:func:`clio_reach.sweeps.chains.make_chains`)
run along Z through the Y nearest p0, with branches along Y, exactly as on a box grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

X_SEARCH_M = (-30.0, 30.0)  # X range scanned for a surface's front [m]


@dataclass(frozen=True)
class SurfaceGrid:
    """Targets on a surface: Y and Z values [m], the standoff [m] along X, the surface's name."""

    y_m: tuple
    z_m: tuple
    standoff_m: float = 0.24
    surface: str = "wall"

    @property
    def x_m(self) -> tuple:
        """One X layer: the standoff stands for the surface's X (see :func:`target_point`)."""
        return (self.standoff_m,)

    def __len__(self):
        return len(self.y_m) * len(self.z_m)


def surface_front_x(surface, y: float, z: float) -> float:
    """X [m] of the surface's front at (Y, Z): d(X_s, Y, Z) = 0, the largest such X."""
    if getattr(surface, "kind", "") == "heightmap":
        return float(surface.height(y, z))
    if hasattr(surface, "normal") and abs(surface.normal[0]) > 1e-12 and surface.linear:
        n, q = surface.normal, surface.point_m
        return float(q[0] - (n[1] * (y - q[1]) + n[2] * (z - q[2])) / n[0])
    xs = np.linspace(X_SEARCH_M[1], X_SEARCH_M[0], 1201)
    d = np.asarray(surface.signed_distance(np.vstack([xs, np.full_like(xs, y), np.full_like(xs, z)])))
    inside = np.nonzero(d <= 0.0)[0]
    if inside.size == 0 or inside[0] == 0:
        return float("nan")
    from scipy.optimize import brentq

    i = inside[0]
    return float(brentq(lambda x: float(surface.signed_distance(np.array([x, y, z]))), xs[i], xs[i - 1], xtol=1e-9))


def find_surface(scene, name: str):
    for s in scene.surfaces:
        if s.name == name:
            return s
    return None


def target_point(cfg, x: float, y: float, z: float) -> np.ndarray:
    """The target [m] of grid node (x, y, z): itself on a box grid; on a surface grid the
    surface's front at (y, z) plus the standoff along X (x is the standoff)."""
    g = cfg.sweep.grid
    if isinstance(g, SurfaceGrid):
        surf = find_surface(cfg.scene, g.surface)
        return np.array([surface_front_x(surf, y, z) + x, y, z])
    return np.array([x, y, z])
