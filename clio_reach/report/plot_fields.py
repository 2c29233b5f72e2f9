"""Top-view maps of a field on the grid rather than of markers:

* :func:`plot_miss` -- the miss-distance map of one mu: the smallest miss over Z [m] of the
  points not reached, filled, with iso-lines at 5, 10, 25 and 50 cm and the frontier (the zero
  level of :func:`clio_reach.report.plot_outlines.signed_miss_field`);
* :func:`plot_mu_threshold` -- the friction-threshold map of a friction study: per (X, Y) the
  smallest mu at which some target of that point is reachable (:func:`mu_threshold`).
"""

from __future__ import annotations

import math

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.colors import BoundaryNorm
from matplotlib.figure import Figure

from ..errors import InputError
from .plot_data import KEY_DECIMALS, _cell_edges, lift_off, select_mu
from .plot_draw import (_AXIS_LABELS, _draw_anchor_p0, _draw_friction, _draw_obstacles, _draw_wall, colorbar,
                        legend_below)
from .plot_outlines import draw_frontier, draw_grid_edge, mu_colours, signed_miss_field
from .plot_style import COLUMN_WIDTH_IN, _figure, _num, _styled
from ..physics.scene import Scene

#: iso-lines of the miss-distance map [m]
MISS_LEVELS_M = (0.05, 0.10, 0.25, 0.50)


def _top_axes(xs, ys, p0, extra_h_in: float = 1.4):
    """A column-wide figure with one top-view axes covering the points (xs, ys) [m] shown, the
    anchor and p0, with a margin of half a metre."""
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    box = (float(min(ys.min(), 0.0)) - 0.5, float(max(ys.max(), 0.0)) + 0.5,
           float(min(xs.min(), 0.0, p0[0])) - 0.3, float(xs.max()) + 0.5)
    axes_w = COLUMN_WIDTH_IN - 0.7
    fig = _figure(COLUMN_WIDTH_IN, axes_w * (box[3] - box[2]) / (box[1] - box[0]) + extra_h_in)
    ax = fig.add_subplot()
    return fig, ax, box


def _finish_top(ax, box) -> None:
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[3], box[2])   # X grows downwards: the wall at the top, as the maps
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(_AXIS_LABELS["top"][0])
    ax.set_ylabel(_AXIS_LABELS["top"][1])
    ax.tick_params(direction="out", length=2.5)


@_styled
def plot_miss(df: pd.DataFrame, mu=None, scene: Scene | None = None, anchors=((0.0, 0.0, 0.0),)) -> Figure:
    """The miss-distance map of one mu (see the module docstring)."""
    rows, mus = select_mu(df, mu)
    if len(mus) != 1:
        raise InputError("--mu", ", ".join(f"{m:g}" for m in mus), "one friction coefficient for the miss map")
    if "miss_distance_m" not in rows.columns:
        raise InputError("results", "no miss_distance_m column", "a sweep that stores the miss distance")
    p0, n, t = lift_off(rows, scene)
    xs, ys, s = signed_miss_field(rows, rows["x_m"], rows["y_m"])
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    near = s <= 1.2 * MISS_LEVELS_M[-1]   # the map is cropped to the region and its 50 cm band
    fig, ax, box = _top_axes(X[near] if near.any() else X, Y[near] if near.any() else Y, p0, 1.55)
    handles = _draw_wall(ax, "top", box)
    z_low = float(rows["z_m"].astype(float).min())
    handles += _draw_obstacles(ax, "top", scene, z_low, f"section at Z = {_num(z_low)} m")
    top = max(float(np.nanmax(s)), MISS_LEVELS_M[-1] * 1.01)
    bounds = [0.0, *MISS_LEVELS_M, *[b for b in (1.0, 2.0, 4.0, 8.0) if b < top], top]
    norm = BoundaryNorm(bounds, 256)
    cmap = mpl.colormaps["magma_r"]
    filled = ax.contourf(Y, X, np.clip(s, 0.0, None), levels=bounds, cmap=cmap, norm=norm, zorder=1)
    filled.set_gid("miss_filled")
    lines = ax.contour(Y, X, s, levels=list(MISS_LEVELS_M), colors="0.15", linewidths=0.6, zorder=2)
    lines.set_gid("miss_isolines")
    inside = ax.contourf(Y, X, s, levels=[-1e9, 0.0], colors=["#d9f2d0"], zorder=1.2)
    inside.set_gid("reachable_region")
    handles.append(mpl.patches.Patch(facecolor="#d9f2d0", edgecolor="none", label="reachable (any Z)"))
    handles += draw_frontier(ax, rows, rows["x_m"], rows["y_m"], color="black", lw=1.1, label="frontier (miss = 0)")
    handles.append(draw_grid_edge(ax, rows["x_m"], rows["y_m"]))
    handles += _draw_friction(ax, "top", p0, n, t, mus[0], 0.4 * abs(box[3] - box[2]), shade=False)
    handles += _draw_anchor_p0(ax, "top", p0, anchors)
    _finish_top(ax, box)
    ax.set_title(f"μ = {mus[0]:g}: smallest miss distance over Z ({len(np.unique(rows['z_m']))} levels)\n"
                 "iso-lines at 5, 10, 25, 50 cm", fontsize=7)
    colorbar(fig, filled, ax, "miss distance of the best plan [m]", bounds[:-1], [f"{b:g}" for b in bounds[:-1]])
    legend_below(fig, handles)
    return fig


def mu_threshold(df: pd.DataFrame) -> pd.DataFrame:
    """Per tried (X, Y): ``mu_min``, the smallest mu at which a target of the point (any Z) is
    reachable (NaN: at no mu), and ``non_monotone``, True when the point is reachable at
    mu_min but not at some larger mu of the data (a larger cone contains the smaller one, so
    this flags a solver miss, not physics)."""
    rows, mus = select_mu(df, None)
    x = np.round(rows["x_m"].astype(float).to_numpy(), KEY_DECIMALS)
    y = np.round(rows["y_m"].astype(float).to_numpy(), KEY_DECIMALS)
    m = rows["mu"].astype(float).to_numpy()
    reach = rows["status"].astype(str).to_numpy() == "reachable"
    d = pd.DataFrame({"x_m": x, "y_m": y, "mu": m, "reach": reach})
    per = d.groupby(["x_m", "y_m", "mu"], sort=True)["reach"].any().unstack("mu")
    per = per.reindex(columns=mus).fillna(False).astype(bool)
    out = []
    for (px, py), r in per.iterrows():
        hit = [mu for mu in mus if r[mu]]
        first = hit[0] if hit else math.nan
        non_mono = bool(hit) and any(not r[mu] for mu in mus if mu > first)
        out.append({"x_m": float(px), "y_m": float(py), "mu_min": first, "non_monotone": non_mono})
    return pd.DataFrame(out)


@_styled
def plot_mu_threshold(df: pd.DataFrame, scene: Scene | None = None, anchors=((0.0, 0.0, 0.0),)) -> Figure:
    """The friction-threshold map (see the module docstring): one cell per tried (X, Y),
    coloured by its smallest reachable mu, grey where no mu reaches it; the friction
    boundaries of the smallest and the largest mu; non-monotone points ringed."""
    rows, mus = select_mu(df, None)
    if len(mus) < 2:
        raise InputError("results", f"one mu ({mus[0]:g})", "a friction study: a sweep of two or more mu")
    p0, n, t = lift_off(rows, scene)
    th = mu_threshold(rows)
    ex, ey = _cell_edges(th["x_m"]), _cell_edges(th["y_m"])
    xs, ys = sorted(ex), sorted(ey)
    xe = np.array([ex[v][0] for v in xs] + [ex[xs[-1]][1]])
    ye = np.array([ey[v][0] for v in ys] + [ey[ys[-1]][1]])
    grid = np.full((len(xs), len(ys)), np.nan)
    ix, iy = {v: i for i, v in enumerate(xs)}, {v: j for j, v in enumerate(ys)}
    for r in th.itertuples(index=False):
        grid[ix[r.x_m], iy[r.y_m]] = r.mu_min
    hit = th[np.isfinite(th["mu_min"].to_numpy(float))]
    fig, ax, box = _top_axes(hit["x_m"] if len(hit) else th["x_m"], hit["y_m"] if len(hit) else th["y_m"], p0, 1.8)
    handles = _draw_wall(ax, "top", box)
    cmap, norm = mu_colours(mus)
    cmap = cmap.with_extremes(bad="0.88")
    mesh = ax.pcolormesh(ye, xe, np.ma.masked_invalid(grid), cmap=cmap, norm=norm, edgecolors="white",
                         linewidth=0.2, zorder=1)
    mesh.set_gid("mu_threshold")
    handles.append(mpl.patches.Patch(facecolor="0.88", label=f"reachable at no μ ≤ {mus[-1]:g}"))
    nm = th[th["non_monotone"]]
    if len(nm):
        sc = ax.scatter(nm["y_m"], nm["x_m"], s=6, marker="o", facecolors="none", edgecolors="black",
                        linewidths=0.5, zorder=3, label="lost again at a larger μ")
        sc.set_gid("non_monotone")
        handles.append(sc)
    reach_len = 0.4 * abs(box[3] - box[2])  # a cone at p0 [m], not a region
    for m, ls in ((mus[0], (0, (3, 2))), (mus[-1], (0, (1, 1.5)))):
        handles += _draw_friction(ax, "top", p0, n, t, m, reach_len, color="black", ls=ls,
                                  label=f"friction cone at p0, μ = {m:g}:\npush directions n ± μt", gid=f"friction_boundary:mu={m:g}",
                                  shade=False)
    handles += _draw_anchor_p0(ax, "top", p0, anchors)
    _finish_top(ax, box)
    ax.set_title("friction threshold: the smallest μ at which\na target of (X, Y) is reachable (any Z)", fontsize=7)
    colorbar(fig, mesh, ax, "friction threshold μ_min [-]", mus, [f"{m:g}" for m in mus])
    legend_below(fig, handles)
    return fig
