"""The sweep's grid as warm-start chains: its axes, the chains through it, and its neighbours.

For every X a *spine* runs along Z outwards from p0's Z through the target of each (X, Z)
nearest p0's Y, and from each spine target *branches* run outwards along Y (:func:`make_chains`);
a symmetric sweep plans the +Y half and mirrors it (:func:`mirrored_row`).  How each target of a
chain is planned: :mod:`clio_reach.sweeps.chains`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..config import Config, grid_y_m
from ..physics.scene import target_exclusion
from ..physics.targets import SurfaceGrid, target_point
from ..keys import KEY_DECIMALS, key_round


def sweep_axes(cfg: Config):
    """(x values, y values, z values, mirror?) of the sweep: mirror only when the scene and the
    robot's anchors are symmetric about Y = 0 and p0 lies on that plane; otherwise both Y halves
    are swept."""
    g = cfg.sweep.grid
    mirror = abs(cfg.p0_m[1]) < 1e-12 and mirror_allowed(cfg)
    ys = sorted(set(grid_y_m(v) for v in g.y_m))
    if mirror:
        ys = [y for y in ys if y >= 0.0]
    else:
        ys = sorted(set(ys) | set(-y + 0.0 for y in ys))
    return np.array(sorted(g.x_m)), np.array(ys), np.array(sorted(g.z_m)), mirror


def mirror_allowed(cfg: Config) -> bool:
    """Whether ``cfg``'s jumps may be mirrored about Y = 0: ``sweep.mirror`` is not "no", and the
    scene's surfaces and every anchor are unchanged by Y -> -Y (the rule of a sweep's targets
    and of a jump graph's nodes, :mod:`clio_reach.sweeps.graph_mirror`)."""
    return (cfg.sweep.mirror != "no" and cfg.scene.is_symmetric_about_y0()
            and cfg.robot.is_symmetric_about_y0())


@dataclass(frozen=True)
class Chain:
    """Targets [m] planned in this order, each warm-started from the state the one before left;
    the first from the state after target ``parent_index`` of chain ``parent`` (an index into
    the list of chains; None: a fresh start)."""
    targets: np.ndarray
    parent: int | None = None
    parent_index: int = 0

    def __len__(self) -> int:
        return len(self.targets)


def make_chains(cfg: Config, xs, ys, zs):
    """Warm-start chains of the admissible targets, and the excluded targets with their reasons.

    For every X, a *spine* runs along Z outwards from p0's Z (one chain downwards, one upwards)
    through the target of each (X, Z) nearest p0's Y; from each spine target, *branches* run
    along Y outwards (one per side).  Every branch thus starts from a planned neighbour one
    grid step away instead of a cold guess (measured on the paper grid: the 108 Y = 0 targets
    took ~100 iterations each from cold starts, ~24 along the spine).  Spines come first in the
    list, so a branch's parent always precedes it.  A surface grid
    (:class:`~clio_reach.physics.targets.SurfaceGrid`) is one X layer: each (Y, Z) node's target lies
    on the surface plus the standoff (:func:`~clio_reach.physics.targets.target_point`)."""
    y0, z0 = cfg.p0_m[1], cfg.p0_m[2]
    clear = [cfg.checks.wall_clearance_m] + [cfg.checks.obstacle_clearance_m] * len(cfg.scene.obstacles)
    spines, branches, excluded = [], [], []
    for x in xs:
        nodes = []  # (z, spine target, [branch targets, one list per side])
        for z in zs:
            ok = []
            for y in ys:
                p = target_point(cfg, x, y, z)
                why = ("no surface at this (Y, Z)" if not np.all(np.isfinite(p))
                       else target_exclusion(cfg.scene, p, clear, cfg.checks.landing_tol_m))
                if why is None and np.linalg.norm(p - np.asarray(cfg.p0_m)) < 1e-6:
                    why = "target is the lift-off point"
                if why:
                    excluded.append((p, why))
                else:
                    ok.append(p)
            if not ok:
                continue
            root = min(ok, key=lambda p: (abs(p[1] - y0), p[1] < y0))
            up = [p for p in ok if p[1] > root[1]]
            down = sorted((p for p in ok if p[1] < root[1]), key=lambda p: -p[1])
            nodes.append((z, root, [side for side in (up, down) if side]))
        below = sorted((n for n in nodes if n[0] <= z0), key=lambda n: -n[0])
        above = sorted((n for n in nodes if n[0] > z0), key=lambda n: n[0])
        for part in (below, above):
            if not part:
                continue
            spine = len(spines)
            spines.append(np.array([n[1] for n in part]))
            for i, (_, _, sides) in enumerate(part):
                branches += [(np.array(side), spine, i) for side in sides]
    return [Chain(t) for t in spines] + [Chain(t, parent, i) for t, parent, i in branches], excluded


def mirrored_row(row: dict, lift_off: bool = False) -> dict:
    """The row of the target mirrored about Y = 0 (Fut negated, so the plan replays as is; no
    plan vector).  ``lift_off``: the lift-off point is mirrored too (a jump graph's node at
    Y != 0, :mod:`clio_reach.sweeps.graph_mirror`), with its frame: n and the landing point
    mirrored, t into minus its mirror image (:meth:`~clio_reach.jump.ocp.Transcription.
    mirror_negated`); a sweep's p0 lies on Y = 0, its own mirror image."""
    m = dict(row)
    m["y_m"] = -row["y_m"] + 0.0
    m["mirrored"] = True
    if row.get("fut_N") is not None and not _isnan(row.get("fut_N")):
        m["fut_N"] = -row["fut_N"] + 0.0
    if row.get("land_y_m") is not None:
        m["land_y_m"] = -row["land_y_m"] + 0.0
    for k in ("sol_w", "sol_lam_x", "sol_lam_g"):
        m[k] = None
    if lift_off:
        if row.get("p0_y_m") is not None:
            m["p0_y_m"] = -row["p0_y_m"] + 0.0
        for k, sign in (("p0_m", 1.0), ("normal", 1.0), ("tangent", -1.0)):
            v = row.get(k)
            if v is not None and len(v) == 3:
                m[k] = [sign * float(v[0]) + 0.0, -sign * float(v[1]) + 0.0, sign * float(v[2]) + 0.0]
    return m


def _isnan(v):
    return isinstance(v, float) and math.isnan(v)


def grid_neighbours(key, steps, cfg: Config | None = None):
    """The 6 grid neighbours of a (x, y, z) key given the grid steps (dx, dy, dz); on a surface
    grid (``cfg``'s) the 4 neighbours along Y and Z, each at its own X on the surface."""
    x, y, z = key
    surface = cfg is not None and isinstance(cfg.sweep.grid, SurfaceGrid)
    out = []
    for i, s in enumerate(steps):
        if surface and i == 0:
            continue
        for sign in (-1, 1):
            n = [x, y, z]
            n[i] = key_round(n[i] + sign * s)
            if surface:
                n[0] = key_round(target_point(cfg, cfg.sweep.grid.standoff_m, n[1], n[2])[0])
            out.append(tuple(n))
    return out


def grid_step(values) -> float:
    """The smallest spacing [m] of a grid's values along one axis, compared at the key precision
    (1 for a single value): the step of :func:`grid_neighbours`."""
    v = np.unique(np.round(np.asarray(values, float), KEY_DECIMALS))
    d = np.diff(v)
    return float(d.min()) if d.size else 1.0


def default_jobs(jobs: int) -> int:
    return jobs if jobs and jobs > 0 else (os.cpu_count() or 1)
