"""Frontiers of reachable regions in the top view (X-Y).

* :func:`reachable_outline` -- the edges of the grid cells of the reachable points (the cells
  the reachable area counts).
* :func:`signed_miss_field` -- a signed distance [m] to the region's frontier on the grid:
  positive outside, the smallest ``miss_distance_m`` over Z of a point not reached (how far the
  best plan lands from it); negative inside, the largest margin the misses allow,
  -min_q(|p - q| - miss_q) over the points q not reached (a ball of radius miss_q around q holds
  no reachable target).  Excluded points and points without a miss count as just outside (half
  the smallest grid step).
* :func:`frontier_lines` -- the zero level of that field, interpolated piecewise-cubically
  (PCHIP in X and Y: no overshoot) on a grid five times finer: smooth outlines instead of grid
  staircases.  Lines that end on the
  tried grid's edge mean the grid cuts the region off (:mod:`clio_reach.sweeps.grid_edges`).
* :func:`draw_frontier` draws it, or with the refined rows of ``sweep --refine`` the refined
  frontier (:func:`clio_reach.sweeps.frontier.frontier_polylines`); :func:`plot_outlines` puts every mu of a friction study on
  one map, coloured by mu with a colour bar.
"""

from __future__ import annotations

import math

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.lines import Line2D

from ..sweeps.frontier import frontier_polylines, map_grid
from .plot_data import KEY_DECIMALS, _cell_edges, refined_rows
from .plot_draw import (_AXIS_LABELS, MIN_AXES_H_IN, _axis_label, _box, _draw_anchor_p0, _draw_friction,
                        _draw_obstacles, _draw_wall, _fit_box, _set_limits, colorbar, legend_below)
from .plot_study import friction_summary
from .plot_style import COLUMN_WIDTH_IN, _figure, _num, text_width_in

from matplotlib.figure import Figure

FINE = 5  # the frontier's spline is evaluated on a grid this many times finer than the sweep's


def reachable_outline(pts: pd.DataFrame, x_lines, y_lines) -> np.ndarray:
    """Boundary segments (k, 2, 2) [m] in (Y, X) of the union of the grid cells of the
    reachable points in ``pts`` (one mu of :func:`combine_points` over Z); cells are the
    Voronoi cells of the grid lines ``x_lines`` / ``y_lines`` (see the module docstring)."""
    ex, ey = _cell_edges(x_lines), _cell_edges(y_lines)
    xs, ys = sorted(ex), sorted(ey)
    ix, iy = {v: i for i, v in enumerate(xs)}, {v: i for i, v in enumerate(ys)}
    reach = pts[pts["status"] == "reachable"]
    cells = {(ix[float(x)], iy[float(y)]) for x, y in zip(reach["x_m"], reach["y_m"])}
    segs = []
    for i, j in sorted(cells):
        x0, x1 = ex[xs[i]]
        y0, y1 = ey[ys[j]]
        if (i - 1, j) not in cells:
            segs.append([(y0, x0), (y1, x0)])
        if (i + 1, j) not in cells:
            segs.append([(y0, x1), (y1, x1)])
        if (i, j - 1) not in cells:
            segs.append([(y0, x0), (y0, x1)])
        if (i, j + 1) not in cells:
            segs.append([(y1, x0), (y1, x1)])
    return np.array(segs, float).reshape(-1, 2, 2)


def signed_miss_field(rows: pd.DataFrame, x_lines, y_lines) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(xs, ys, s): the grid lines [m] (ascending) and the signed distance s[i, j] [m] at
    (xs[i], ys[j]) for the rows of one mu (all Z; see the module docstring)."""
    xs = np.unique(np.round(np.asarray(x_lines, float), KEY_DECIMALS))
    ys = np.unique(np.round(np.asarray(y_lines, float), KEY_DECIMALS))
    ix = {float(v): i for i, v in enumerate(xs)}
    iy = {float(v): j for j, v in enumerate(ys)}
    steps = [float(np.min(np.diff(v))) for v in (xs, ys) if len(v) > 1]
    half = 0.5 * min(steps) if steps else 0.1
    reach = np.zeros((len(xs), len(ys)), bool)
    tried = np.zeros_like(reach)
    miss = np.full(reach.shape, np.inf)
    status = rows["status"].astype(str).to_numpy()
    md = pd.to_numeric(rows["miss_distance_m"], errors="coerce").to_numpy(float) if "miss_distance_m" in rows \
        else np.full(len(rows), np.nan)
    for x, y, st, m in zip(np.round(rows["x_m"].astype(float), KEY_DECIMALS),
                           np.round(rows["y_m"].astype(float), KEY_DECIMALS), status, md):
        i, j = ix[float(x)], iy[float(y)]
        tried[i, j] = True
        if st == "reachable":
            reach[i, j] = True
        elif st != "excluded" and math.isfinite(m) and m > 0.0:
            miss[i, j] = min(miss[i, j], m)
    out = np.where(np.isfinite(miss), miss, half)   # no miss (excluded, solver failed, untried): just outside
    s = out.copy()
    if reach.any():
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        q = ~reach
        if q.any():
            d = np.hypot(X[reach][:, None] - X[q][None, :], Y[reach][:, None] - Y[q][None, :]) - out[q][None, :]
            s[reach] = -np.maximum(d.min(axis=1), 0.0)
            s[reach] = np.minimum(s[reach], -1e-6)
        else:
            s[reach] = -half
    return xs, ys, s


def frontier_lines(rows: pd.DataFrame, x_lines, y_lines) -> list:
    """The region's frontier for the rows of one mu: a list of (k, 2) arrays of (Y, X) [m],
    the zero level of :func:`signed_miss_field` interpolated (PCHIP) on a grid five times finer."""
    import contourpy
    from scipy.interpolate import RegularGridInterpolator

    xs, ys, s = signed_miss_field(rows, x_lines, y_lines)
    if not np.any(s < 0.0):
        return []
    if len(xs) > 1 and len(ys) > 1:
        # shape-preserving (PCHIP) in X and in Y: smooth, and no overshoot that would make islands
        method = "pchip" if min(len(xs), len(ys)) >= 4 else "linear"
        f = RegularGridInterpolator((xs, ys), s, method=method)
        fx = np.linspace(xs[0], xs[-1], FINE * (len(xs) - 1) + 1)
        fy = np.linspace(ys[0], ys[-1], FINE * (len(ys) - 1) + 1)
        FX, FY = np.meshgrid(fx, fy, indexing="ij")
        fs = f(np.column_stack([FX.ravel(), FY.ravel()])).reshape(FX.shape)
    else:
        fx, fy, fs = xs, ys, s
    if fs.shape[0] < 2 or fs.shape[1] < 2:
        return []
    gen = contourpy.contour_generator(fy, fx, fs, name="serial")
    return [np.asarray(seg, float) for seg in gen.lines(0.0) if len(seg) > 1]


def draw_frontier(ax, rows: pd.DataFrame, x_lines, y_lines, color="black", lw=1.0, ls="-", label=None,
                  gid="frontier", zorder=4.5, refined: pd.DataFrame | None = None) -> list:
    """Draw the frontier of one mu's grid rows (:func:`frontier_lines`), or, given the mu's
    refined rows (``sweep --refine``), the refined frontier through their crossings of the grid
    lines (:func:`clio_reach.sweeps.frontier.frontier_polylines`); returns the lines drawn."""
    if refined is not None and len(refined):
        lines = [seg[:, ::-1] for seg in frontier_polylines(map_grid(rows, surface=False), refined)]
    else:
        lines = frontier_lines(rows, x_lines, y_lines)
    out = []
    for k, seg in enumerate(lines):
        (line,) = ax.plot(seg[:, 0], seg[:, 1], color=color, lw=lw, ls=ls, zorder=zorder,
                          label=label if k == 0 and label else "_frontier", solid_capstyle="round")
        line.set_gid(gid)
        out.append(line)
    return out


def draw_grid_edge(ax, x_lines, y_lines) -> Line2D:
    """The outer edge of the tried grid in the top view (dotted grey): where a frontier ends on
    it, the grid cuts the region off."""
    xs = np.asarray(x_lines, float)
    ys = np.asarray(y_lines, float)
    x0, x1, y0, y1 = xs.min(), xs.max(), ys.min(), ys.max()
    (line,) = ax.plot([y0, y1, y1, y0, y0], [x0, x0, x1, x1, x0], color="0.45", lw=0.6, ls=(0, (1, 1.5)),
                      zorder=1.5, label="edge of the tried grid")
    line.set_gid("grid_edge")
    return line


def mu_colours(mus) -> tuple:
    """(colour map, norm) with one colour per mu (plasma, dark to bright) and bins centred on the mu."""
    mus = [float(m) for m in mus]
    cols = [mpl.colormaps["plasma"](0.85 * k / max(len(mus) - 1, 1)) for k in range(len(mus))]
    if len(mus) == 1:
        edges = [mus[0] - 0.05, mus[0] + 0.05]
    else:
        mids = [0.5 * (a + b) for a, b in zip(mus[:-1], mus[1:])]
        edges = [mus[0] - (mids[0] - mus[0])] + mids + [mus[-1] + (mus[-1] - mids[-1])]
    return ListedColormap(cols), BoundaryNorm(edges, len(mus))


def _overlay_map(rows, pts, mus, p0, n, t, scene, z_low, all_rows=None, anchors=((0.0, 0.0, 0.0),)) -> Figure:
    """Every mu's frontier on one map (``plot map --overlay``), coloured by mu with a colour bar
    whose ticks carry each mu's reachable area; the friction boundaries of the smallest and the
    largest mu only (all of them would crowd at p0)."""
    reach_pts = pts[pts["status"] == "reachable"]
    box = _box(reach_pts if len(reach_pts) else pts, ("y_m", "x_m"), p0, "top", 0.6, anchors)
    h_span, v_span = box[1] - box[0], box[3] - box[2]
    axes_w = COLUMN_WIDTH_IN - 1.25
    cb_label = "μ [-]: reachable area (X–Y)"
    box, axes_h = _fit_box(box, "top", axes_w, axes_w * v_span / h_span, MIN_AXES_H_IN)
    # the colour bar beside the panel spans the figure but for the title and the legend (~0.9 in):
    # the figure is tall enough for the bar's label, also when the region is a thin strip
    fig = _figure(COLUMN_WIDTH_IN, max(axes_h + 1.25, text_width_in(cb_label, mpl.rcParams["axes.labelsize"]) + 0.9))
    ax = fig.add_subplot()
    handles = _draw_wall(ax, "top", box)
    handles += _draw_obstacles(ax, "top", scene, z_low, f"section at Z = {_num(z_low)} m (widest)")
    x_lines, y_lines = rows["x_m"].astype(float), rows["y_m"].astype(float)
    handles.append(draw_grid_edge(ax, x_lines, y_lines))
    areas = friction_summary(rows if all_rows is None else all_rows[np.isin(
        np.round(all_rows["mu"].astype(float), 9), np.round(mus, 9))]).set_index("mu")["reachable_area_m2"]
    cmap, norm = mu_colours(mus)
    reach_len = math.hypot(h_span, v_span)
    mu_col = rows["mu"].astype(float).to_numpy()
    for k, m in enumerate(mus):
        col = cmap(k)
        draw_frontier(ax, rows[np.abs(mu_col - m) <= 1e-9], x_lines, y_lines, color=col, lw=1.0,
                      gid=f"outline:mu={m:g}", zorder=3 + 0.01 * k,
                      refined=None if all_rows is None else refined_rows(all_rows, m))
        if k in (0, len(mus) - 1):
            _draw_friction(ax, "top", p0, n, t, m, reach_len, color=col, ls=(0, (3, 2)), label="_friction",
                           gid=f"friction_boundary:mu={m:g}", shade=False)
    shown = sorted({mus[0], mus[-1]})
    handles.append(Line2D([], [], color="0.4", ls=(0, (3, 2)), lw=1.0,
                          label="friction cones at p0 (push directions\nn ± μt), μ = " + ", ".join(f"{m:g}" for m in shown)))
    handles += _draw_anchor_p0(ax, "top", p0, anchors)
    _set_limits(ax, "top", box)
    ax.set_xlabel(_AXIS_LABELS["top"][0])
    ax.set_ylabel(_axis_label(_AXIS_LABELS["top"][1], axes_h))
    ax.tick_params(direction="out", length=2.5)
    refined = all_rows is not None and any(len(refined_rows(all_rows, m)) for m in mus)
    ax.set_title("frontiers of the reachable regions (any Z):\n" + ("refined by bisection (sweep --refine)" if refined
                 else "zero level of the signed miss distance"), fontsize=7)
    colorbar(fig, mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax, cb_label, mus,
             [f"{m:g}: {areas[m]:.3g} m²" for m in mus], location="right")
    legend_below(fig, handles)
    return fig
