"""The wall, its obstacles, the lift-off frame and the landing rule.

World frame as in :mod:`clio_reach`: anchor at the origin, X out of the wall, Z up; lengths in m.
A scene is a list of surfaces; every surface has a smooth signed distance ``d(p)`` [m], positive
in free space, a unit normal ``gradient(p)`` and a flag ``linear`` (d affine in p: the shooting
transcription then also constrains it between the nodes).  The surfaces are the plane
(:class:`Wall`, X = 0, ``d = X``; :class:`Plane`, any plane), the half-cone (:class:`HalfCone`)
and the height map (:class:`~clio_reach.physics.heightmap.HeightMap`, X = h(Y, Z)).  The wall is the
first surface, the obstacles follow.  The paper's rock pillar is a half-cone attached to
the wall: apex ``(0, 1.5, 0)``, vertical axis in the wall plane, radius ``k * (-Z)`` with
``k = 0.1411``; its signed distance is the distance to the cone's flank,
``(rho - k (-Z)) / sqrt(1 + k^2)`` with ``rho`` the horizontal distance to the axis.

The signed-distance functions are written once and evaluated both with numpy (replay,
checks) and with CasADi symbols (the OCP's path constraints): the ``sqrt`` argument selects
the library.

Landing (:func:`landing_weight`): the path keeps every surface's clearance ``thr_i`` except within
the landing radius r of the target pf, where the constraint is relaxed smoothly to the target's
own distance: ``d_i(p) >= thr_i - relax_i w(|p - pf|)``, ``w(s) = max(0, 1 - s^2/r^2)^3`` (C2),
``relax_i = max(0, thr_i - d_i(pf)) + LANDING_SLACK_M``.  Outside r the clearance holds in full,
and the replay checks exactly that (:mod:`clio_reach.jump.simulate`): no surface entered anywhere
farther than r from the target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

EPS_AXIS_M2 = 1e-6  # smoothing of rho = sqrt(dx^2 + dy^2 + eps) on the cone axis [m^2]
LANDING_SLACK_M = 1e-3  # extra relaxation at the target itself [m]: keeps the clearance row
#                         inactive where the terminal constraint p(tf) = pf already holds


@dataclass(frozen=True)
class HalfCone:
    """A cone with vertical axis through ``apex_m`` opening downwards, radius k*(apex_z - Z)."""

    apex_m: tuple = (0.0, 1.5, 0.0)
    radius_per_depth: float = 0.1411
    name: str = "pillar"
    kind: str = "half_cone"
    linear = False
    between_nodes = False  # measured: at the RK4 middles too, the pillar cost 30 % more per solve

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

    def symmetric_about_y0(self) -> bool:
        return abs(self.apex_m[1]) < 1e-12

    def describe(self) -> dict:
        return {"kind": self.kind, "name": self.name, "apex_m": list(self.apex_m),
                "radius_per_depth": self.radius_per_depth}


@dataclass(frozen=True)
class Plane:
    """The plane through ``point_m`` with unit normal ``normal`` [-] into free space:
    d = normal . (p - point)."""

    point_m: tuple = (0.0, 0.0, 0.0)
    normal: tuple = (1.0, 0.0, 0.0)
    name: str = "wall"
    kind = "plane"
    linear = True
    between_nodes = True  # linear: cheap to constrain at the RK4 middles too

    def __post_init__(self):
        n = np.asarray(self.normal, float)
        object.__setattr__(self, "normal", tuple(float(c) for c in n / np.linalg.norm(n)))

    def signed_distance(self, p, sqrt=np.sqrt):
        n, q = self.normal, self.point_m
        return n[0] * (p[0] - q[0]) + n[1] * (p[1] - q[1]) + n[2] * (p[2] - q[2])

    def gradient(self, p):
        return np.array(self.normal)

    def symmetric_about_y0(self) -> bool:
        return abs(self.normal[1]) < 1e-12 and abs(self.point_m[1]) < 1e-12

    def describe(self) -> dict:
        return {"kind": self.kind, "name": self.name, "point_m": list(self.point_m), "normal": list(self.normal)}


@dataclass(frozen=True)
class Wall(Plane):
    """The rock face of the paper: the plane X = 0, free space X > 0."""

    name: str = "wall"

    def __post_init__(self):
        object.__setattr__(self, "point_m", (0.0, 0.0, 0.0))
        object.__setattr__(self, "normal", (1.0, 0.0, 0.0))

    def signed_distance(self, p, sqrt=np.sqrt):
        return p[0]

    def describe(self) -> dict:
        return {"kind": "wall", "name": self.name}


@dataclass(frozen=True)
class Scene:
    """Wall plus obstacles; ``surfaces`` lists the wall first."""

    obstacles: tuple = field(default_factory=tuple)
    wall: object = field(default_factory=Wall)  # Wall, Plane or HeightMap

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
        return all(s.symmetric_about_y0() for s in self.surfaces)

    def describe(self) -> list:
        return [s.describe() for s in self.surfaces]


@dataclass(frozen=True)
class LiftOffFrame:
    """Lift-off frame at p0: n the unit surface normal [-], t the horizontal unit tangent [-],
    b = n x t the second unit tangent [-] (up the surface on a vertical wall)."""

    surface_index: int
    surface_name: str
    distance_m: float
    normal: np.ndarray
    tangent: np.ndarray
    binormal: np.ndarray = None

    @property
    def b(self) -> np.ndarray:
        return self.binormal


def lift_off_frame(scene: Scene, p0) -> LiftOffFrame:
    """Frame of the surface nearest to p0 (the one the foot touches).

    n is the surface normal pointing into free space; t = normalize(z x n) is horizontal, so
    on the plain wall n = +X, t = +Y and b = n x t = +Z.  On a height map n comes from the
    spline's gradient at p0's (Y, Z).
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
    return LiftOffFrame(i, surf.name, float(d[i]), n, t, np.cross(n, t))


def path_thresholds(scene: Scene, p0, clearances_m) -> np.ndarray:
    """Smallest signed distance [m] the path must keep to each surface away from the target.

    Nominally the surface's clearance; the lift-off point touches its own surface, so where p0
    lies within a clearance the path must only stay out of the surface shifted through p0
    (``min(clearance, d(p0))``).  Near the target the OCP relaxes these smoothly within the
    landing radius (:func:`landing_weight`); nowhere else.
    """
    d0 = scene.distances(p0)
    thr = np.array(clearances_m, float).copy()
    return np.minimum(thr, d0)


def landing_weight(dist_sq_m2, radius_m: float, fmax=np.maximum):
    """w = max(0, 1 - s^2/r^2)^3 [-] of the squared distance s^2 [m^2] to the target: 1 at the
    target, 0 beyond the landing radius r [m], twice continuously differentiable."""
    u = fmax(1.0 - dist_sq_m2 / (radius_m * radius_m), 0.0)
    return u * u * u


def landing_relaxation(scene: Scene, pf, thresholds_m) -> np.ndarray:
    """relax_i [m] = max(0, thr_i - d_i(pf)) + LANDING_SLACK_M (numpy; the OCP builds the same
    from its parameters)."""
    return np.maximum(np.asarray(thresholds_m, float) - scene.distances(pf), 0.0) + LANDING_SLACK_M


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
                return f"behind the wall ({-d[0]:.3g} m deep; X = {p[0]:g} m)"
            return f"inside obstacle '{s.name}' ({-d[i]:.3g} m deep, landing tolerance {landing_tol_m:g} m)"
    return None
