"""Figures of the paper that combine several plans: the targets figure (paper, Fig. "targets":
the jumps of Table III around the rock pillar).

``clio-reach plot targets PLAN.json ... --config configs/experiments.toml -o F``
(:mod:`clio_reach.cli.plot`) draws the plans (``clio-reach solve --json`` files) in one figure: (top) the 3-D paths with the
wall (blue), the pillar (a half cone, brown), the anchor (black star), every lift-off point p0
(green) with its friction wedge n ± μt (red, shaded), the targets pf (red); (bottom) the same
seen from above (X-Y), with the pillar's section at the lowest target and the friction
boundaries as red lines.  Like :mod:`clio_reach.report.plots`, the function is pure and returns a
Figure on an Agg canvas; :func:`clio_reach.report.plots.save_figure` writes it.
"""

from __future__ import annotations

import math

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

from ..errors import InputError
from ..jump.planner import dense_path_m
from .plot_jump import frame_3d, pillar_outline_3d
from .plot_style import COLUMN_WIDTH_IN, STYLE, _num
from ..physics.scene import HalfCone, Scene

PILLAR_COLOR = "#b59a72"
PILLAR_EDGE = "#7a6240"
WALL_COLOR = "#c9d6e8"
# no red: red is the friction boundary and the targets
PATH_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:cyan", "tab:olive", "tab:pink")
PLAN_KEYS = ("p0_m", "target_m", "normal", "tangent", "mu", "path_m")


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _check(name, plan) -> dict:
    if not isinstance(plan, dict):
        raise InputError("PLAN.json", name, "a plan object written by clio-reach solve --json")
    missing = [k for k in PLAN_KEYS if k not in plan]
    if missing:
        raise InputError("PLAN.json", name, "a plan written by clio-reach solve --json",
                         hint="missing " + ", ".join(missing))
    return plan


class _Targets:
    """The geometry every panel of the targets figure shares: the plans, their dense paths,
    lift-off points p0 and targets pf [m], the friction wedges' side length and the 3-D box."""

    def __init__(self, plans):
        self.plans = plans
        self.paths = [dense_path_m(p) for _, p in plans]
        self.p0s = [np.asarray(p["p0_m"], float) for _, p in plans]
        self.pfs = [np.asarray(p["target_m"], float) for _, p in plans]
        self.jump = max(float(np.linalg.norm(f - s)) for s, f in zip(self.p0s, self.pfs))
        self.reach = 0.2 * self.jump  # length of a friction wedge's sides [m]
        tips = [p0 + self.reach * _unit(np.asarray(p["normal"], float) + s * float(p["mu"]) * np.asarray(p["tangent"], float))
                for (_, p), p0 in zip(plans, self.p0s) for s in (1.0, -1.0)]
        # the box holds the paths, the anchor and the friction wedges (no wedge runs off the axes)
        every = np.vstack(self.paths + [np.zeros((1, 3))] + [np.vstack(self.p0s), np.vstack(self.pfs), np.vstack(tips)])
        lo, hi = every.min(axis=0), every.max(axis=0)
        margin = np.maximum(0.05 * (hi - lo), 0.3)
        self.lo, self.hi = lo - margin, hi + margin
        self.lo[0] = min(self.lo[0], 0.0)


def _draw_wall_targets(ax3, axt, g: _Targets) -> list:
    """The wall X = 0: a translucent plane in 3-D, the rock band and the wall line from above."""
    lo, hi = g.lo, g.hi
    yy, zz = np.meshgrid([lo[1], hi[1]], [lo[2], max(hi[2], 0.0)])
    wall = ax3.plot_surface(np.zeros_like(yy), yy, zz, color="tab:blue", alpha=0.12, linewidth=0, shade=False)
    wall.set_gid("wall")
    axt.axhspan(lo[0] - 1.0, 0.0, color=WALL_COLOR, lw=0, zorder=0)
    (wl,) = axt.plot([lo[1] - 10, hi[1] + 10], [0.0, 0.0], color="#4a6fa5", lw=1.2, zorder=1, label="wall (X = 0)")
    return [wl]


def _draw_pillars(ax3, axt, g: _Targets, obstacles) -> list:
    """Each half cone: its outline along Z in 3-D; from above, its sections every few metres from
    the lowest target up to the apex, labelled with their Z: a path is outside the pillar where it
    passes outside the section at its own height."""
    handles = []
    for ob in obstacles:
        pillar_outline_3d(ax3, ob, g.lo, g.hi)
        handles.append(Line2D([], [], color=PILLAR_COLOR, lw=0.8, label=f"{ob.name} (3-D: sections)"))
        ax0, ay0, az0 = (float(c) for c in ob.apex_m)
        a = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 91)
        z_lowest = float(min(pf[2] for pf in g.pfs))
        levels = np.unique(np.round(np.concatenate([np.arange(az0 - 4.0, z_lowest + 1.0, -4.0), [z_lowest]]), 2))
        ring = None
        for z_sec in levels:
            r = float(ob.radius_per_depth) * (az0 - z_sec)
            if r <= 0:
                continue
            (ring,) = axt.plot(ay0 + r * np.sin(a), ax0 + r * np.cos(a), color=PILLAR_EDGE, lw=0.6, zorder=1,
                               label=f"{ob.name}: sections at the Z shown [m]")
            ring.set_gid(f"obstacle:{ob.name}:z={z_sec:g}")
            axt.text(ay0 + r * math.sin(0.2), ax0 + r * math.cos(0.2), _num(z_sec), fontsize=5,
                     color=PILLAR_EDGE, ha="left", va="bottom", zorder=2, clip_on=True)
        if ring is not None:
            handles.append(ring)
    return handles


def _draw_wedges(ax3, axt, g: _Targets) -> list:
    """One friction wedge n ± μt per distinct lift-off point: a red triangle in 3-D, its boundary
    rays projected onto X-Y from above."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    seen = []
    for (name, p), p0 in zip(g.plans, g.p0s):
        if any(np.allclose(p0, s, atol=1e-9) for s in seen):
            continue
        seen.append(p0)
        n, t, mu = np.asarray(p["normal"], float), np.asarray(p["tangent"], float), float(p["mu"])
        tips = [p0 + g.reach * _unit(n + s * mu * t) for s in (1.0, -1.0)]
        wedge = Poly3DCollection([[p0, tips[0], tips[1]]], facecolors=[(1.0, 0.0, 0.0, 0.25)],
                                 edgecolors=["red"], linewidths=0.8)
        wedge.set_gid("friction_wedge")
        ax3.add_collection3d(wedge)
        ray = []
        for s in (1.0, -1.0):
            d = n + s * mu * t
            norm = math.hypot(d[1], d[0])
            ray.append((p0[1] + 2 * g.jump * d[1] / norm, p0[0] + 2 * g.jump * d[0] / norm))
        (fl,) = axt.plot([ray[0][0], p0[1], ray[1][0]], [ray[0][1], p0[0], ray[1][1]], color="red", lw=0.9,
                         zorder=3, label="friction boundaries n ± μt (push directions at lift-off)")
        fl.set_gid("friction_boundary")
        axt.add_patch(Polygon([ray[0], (p0[1], p0[0]), ray[1]], closed=True, facecolor="red", alpha=0.07,
                              edgecolor="none", zorder=0.5))
    return [Polygon([[0, 0]], facecolor="red", alpha=0.3, edgecolor="red",
                    label="friction wedge (μ = " + ", ".join(sorted({f"{float(p['mu']):g}" for _, p in g.plans})) + ")")]


def _draw_paths(ax3, axt, g: _Targets) -> list:
    """Each plan's path (one colour each), the anchor, the lift-off points and the targets."""
    handles = []
    for k, ((name, p), path) in enumerate(zip(g.plans, g.paths)):
        col = PATH_COLORS[k % len(PATH_COLORS)]
        label = f"{name} → ({', '.join(_num(c) for c in np.round(g.pfs[k], 2))})"
        (l3,) = ax3.plot(path[:, 0], path[:, 1], path[:, 2], color=col, lw=1.1, label=label, zorder=5)
        l3.set_gid(f"path:{name}")
        (lt,) = axt.plot(path[:, 1], path[:, 0], color=col, lw=1.0, zorder=4)
        lt.set_gid(f"path_top:{name}")
        handles.append(l3)
    P0, PF = np.vstack(g.p0s), np.vstack(g.pfs)
    ax3.plot([0.0], [0.0], [0.0], ls="none", marker="*", ms=9, color="black")
    ax3.plot(P0[:, 0], P0[:, 1], P0[:, 2], ls="none", marker="o", ms=5, mfc="limegreen", mec="darkgreen")
    ax3.plot(PF[:, 0], PF[:, 1], PF[:, 2], ls="none", marker="o", ms=4.5, mfc="red", mec="darkred")
    (la,) = axt.plot([0.0], [0.0], ls="none", marker="*", ms=9, color="black", zorder=6, label="anchor")
    la.set_gid("anchor")
    (l0,) = axt.plot(P0[:, 1], P0[:, 0], ls="none", marker="o", ms=5, mfc="limegreen", mec="darkgreen", zorder=6,
                     label="lift-off points p0")
    l0.set_gid("p0")
    (lf,) = axt.plot(PF[:, 1], PF[:, 0], ls="none", marker="o", ms=4.5, mfc="red", mec="darkred", zorder=6,
                     label="targets pf")
    lf.set_gid("pf")
    return handles + [la, l0, lf]


def _frame_top(axt, g: _Targets) -> None:
    axt.set_xlim(g.lo[1], g.hi[1])
    axt.set_ylim(g.hi[0], min(g.lo[0], -0.3))  # the wall at the top, X downwards, as the maps
    axt.set_aspect("equal", adjustable="box")
    axt.set_xlabel("Y [m]")
    axt.set_ylabel("X [m] (out of the wall)")
    axt.tick_params(direction="out", length=2.5)
    axt.set_title("top view (X–Y, seen from above)", fontsize=7)


def _legend_panel(axl, handles) -> None:
    axl.set_axis_off()
    labels, uniq = [], []
    for h in handles:
        if h.get_label() not in labels:
            labels.append(h.get_label())
            uniq.append(h)
    axl.legend(uniq, labels, loc="center", ncols=2, fontsize=5.5, frameon=False, handlelength=1.4,
               columnspacing=0.8, borderaxespad=0.0)


def plot_targets(plans, scene: Scene | None = None, title: str | None = None) -> Figure:
    """Several plans from their lift-off points to their targets in one figure (see the module
    docstring).  ``plans``: (name, plan dict) pairs; ``scene``: its obstacles are drawn."""
    plans = [(str(n), _check(n, p)) for n, p in plans]
    if not plans:
        raise InputError("PLAN.json", "(none)", "at least one plan file")
    with mpl.rc_context(STYLE):
        g = _Targets(plans)
        obstacles = [ob for ob in (scene.obstacles if scene is not None else ()) if isinstance(ob, HalfCone)]
        fig = Figure(figsize=(COLUMN_WIDTH_IN, 6.4), layout="constrained")
        FigureCanvasAgg(fig)
        gs = fig.add_gridspec(3, 1, height_ratios=[3.0, 2.0, 0.55])
        ax3 = fig.add_subplot(gs[0], projection="3d")
        ax3.set_gid("targets_3d")
        ax3.computed_zorder = False   # the paths over the pillar
        axt = fig.add_subplot(gs[1])
        axt.set_gid("targets_top")
        handles = _draw_wall_targets(ax3, axt, g)
        handles += _draw_pillars(ax3, axt, g, obstacles)
        handles += _draw_wedges(ax3, axt, g)
        handles += _draw_paths(ax3, axt, g)
        frame_3d(ax3, g.lo, g.hi, elev=18.0, azim=-35.0)
        ax3.set_title(title or "jumps around the pillar (paths: planned)", fontsize=7)
        _frame_top(axt, g)
        _legend_panel(fig.add_subplot(gs[2]), handles)
    return fig
