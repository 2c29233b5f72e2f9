"""``clio-reach plot route``: a route over a jump graph (:mod:`clio_reach.sweeps.route`) in front
view, facing the wall (Y to the right, Z up): every landing patch coloured by the fewest jumps it
takes from the route's start (the k-jump map), forbidden patches crossed out, patches inside an
obstacle greyed, the anchors, and the route's jumps as numbered arcs from patch to patch."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.patches import FancyArrowPatch, Rectangle

from .plot_style import _WALL_COLOR, COLUMN_WIDTH_IN, _figure, _styled

_UNREACHED = "#e6e6e6"
_EXCLUDED = "#8c8c8c"
_ROUTE = "#c0392b"
_RAD = -0.3   # the arcs' bend (matplotlib's arc3)
# the fewest jumps 0 (the start), 1, 2, ... 9
_K_COLORS = ["#1f3b73", "#2e86c1", "#48c9b0", "#f4d03f", "#eb984e", "#a569bd", "#5d6d7e", "#7dcea0", "#f1948a", "#85c1e9"]


def _lattice_step(values) -> float:
    d = np.diff(sorted(values))
    return float(d.min()) if d.size else 1.0


def _draw_patches(ax, nodes, dy: float, dz: float, k_top: int):
    """The k-jump map: one square per patch, coloured by its fewest jumps; returns the mappable."""
    cmap = ListedColormap(_K_COLORS[:k_top + 1])
    norm = BoundaryNorm(np.arange(-0.5, k_top + 1.5), cmap.N)
    for r in nodes.itertuples():
        if r.excluded:
            face = _EXCLUDED
        elif math.isnan(r.fewest_jumps):
            face = _UNREACHED
        else:
            face = cmap(norm(r.fewest_jumps))
        ax.add_patch(Rectangle((r.y_m - 0.45 * dy, r.z_m - 0.45 * dz), 0.9 * dy, 0.9 * dz, facecolor=face,
                               edgecolor="white", linewidth=0.4, zorder=1))
        if r.forbidden:
            ax.plot([r.y_m - 0.35 * dy, r.y_m + 0.35 * dy], [r.z_m - 0.35 * dz, r.z_m + 0.35 * dz], color="k", lw=0.8, zorder=2)
            ax.plot([r.y_m - 0.35 * dy, r.y_m + 0.35 * dy], [r.z_m + 0.35 * dz, r.z_m - 0.35 * dz], color="k", lw=0.8, zorder=2)
    from matplotlib.cm import ScalarMappable

    sm = ScalarMappable(norm=norm, cmap=cmap)
    sm.set_array([])
    return sm


def _draw_jumps(ax, jumps) -> None:
    for k, j in enumerate(jumps, 1):
        (y0, z0), (y1, z1) = j["from_m"], j["to_m"]
        ax.add_patch(FancyArrowPatch((y0, z0), (y1, z1), connectionstyle=f"arc3,rad={_RAD}", arrowstyle="-|>",
                                     mutation_scale=7, color=_ROUTE, linewidth=1.1, zorder=4, shrinkA=2, shrinkB=2))
        # the jump's number at the arc's middle: matplotlib's arc3 bends the chord towards
        # mid + rad (dz, -dy); the quadratic Bezier passes half-way to that control point
        my, mz = (y0 + y1) / 2 + _RAD / 2 * (z1 - z0), (z0 + z1) / 2 - _RAD / 2 * (y1 - y0)
        ax.text(my, mz, str(k), color=_ROUTE, fontsize=6, ha="center", va="center", zorder=5,
                bbox=dict(boxstyle="circle,pad=0.15", facecolor="white", edgecolor=_ROUTE, linewidth=0.5))


@_styled
def plot_route(jump_map, route=None, anchors=()):
    """The figure of a k-jump map (:class:`~clio_reach.sweeps.route.JumpMap`) and, when given, a
    route from its start (:class:`~clio_reach.sweeps.route.Route`); ``anchors``: the ropes'
    anchors (X, Y, Z) [m]."""
    nodes = jump_map.nodes
    ys, zs = nodes["y_m"].to_numpy(float), nodes["z_m"].to_numpy(float)
    dy, dz = _lattice_step(np.unique(ys)), _lattice_step(np.unique(zs))
    fj = nodes["fewest_jumps"].to_numpy(float)
    k_top = int(np.nanmax(fj)) if np.isfinite(fj).any() else 0
    k_top = min(max(k_top, 1), 9)
    width = COLUMN_WIDTH_IN * 1.3
    span_y = np.ptp(ys) + dy
    z_top = max([zs.max() + dz] + [a[2] + 0.5 for a in anchors])
    fig = _figure(width, min(max(width * (z_top - zs.min() + dz) / max(span_y, 1e-9) * 0.8, 2.2), 7.0))
    ax = fig.add_subplot(1, 1, 1)
    ax.set_facecolor(_WALL_COLOR)
    sm = _draw_patches(ax, nodes, dy, dz, k_top)
    for a in anchors:
        ax.plot(a[1], a[2], marker="^", color="k", markersize=5, zorder=3)
    sy, sz = jump_map.start
    ax.plot(sy, sz, marker="o", markersize=6, markerfacecolor="white", markeredgecolor="k", zorder=6)
    title = f"jumps from ({sy:g}, {sz:g}) m, mu = {jump_map.mu:g}"
    if route is not None and route.found:
        _draw_jumps(ax, route.jumps)
        gy, gz = route.goal
        ax.plot(gy, gz, marker="*", markersize=9, markerfacecolor="white", markeredgecolor=_ROUTE, zorder=6)
        title = (f"route ({sy:g}, {sz:g}) -> ({gy:g}, {gz:g}) m: {len(route.jumps)} jump(s), "
                 f"{route.winch_energy_J:.1f} J (least {route.minimize}), mu = {route.mu:g}")
    ax.set_xlim(ys.min() - dy, ys.max() + dy)
    ax.set_ylim(zs.min() - dz, z_top)
    ax.set_aspect("equal")
    ax.set_xlabel("Y [m] (along the wall)")
    ax.set_ylabel("Z [m]")
    ax.set_title(title, fontsize=7)
    cb = fig.colorbar(sm, ax=ax, shrink=0.8, ticks=range(0, k_top + 1))
    cb.set_label("fewest jumps from the start")
    handles = [Rectangle((0, 0), 1, 1, facecolor=_UNREACHED, edgecolor="none", label="not reached")]
    if (nodes["excluded"] != "").any():
        handles.append(Rectangle((0, 0), 1, 1, facecolor=_EXCLUDED, edgecolor="none", label="inside an obstacle"))
    if nodes["forbidden"].any():
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="k", marker="x", linestyle="none", markersize=5, label="forbidden"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncols=3, frameon=False)
    return fig
