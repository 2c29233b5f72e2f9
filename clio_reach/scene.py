"""The wall, its obstacles, and the lift-off frame.

World frame as in :mod:`clio_reach`: anchor at the origin, X out of the wall, Z up; lengths in m.
Every surface is described by a smooth signed distance ``d(p)`` [m], positive in free space.
The wall is the plane X = 0 (``d = X``).  The paper's rock pillar is a half-cone attached to
the wall: apex ``(0, 1.5, 0)``, vertical axis in the wall plane, radius ``k * (-Z)`` with
``k = 0.1411``; its signed distance is the distance to the cone's flank,
``(rho - k (-Z)) / sqrt(1 + k^2)`` with ``rho`` the horizontal distance to the axis.

The signed-distance functions are written once and evaluated both with numpy (replay,
checks) and with CasADi symbols (the OCP's path constraints): the ``sqrt`` argument selects
the library.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

EPS_AXIS_M2 = 1e-6  # smoothing of rho = sqrt(dx^2 + dy^2 + eps) on the cone axis [m^2]


@dataclass(frozen=True)
class HalfCone:
    """A cone with vertical axis through ``apex_m`` opening downwards, radius k*(apex_z - Z)."""

    apex_m: tuple = (0.0, 1.5, 0.0)
    radius_per_depth: float = 0.1411
    name: str = "pillar"
    kind: str = "half_cone"

    def signed_distance(self, p, sqrt=np.sqrt):
        """Signed distance [m] from p to the flank (negative inside), numpy or CasADi."""
        ax, ay, az = self.apex_m
        k = self.radius_per_depth
        dx = p[0] - ax
        dy = p[1] - ay
        rho = sqrt(dx * dx + dy * dy + EPS_AXIS_M2)
        return (rho - k * (az - p[2])) / math.sqrt(1.0 + k * k)

    def gradient(self, p):
        """Unit outward normal [-] of the flank at (or nearest to) p, numpy."""
        ax, ay, _ = self.apex_m
        k = self.radius_per_depth
        dx, dy = p[0] - ax, p[1] - ay
        rho = math.sqrt(dx * dx + dy * dy + EPS_AXIS_M2)
        g = np.array([dx / rho, dy / rho, k])
        return g / np.linalg.norm(g)

    def describe(self) -> dict:
        return {"kind": self.kind, "name": self.name, "apex_m": list(self.apex_m),
                "radius_per_depth": self.radius_per_depth}


@dataclass(frozen=True)
class Wall:
    """The rock face: the plane X = 0, free space X > 0."""

    name: str = "wall"

    def signed_distance(self, p, sqrt=np.sqrt):
        return p[0]

    def gradient(self, p):
        return np.array([1.0, 0.0, 0.0])

    def describe(self) -> dict:
        return {"kind": "wall", "name": self.name}


@dataclass(frozen=True)
class Scene:
    """Wall plus obstacles; ``surfaces`` lists the wall first."""

    obstacles: tuple = field(default_factory=tuple)
    wall: Wall = field(default_factory=Wall)

    @property
    def surfaces(self) -> tuple:
        return (self.wall,) + tuple(self.obstacles)

    def distances(self, p) -> np.ndarray:
        """Signed distances [m] of p (shape (3,) or (n, 3)) to every surface, shape (n_surf, ...)."""
        p = np.asarray(p, float)
        pt = p.T
        return np.array([s.signed_distance(pt) for s in self.surfaces])

    def is_symmetric_about_y0(self) -> bool:
        """True when the scene is unchanged by Y -> -Y (only the wall, or obstacles on Y = 0)."""
        return all(abs(o.apex_m[1]) < 1e-12 for o in self.obstacles)

    def describe(self) -> list:
        return [s.describe() for s in self.surfaces]


@dataclass(frozen=True)
class LiftOffFrame:
    """Lift-off frame at p0: n the unit surface normal [-], t the horizontal unit tangent [-]."""

    surface_index: int
    surface_name: str
    distance_m: float
    normal: np.ndarray
    tangent: np.ndarray


def lift_off_frame(scene: Scene, p0) -> LiftOffFrame:
    """Frame of the surface nearest to p0 (the one the foot touches).

    n is the surface normal pointing into free space; t = normalize(z x n) is horizontal, so
    on the plain wall n = +X and t = +Y.
    """
    p0 = np.asarray(p0, float)
    d = scene.distances(p0)
    i = int(np.argmin(np.abs(d)))
    surf = scene.surfaces[i]
    n = surf.gradient(p0)
    t = np.cross([0.0, 0.0, 1.0], n)
    norm_t = np.linalg.norm(t)
    if norm_t < 1e-9:
        raise ValueError("the surface at p0 is horizontal: no horizontal tangent")
    t = t / norm_t
    return LiftOffFrame(i, surf.name, float(d[i]), n, t)


def landing_thresholds(scene: Scene, p0, pf, clearances_m, landing_tol_m: float) -> np.ndarray:
    """Smallest signed distance [m] the path must keep to each surface for a jump p0 -> pf.

    Nominally the surface's clearance.  A target within ``landing_tol_m`` of a surface is a
    landing on it and the lift-off point touches its own surface: for those surfaces the path
    must only stay out of the surface shifted through that point, so the threshold is
    ``min(clearance, d(point))``.
    """
    d0 = scene.distances(p0)
    df = scene.distances(pf)
    thr = np.array(clearances_m, float).copy()
    for i in range(len(thr)):
        if abs(df[i]) <= landing_tol_m:
            thr[i] = min(thr[i], df[i])
        if d0[i] < thr[i]:
            thr[i] = min(thr[i], d0[i])
    return thr


def target_exclusion(scene: Scene, p, clearances_m, landing_tol_m: float):
    """Reason why a target cannot be planned for (behind the wall, above the anchor, inside an
    obstacle), or None when it is admissible."""
    p = np.asarray(p, float)
    if p[2] > 0.0:
        return f"above the anchor (Z = {p[2]:g} m > 0)"
    d = scene.distances(p)
    for i, s in enumerate(scene.surfaces):
        if d[i] < -landing_tol_m:
            if i == 0:
                return f"behind the wall (X = {p[0]:g} m < 0)"
            return f"inside obstacle '{s.name}' ({-d[i]:.3g} m deep, landing tolerance {landing_tol_m:g} m)"
    return None
