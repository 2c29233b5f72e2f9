"""Targets on a surface: a (Y, Z) grid on the wall (or a named surface), each at a standoff.

A surface target at (Y, Z) is the point ``(X_s(Y, Z) + standoff, Y, Z)`` [m], with X_s the
surface's front X at (Y, Z): the largest X where its signed distance changes sign (the face seen
from free space).  The standoff is taken *along X*, the distance the OCP constrains on a height
map (:mod:`clio_reach.physics.heightmap`): the grid stays regular in (Y, Z) -- the axes of the front-view
map -- and on a plane wall X = 0 the targets are the paper's box at that X.  Along the normal the
centre of mass stands ``standoff * cos(theta)`` off the rock, theta the local slope.

The sweep plans a surface grid as one "X layer": its chains (:func:`clio_reach.sweeps.grid_chains.make_chains`)
run along Z through the Y nearest p0, with branches along Y, exactly as on a box grid.

Landing patches (:class:`Patch`, ``[sweep.surface_grid] patch_m``): the CLIO authors aim at a
square of side s around a point rather than at the point.  The patch of target pf is the set of
landing points

    c = pf + a e1 + b e2 + sigma e_X,   |a|, |b| <= s/2,   |d(c - standoff e_X)| <= foot_tol,

with (e1, e2) the surface's tangent plane at the target's foot pf - standoff e_X (e1 = the
horizontal tangent, e2 = n x e1: +Y and +Z on the plane wall), d the surface's signed distance
and e_X the standoff's direction: the square of side s in the tangent plane, and the foot
(the landing point less the standoff) within ``foot_tol`` of the surface itself (on a height map
the square leaves the curved rock; the foot condition follows it).  A patch is reachable when
some landing point inside it is.  A patch of side 0 is the point target pf: no tolerance.

A patch is a set of *foot* points.  With a foot offset (``robot.foot_offset_m`` = r_leg > 0) the
targets and p0 are foot points q and the plan's points the centre of mass
``com(q) = q + r_leg nu(q)`` (:func:`clio_reach.physics.leg.com_from_foot`, about the first
anchor): the OCP lands the CoM at com(q) with q in the patch (:func:`com_point`, the same
expression in the NLP), and a landing p is judged by its foot ``foot_point(p)``, the inverse map
(:func:`landing_distance`).  Without an offset both maps are the identity: the points above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .leg import com_from_foot, foot_from_com

X_SEARCH_M = (-30.0, 30.0)  # X range scanned for a surface's front [m]


@dataclass(frozen=True)
class SurfaceGrid:
    """Targets on a surface: Y and Z values [m], the standoff [m] along X, the surface's name."""

    y_m: tuple
    z_m: tuple
    standoff_m: float = 0.24
    surface: str = "wall"
    patch_m: float = 0.0       # side of the landing patch around every target [m]; 0: points
    foot_tol_m: float = 0.02   # a patch's foot within this of the surface [m]

    def patch(self) -> "Patch | None":
        """The landing patch of every target, or None for point targets (side 0)."""
        if self.patch_m <= 0.0:
            return None
        return Patch(self.patch_m, self.foot_tol_m, self.standoff_m, self.surface)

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


E_X = np.array([1.0, 0.0, 0.0])  # the standoff's direction (see the module docstring)


@dataclass(frozen=True)
class Patch:
    """A landing patch (module docstring): side_m [m] of the square in the surface's tangent plane
    at the target, foot_tol_m [m] on the foot's signed distance to the surface, the standoff
    [m] along X between the foot and the landing point, the surface's name."""

    side_m: float = 0.0
    foot_tol_m: float = 0.02
    standoff_m: float = 0.24
    surface: str = "wall"

    @property
    def half_m(self) -> float:
        return 0.5 * self.side_m

    def surface_index(self, scene) -> int:
        for i, s in enumerate(scene.surfaces):
            if s.name == self.surface:
                return i
        raise ValueError(f"no surface named {self.surface!r} in the scene")

    def axes(self, scene, pf) -> tuple[np.ndarray, np.ndarray]:
        """(e1, e2) [-]: the unit tangents of the surface at the foot of target pf, e1
        horizontal, e2 = n x e1 (+Y and +Z on the plane wall X = 0)."""
        surf = scene.surfaces[self.surface_index(scene)]
        n = np.asarray(surf.gradient(np.asarray(pf, float) - self.standoff_m * E_X), float)
        e1 = np.cross([0.0, 0.0, 1.0], n)
        e1 = e1 / np.linalg.norm(e1)
        return e1, np.cross(n, e1)

    def nearest(self, scene, pf, q) -> np.ndarray:
        """A point [m] of the patch of target pf nearest the landing point q: q's coordinates
        (a, b, sigma) along (e1, e2, e_X) from pf, a and b clamped to the square, sigma to the
        foot tolerance (d is affine along X on planes and height maps).  q itself when inside;
        outside, |q - nearest| is at least the Euclidean distance to the patch (exactly it on a
        plane wall, whose axes are orthogonal)."""
        pf, q = np.asarray(pf, float), np.asarray(q, float)
        e1, e2 = self.axes(scene, pf)
        a, b, sig = np.linalg.solve(np.column_stack([e1, e2, E_X]), q - pf)
        h = self.half_m
        a, b = float(np.clip(a, -h, h)), float(np.clip(b, -h, h))
        surf = scene.surfaces[self.surface_index(scene)]
        foot = pf + a * e1 + b * e2 - self.standoff_m * E_X
        d0 = float(surf.signed_distance(foot))
        slope = float(surf.signed_distance(foot + E_X)) - d0
        t = self.foot_tol_m
        lo, hi = sorted(((-t - d0) / slope, (t - d0) / slope))
        return pf + a * e1 + b * e2 + float(np.clip(sig, lo, hi)) * E_X

    def reach_radius_m(self, scene, params=None) -> float | None:
        """An upper bound [m] on |c - pf| over the patch's landing points c, or None when none is
        certified.  On a plane (normal n): c - pf = a e1 + b e2 + sigma e_X with e1, e2
        orthonormal in the plane and n_X sigma the foot's distance, so |c - pf| <= s/sqrt(2) +
        foot_tol / |n_X|; on a curved surface the foot follows the relief: None.  With a foot
        offset r_leg (``params.foot_offset_m``) c and pf are centres of mass, com(q) = q + r_leg
        nu(q): |com(q) - com(q_f)| <= |q - q_f| + r_leg |nu(q) - nu(q_f)|, and |nu| <= sqrt(2)
        (:func:`~clio_reach.physics.leg.rope_normal`) adds 2 sqrt(2) r_leg."""
        surf = scene.surfaces[self.surface_index(scene)]
        if not getattr(surf, "linear", False):
            return None
        n_x = abs(float(surf.gradient(np.zeros(3))[0]))
        r_leg = 0.0 if params is None else float(params.foot_offset_m)
        return math.sqrt(2.0) * self.half_m + self.foot_tol_m / n_x + 2.0 * math.sqrt(2.0) * r_leg

    def foot_landing(self, qf, e1, e2, sig):
        """The foot landing point [m] of the offsets sig = (a, b, sigma) from the foot target qf
        along (e1, e2, e_X) (numbers, or CasADi expressions in the NLP)."""
        return qf + sig[0] * e1 + sig[1] * e2 + sig[2] * E_X

    def distance_m(self, scene, pf, q) -> float:
        """Distance [m] from the landing point q to the patch of target pf (0 inside; see
        :meth:`nearest`)."""
        return float(np.linalg.norm(np.asarray(q, float) - self.nearest(scene, pf, q)))


def com_point(params, q, fn=None):
    """The centre of mass [m] of the robot (``params``, a RobotParams) whose foot point is q:
    q + r_leg nu(q) about the first anchor, q itself without a foot offset; ``fn``: the
    functions it is written in (:class:`clio_reach.physics.leg.Symbolic` in an NLP)."""
    args = (q, params.ropes[0].position_m, params.foot_offset_m)
    return com_from_foot(*args) if fn is None else com_from_foot(*args, fn=fn)


def foot_point(params, c) -> np.ndarray:
    """The foot point [m] whose centre of mass is c (the inverse of :func:`com_point`)."""
    return foot_from_com(c, params.ropes[0].position_m, params.foot_offset_m)


def landing_distance(scene, params, patch: "Patch | None", pf):
    """p -> the distance [m] of the landing centre of mass p from the target of CoM pf: |p - pf|
    for a point target (``patch`` None); for a landing patch the distance of p's foot point
    from the patch of pf's foot point (:meth:`Patch.distance_m`; the patch is a set of foot
    points, the module docstring).  The rule the sweep's replay verifies and ``validate``
    re-checks."""
    pf = np.asarray(pf, float)
    if patch is None:
        return lambda p: float(np.linalg.norm(np.asarray(p, float) - pf))
    qf = foot_point(params, pf)
    return lambda p: patch.distance_m(scene, qf, foot_point(params, p))
