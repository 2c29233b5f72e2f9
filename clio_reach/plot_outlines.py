"""Outlines of reachable regions: the grid cells of the reachable points (:func:`reachable_outline`)
and the overlay of several mu on one map."""

from __future__ import annotations

import math

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D

from .plot_data import _cell_edges
from .plot_draw import (_AXIS_LABELS, _box, _dedupe_handles, _draw_anchor_p0, _draw_friction, _draw_obstacles,
                        _draw_wall, _set_limits)
from .plot_study import friction_summary
from .plot_style import COLUMN_WIDTH_IN, _figure, _num

from matplotlib.figure import Figure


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


def _overlay_map(rows, pts, mus, p0, n, t, scene, z_low) -> Figure:
    box = _box(pts, ("y_m", "x_m"), p0, "top", 0.35)
    h_span, v_span = box[1] - box[0], box[3] - box[2]
    axes_w = COLUMN_WIDTH_IN - 0.6
    n_legend = 4 + len(mus) + (len(scene.obstacles) if scene is not None else 0)
    fig = _figure(COLUMN_WIDTH_IN, axes_w * v_span / h_span + 0.75 + 0.13 * math.ceil(n_legend / 2))
    ax = fig.add_subplot()
    handles = _draw_wall(ax, "top", box)
    handles += _draw_obstacles(ax, "top", scene, z_low, f"section at Z = {_num(z_low)} m (widest)")
    per_mu = {}
    cmap = mpl.colormaps["plasma"]
    x_lines, y_lines = rows["x_m"].astype(float), rows["y_m"].astype(float)
    areas = friction_summary(rows).set_index("mu")["reachable_area_m2"]
    reach_len = math.hypot(h_span, v_span)
    # the regions usually grow with mu: the largest is drawn first and widest, so that the
    # edges the regions share stay visible for every mu
    for k in range(len(mus) - 1, -1, -1):
        m = mus[k]
        col = cmap(0.85 * k / max(len(mus) - 1, 1))
        width = 1.0 + 1.4 * k / max(len(mus) - 1, 1)
        segs = reachable_outline(pts[pts["mu"] == m], x_lines, y_lines)
        lc = LineCollection(segs, colors=[col], linewidths=width, zorder=3 + 0.01 * (len(mus) - k),
                            capstyle="projecting", label=f"μ = {m:g}: {areas[m]:.3g} m²")
        lc.set_gid(f"outline:mu={m:g}")
        ax.add_collection(lc)
        per_mu[m] = lc
        _draw_friction(ax, "top", p0, n, t, m, reach_len, color=col, ls=(0, (3, 2)), label="_friction",
                       gid=f"friction_boundary:mu={m:g}", shade=False)
    handles += [per_mu[m] for m in mus]
    handles.append(Line2D([], [], color="0.4", ls=(0, (3, 2)), lw=1.0,
                          label="friction boundaries n ± μt"))
    handles += _draw_anchor_p0(ax, "top", p0)
    _set_limits(ax, "top", box)
    ax.set_xlabel(_AXIS_LABELS["top"][0])
    ax.set_ylabel(_AXIS_LABELS["top"][1])
    ax.tick_params(direction="out", length=2.5)
    ax.set_title("reachable regions and their areas: grid cells\nwith a reachable target at any Z", fontsize=7)
    hs, ls = _dedupe_handles(handles)
    fig.legend(hs, ls, loc="outside lower center", ncols=2, frameon=False, handlelength=1.8, fontsize=6,
               columnspacing=0.8)
    return fig
