"""``clio-reach plot route``: a route over a jump graph (:mod:`clio_reach.sweeps.route`) in front
view, facing the wall (Y to the right, Z up): every landing patch coloured by the fewest jumps it
takes from the route's start (the k-jump map), forbidden patches crossed out and the forbidden
regions (rectangles, polygons) outlined, patches inside an obstacle greyed, the anchors, and the
route's jumps as numbered arcs from patch to patch (with ``params``: each jump's replayed flight
dashed beside its arc).  With a route and ``params``, a side view beside it (X out of the wall
to the right, Z up, looking along +Y): the wall's profile (the band of its front X over the
lattice's Y), the landing patches' points (reached, not reached, forbidden crossed), the anchors
and every jump's replayed flight path, numbered."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.patches import FancyArrowPatch, Polygon, Rectangle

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


def flight_paths(route, params) -> list:
    """The replayed flight of every jump of ``route``: [(t [s], positions (n, 3) [m])], from each
    stored plan (its own mass, thrust duration, push and winch forces) on ``params``' ropes, with
    no surface (a drawing: the verdicts are the stored rows')."""
    from dataclasses import replace

    from ..jump.simulate import replay_plan
    from ..physics.scene import Scene

    out = []
    for j in route.jumps:
        p = replace(params, mass_kg=float(j.get("mass_kg") or params.mass_kg),
                    tth_s=float(j.get("tth_s") or params.tth_s))
        rep = replay_plan(j, Scene(), p)
        out.append((np.asarray(rep.t_s, float), np.asarray(rep.x, float)[:, 0:3]))
    return out


def _draw_regions(ax, regions) -> None:
    """The forbidden regions' outlines in (Y, Z): ``regions`` = (rectangles ((y_lo, y_hi), (z_lo,
    z_hi)), polygons ((y, z), ...)) [m]."""
    rects, polys = regions
    for (ylo, yhi), (zlo, zhi) in rects:
        ax.add_patch(Rectangle((ylo, zlo), yhi - ylo, zhi - zlo, fill=False, edgecolor="k", hatch="////",
                               linewidth=0.7, linestyle="--", zorder=2.5))
    for poly in polys:
        ax.add_patch(Polygon(np.asarray(poly, float), closed=True, fill=False, edgecolor="k", hatch="////",
                             linewidth=0.7, linestyle="--", zorder=2.5))


def wall_profile(scene, ys, z_lo: float, z_hi: float, n: int = 60):
    """(z [m], lowest X [m], highest X [m]): the wall's front X over the span of the Y values
    ``ys`` [m] at n Z values from z_lo to z_hi [m] (the plane wall: X = 0 throughout)."""
    from ..physics.targets import surface_front_x

    z = np.linspace(z_lo, z_hi, n)
    wall = None if scene is None else scene.wall
    if wall is None:
        return z, np.zeros(n), np.zeros(n)
    yv = np.linspace(float(np.min(ys)), float(np.max(ys)), max(len(np.unique(ys)) * 4, 8))
    x = np.array([[surface_front_x(wall, y, zz) for y in yv] for zz in z], float)
    return z, np.nanmin(x, axis=1), np.nanmax(x, axis=1)


def _draw_side(ax, nodes, paths, anchors, profile, z_lim) -> None:
    """The side view (X to the right, Z up): the wall's front X band over the lattice's Y at each
    Z (``profile``: (z [m], lowest X, highest X), :func:`wall_profile`), the patches' points,
    the anchors, the replayed flights numbered."""
    z, lo, hi = profile
    ax.fill_betweenx(z, np.nanmin(lo) - 1.0, lo, color=_WALL_COLOR, zorder=0, lw=0)
    ax.fill_betweenx(z, lo, hi, color=_WALL_COLOR, alpha=0.5, zorder=0, lw=0)
    ax.plot(hi, z, color="k", lw=0.8, zorder=1)
    px = nodes["x_m"].to_numpy(float)
    pz = nodes["z_m"].to_numpy(float)
    reached = np.isfinite(nodes["fewest_jumps"].to_numpy(float))
    forb = nodes["forbidden"].to_numpy(bool)
    ok = ~forb & ~(nodes["excluded"] != "").to_numpy(bool)
    ax.plot(px[ok & reached], pz[ok & reached], "o", color=_K_COLORS[1], markersize=2.5, zorder=3, linestyle="none")
    ax.plot(px[ok & ~reached], pz[ok & ~reached], "o", color=_UNREACHED, markeredgecolor="0.5", markersize=2.5,
            zorder=3, linestyle="none")
    ax.plot(px[forb], pz[forb], "x", color="k", markersize=4, zorder=3, linestyle="none")
    for a in anchors:
        ax.plot(a[0], a[2], marker="^", color="k", markersize=5, zorder=3)
    for k, (_, p) in enumerate(paths, 1):
        ax.plot(p[:, 0], p[:, 2], color=_ROUTE, lw=1.0, zorder=4)
        i = len(p) // 2   # the number at mid-flight
        ax.text(p[i, 0], p[i, 2], str(k), color=_ROUTE, fontsize=6, ha="center", va="center", zorder=5,
                bbox=dict(boxstyle="circle,pad=0.15", facecolor="white", edgecolor=_ROUTE, linewidth=0.5))
    ax.set_xlim(*side_xlim(nodes, paths, profile))
    ax.set_ylim(*z_lim)
    ax.set_aspect("equal")
    ax.set_xlabel("X [m] (out of the wall)")
    ax.set_title("side view (along +Y)", fontsize=7)


def side_xlim(nodes, paths, profile) -> tuple:
    """The side view's X range [m]: from half a metre behind the wall's lowest front X to half
    a metre beyond the patches' points (0.3 m beyond the farthest flight)."""
    px = nodes["x_m"].to_numpy(float)
    xmax = max([float(np.nanmax(px)) + 0.5] + [float(p[:, 0].max()) + 0.3 for _, p in paths])
    return float(np.nanmin(profile[1])) - 0.5, xmax


SIDE_MARGINS_IN = (1.5, 1.0)   # beside the side-by-side views: tick labels, colour bar's, titles, legend [in]
CBAR_SHARE = 0.035            # the colour bar's width, a share of the front view's [-]
MAX_HEIGHT_IN = 7.0           # the tallest figure [in]


def _z_top(zs, dz, anchors) -> float:
    """The figure's top Z [m]: a step above the lattice, half a metre above the highest anchor."""
    return max([zs.max() + dz] + [a[2] + 0.5 for a in anchors])


def _front_size(ys, zs, dy, dz, anchors, side_w_m: float = 0.0):
    """(width [in], height [in], the top Z [m]) of the figure; with a side view ``side_w_m`` [m]
    wide (0: none) the height that makes both equal-aspect views, metre for metre, fill the
    page's width, or for a tall lattice the width that makes them fill MAX_HEIGHT_IN (the views
    and the colour bar between them then leave no empty gap)."""
    z_top = _z_top(zs, dz, anchors)
    if side_w_m <= 0.0:
        span_y = np.ptp(ys) + dy
        height = min(max(COLUMN_WIDTH_IN * 1.3 * (z_top - zs.min() + dz) / max(span_y, 1e-9) * 0.8, 2.2), 7.0)
        return COLUMN_WIDTH_IN * 1.3, height, z_top
    span_w = (np.ptp(ys) + 2.0 * dy) * (1.0 + CBAR_SHARE) + side_w_m   # [m] across
    span_h = z_top - zs.min() + dz                                      # [m] up
    scale = min((COLUMN_WIDTH_IN * 2.0 - SIDE_MARGINS_IN[0]) / span_w,   # [in/m]: the page's width,
                (MAX_HEIGHT_IN - SIDE_MARGINS_IN[1]) / span_h)           # or a tall lattice's height
    width = SIDE_MARGINS_IN[0] + scale * span_w
    return width, max(SIDE_MARGINS_IN[1] + scale * span_h, 2.2), z_top


@_styled
def plot_route(jump_map, route=None, anchors=(), params=None, regions=((), ()), scene=None):
    """The figure of a k-jump map (:class:`~clio_reach.sweeps.route.JumpMap`) and, when given, a
    route from its start (:class:`~clio_reach.sweeps.route.Route`); ``anchors``: the ropes'
    anchors (X, Y, Z) [m]; ``params``: the robot (:class:`~clio_reach.physics.model.RobotParams`),
    to replay the route's jumps for the side view (None: the front view alone); ``regions``: the
    forbidden (rectangles, polygons) in (Y, Z) [m]; ``scene``: the graph's scene, whose wall the
    side view draws (None: the plane X = 0)."""
    nodes = jump_map.nodes
    ys, zs = nodes["y_m"].to_numpy(float), nodes["z_m"].to_numpy(float)
    dy, dz = _lattice_step(np.unique(ys)), _lattice_step(np.unique(zs))
    fj = nodes["fewest_jumps"].to_numpy(float)
    k_top = int(np.nanmax(fj)) if np.isfinite(fj).any() else 0
    k_top = min(max(k_top, 1), 9)
    paths = flight_paths(route, params) if route is not None and route.found and params is not None else []
    side = bool(paths) and "x_m" in nodes
    cax = None
    if side:   # the columns as wide as their equal-aspect views (metre for metre): no empty gap
        z_lim = (zs.min() - dz, _z_top(zs, dz, anchors))
        profile = wall_profile(scene, ys, *z_lim)
        x_lo, x_hi = side_xlim(nodes, paths, profile)
        width, height, z_top = _front_size(ys, zs, dy, dz, anchors, x_hi - x_lo)
        fig = _figure(width, height)
        front_w = float(np.ptp(ys)) + 2.0 * dy
        gs = fig.add_gridspec(1, 3, width_ratios=[front_w, CBAR_SHARE * front_w, x_hi - x_lo])
        ax, cax, ax_side = (fig.add_subplot(gs[0, k]) for k in range(3))
        cax.set_label("<colorbar>")   # matplotlib's name for the axes of a colour bar it makes
    else:
        width, height, z_top = _front_size(ys, zs, dy, dz, anchors)
        fig = _figure(width, height)
        ax = fig.add_subplot(1, 1, 1)
    ax.set_facecolor(_WALL_COLOR)
    _draw_regions(ax, regions)
    sm = _draw_patches(ax, nodes, dy, dz, k_top)
    for a in anchors:
        ax.plot(a[1], a[2], marker="^", color="k", markersize=5, zorder=3)
    sy, sz = jump_map.start
    ax.plot(sy, sz, marker="o", markersize=6, markerfacecolor="white", markeredgecolor="k", zorder=6)
    title = f"jumps from ({sy:g}, {sz:g}) m, mu = {jump_map.mu:g}"
    if route is not None and route.found:
        _draw_jumps(ax, route.jumps)
        for _, p in paths:   # the replayed flights, projected on the wall
            ax.plot(p[:, 1], p[:, 2], color=_ROUTE, lw=0.6, linestyle=":", zorder=3.5)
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
    cb = (fig.colorbar(sm, ax=ax, shrink=0.8, ticks=range(0, k_top + 1)) if cax is None
          else fig.colorbar(sm, cax=cax, ticks=range(0, k_top + 1)))
    cb.set_label("fewest jumps from the start")
    handles = [Rectangle((0, 0), 1, 1, facecolor=_UNREACHED, edgecolor="none", label="not reached")]
    if (nodes["excluded"] != "").any():
        handles.append(Rectangle((0, 0), 1, 1, facecolor=_EXCLUDED, edgecolor="none", label="inside an obstacle"))
    if nodes["forbidden"].any():
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="k", marker="x", linestyle="none", markersize=5, label="forbidden"))
    if regions[0] or regions[1]:
        handles.append(Rectangle((0, 0), 1, 1, fill=False, hatch="////", edgecolor="k", linestyle="--",
                                 label="forbidden region"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncols=2 if side else 3,
              frameon=False)
    if side:
        _draw_side(ax_side, nodes, paths, anchors, profile, z_lim)
    return fig


@_styled
def plot_reach(table):
    """The wall area [m²] reached in at most k jumps against k, one line per graph of ``table``
    (rows of :func:`clio_reach.sweeps.route.reach_table`, one ``label`` per graph), each graph's
    allowed area (its patches neither forbidden nor excluded) dashed in the same colour; beside
    it the share of the allowed area."""
    fig = _figure(COLUMN_WIDTH_IN * 2.0, COLUMN_WIDTH_IN * 0.85)
    ax_a, ax_s = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    colors = ["#1f3b73", _ROUTE, "#48c9b0", "#eb984e", "#a569bd"]
    for i, (label, t) in enumerate(table.groupby("label", sort=False)):
        c = colors[i % len(colors)]
        k = t["jumps"].to_numpy(int)
        name = f"{label}, from ({t['from_y_m'].iloc[0]:g}, {t['from_z_m'].iloc[0]:g}) m"
        ax_a.plot(k, t["area_m2"], marker="o", color=c, label=name)
        ax_a.axhline(float(t["allowed_m2"].iloc[0]), color=c, linestyle="--", linewidth=0.8)
        ax_s.plot(k, 100.0 * t["share"], marker="o", color=c, label=name)
    k_all = sorted(set(table["jumps"].astype(int)))
    for ax in (ax_a, ax_s):
        ax.set_xticks(k_all)
        ax.set_xlabel("jumps (at most)")
        ax.grid(True, linewidth=0.3)
    ax_a.set_ylabel("wall area reached [m²]")
    ax_a.set_ylim(0, 1.05 * max(float(table["allowed_m2"].max()), float(table["area_m2"].max()), 1e-9))
    ax_a.set_title("area reached (dashed: the allowed area)", fontsize=7)
    ax_s.set_ylabel("share of the allowed area [%]")
    ax_s.set_ylim(0, 105)
    ax_s.set_title("share reached", fontsize=7)
    ax_s.legend(loc="lower right", fontsize=6, frameon=False)
    return fig
