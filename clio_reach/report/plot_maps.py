"""The views of a sweep as small multiples on one colour scale: the top view (:func:`plot_map`),
the side view (:func:`plot_side`) and Z slices (:func:`plot_slices`)."""

from __future__ import annotations

import math

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..errors import InputError
from ..sweeps.grid_edges import touched_faces
from .plot_data import (COLOR_LABELS, COMBINE, KEY_DECIMALS, _check_color, _check_combine, _check_frame, _range_text,
                        combine_points, lift_off, refined_rows, select_mu, z_bands)
from .plot_draw import (_AXIS_LABELS, MIN_AXES_H_IN, _axis_label, _box, _cmap, _dedupe_handles, _anchors_off_panel, _draw_anchor_p0,
                        _draw_friction, _draw_obstacles, _draw_wall, _fit_box, _marker_size, _norm, _scatter_points,
                        _set_limits, FRICTION_LABEL, legend_ncols, log_colorbar_ticks)
from .plot_outlines import _overlay_map, draw_frontier, draw_grid_edge
from .plot_style import COLUMN_WIDTH_IN, PAGE_WIDTH_IN, _figure, _num, _styled, fit_lines
from ..physics.scene import Scene


def _panel_grid(n: int, ncols_max: int) -> tuple[int, int]:
    ncols = min(n, ncols_max)
    return ncols, int(math.ceil(n / ncols))


#: one anchor at the origin (the single-rope robot)
ORIGIN = ((0.0, 0.0, 0.0),)
ENERGY_COLUMNS = ("winch_energy_J", "winch_motor_J", "winch_brake_J", "winch_effort", "kf_J")
EDGE_COLOR = "tab:orange"  # reachable points on the tried grid's edge: the region is cut off there


def auto_log(color: str, values, log: bool | None) -> bool:
    """The colour scale: ``log`` when given; by default logarithmic for the energies
    (:data:`ENERGY_COLUMNS`, spread over decades) when every shown value is positive, else
    linear."""
    if log is not None:
        return bool(log)
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return color in ENERGY_COLUMNS and v.size > 0 and bool(np.all(v > 0.0))


def _edge_note(rows: pd.DataFrame | None, mu: float, grid: pd.DataFrame | None = None,
               width_in: float = math.inf) -> tuple[str, set]:
    """(text for a panel title, {faces}) of the extendable faces of the grid (of ``grid``, else
    of ``rows``) that the reachable targets of ``rows`` at ``mu`` touch
    (:func:`clio_reach.sweeps.grid_edges.touched_faces`); the text is broken between axes into
    lines at most ``width_in`` [in] wide where it can be."""
    if rows is None or not len(rows):
        return "", set()
    faces = [f for f in touched_faces(rows, grid).get(float(mu), []) if f.extendable]
    if not faces:
        return "", set()
    by_axis = {}
    for f in faces:
        by_axis.setdefault(f.name[0].upper(), []).append(_num(f.at_m))
    parts = [f"{a} = {', '.join(v)} m" for a, v in by_axis.items()]
    return (fit_lines("cut off by the grid at", parts, width_in, mpl.rcParams["axes.titlesize"], sep=", "),
            {f.name for f in faces})


def _draw_edge_points(ax, pts: pd.DataFrame, rows: pd.DataFrame, faces: set, keys, size: float, mu: float):
    """Ring the reachable points of the view that lie on a touched X or Y face of the grid."""
    hk, vk = keys
    reach = pts[pts["status"] == "reachable"]
    on = np.zeros(len(reach), bool)
    for f in faces:
        k = f[0]
        col = f"{k}_m"
        if col not in (hk, vk):
            continue
        lines = rows[col].astype(float)
        at = float(lines.min() if f.endswith("min") else lines.max())
        on |= np.abs(reach[col].to_numpy(float) - at) < 1e-6
    if not on.any():
        return []
    sc = ax.scatter(reach[hk][on], reach[vk][on], s=1.8 * size, marker="s", facecolors="none",
                    edgecolors=EDGE_COLOR, linewidths=0.5, zorder=3.5, label="reachable on the grid's edge")
    sc.set_gid(f"grid_edge_points:mu={mu:g}")
    return [sc]


def _compare_rows(compare, mu: float):
    """The rows of the compared dataset at ``mu`` (or at its only mu), or None."""
    if compare is None:
        return None, None
    cdf, label = compare
    cm = cdf["mu"].astype(float).to_numpy()
    mus = sorted(set(cm.tolist()))
    hit = [m for m in mus if abs(m - mu) <= 1e-9]
    m = hit[0] if hit else (mus[0] if len(mus) == 1 else None)
    if m is None:
        return None, None
    return cdf[np.abs(cm - m) <= 1e-9], f"frontier of {label} (μ = {m:g})"


def _views_figure(panels, view: str, keys, color: str, p0, n, t, scene, log,
                  suptitle: str, pad: float, all_points: pd.DataFrame, section: str = "section",
                  compare=None, grid: pd.DataFrame | None = None, refined: pd.DataFrame | None = None,
                  anchors=ORIGIN) -> Figure:
    """Small multiples with shared axes and one colour scale.  ``panels``: list of
    (title, points DataFrame of :func:`combine_points`, mu, z_low, rows of the panel or None).
    The panels show every tried point, p0 and (top view) the anchors.  Panels with rows show the tried grid's edge, ring the reachable
    points on it and say in the title where the grid cuts the region off; in the top view
    ``compare`` = (rows, label) draws that dataset's frontier over each panel.  ``grid``: the rows whose targets make the grid
    (default: each panel's rows).  ``anchors``: every rope's anchor [m]."""
    ncols, nrows = _panel_grid(len(panels), 2 if view == "top" else 3)
    values = np.concatenate([p[1]["value"].to_numpy(float) for p in panels]) if panels else np.zeros(0)
    log = auto_log(color, values, log)
    if log and np.any(values[np.isfinite(values)] <= 0.0):
        raise InputError("--log", color, "a column whose shown values are all positive (else a linear scale)")
    box = _box(all_points, keys, p0, view, pad, anchors)  # the whole grid: no marker cut in half
    h_span, v_span = box[1] - box[0], box[3] - box[2]
    width = COLUMN_WIDTH_IN if len(panels) == 1 else PAGE_WIDTH_IN
    axes_w = (width - 0.7) / ncols - (0.1 if ncols > 1 else 0.0)
    axes_h = axes_w * v_span / h_span
    max_h = 4.2 if nrows == 1 else 2.6   # tall views (Y-Z) keep the equal scale and get narrower
    if axes_h > max_h:
        axes_h, axes_w = max_h, max_h * h_span / v_span
        width = max(COLUMN_WIDTH_IN, min(width, ncols * (axes_w + 0.8) + 0.3))
    box, axes_h = _fit_box(box, view, axes_w, axes_h, MIN_AXES_H_IN)
    y_label = _axis_label(_AXIS_LABELS[view][1], axes_h)
    # a panel's title may be wider than its panel, not than its share of the figure: centred on the
    # panel, which the vertical axis' label pushes off the share's centre by up to ~0.2 in
    title_w, title_lines = width / ncols - 0.45, 1
    fig = _figure(width, nrows * (axes_h + 0.45) + 1.5)  # the height is set when the legend is known
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)
    norm = _norm(values, log)
    cmap = _cmap()
    size = _marker_size(all_points, keys, axes_w, box)
    reach_len = 0.4 * min(h_span, v_span)  # the friction cone's rays [m]: a cone at p0, not a region
    handles = []
    coloured = False
    one_mu = len({p[2] for p in panels}) == 1
    for i, (title, pts, mu, z_low, rows) in enumerate(panels):
        ax = axes[i // ncols][i % ncols]
        handles += _draw_wall(ax, view, box)
        handles += _draw_obstacles(ax, view, scene, z_low, section)
        handles += _draw_friction(ax, view, p0, n, t, mu, reach_len,
                                  label=None if one_mu else FRICTION_LABEL + " (μ of the panel)")
        hs = _scatter_points(ax, pts, keys, color, norm, cmap, size, mu)
        coloured |= any(hasattr(h, "get_array") and h.get_array() is not None for h in hs)
        handles += hs
        note = ""
        if rows is not None:
            g = rows if grid is None else grid
            hk, vk = keys   # draw_grid_edge takes (vertical, horizontal) lines: X (or Z) and Y
            handles.append(draw_grid_edge(ax, g[vk].astype(float), g[hk].astype(float)))
            note, faces = _edge_note(rows, mu, g, title_w)
            handles += _draw_edge_points(ax, pts, g, faces, keys, size, mu)
            ref = refined_rows(refined, mu) if refined is not None and view == "top" else None
            if ref is not None and len(ref):  # sweep --refine: the frontier through the refined crossings
                handles += draw_frontier(ax, rows, rows["x_m"], rows["y_m"], color="black", lw=1.0,
                                         label="frontier, refined (sweep --refine)", refined=ref,
                                         gid=f"refined_frontier:mu={mu:g}")
            crow, clabel = _compare_rows(compare, mu) if view == "top" else (None, None)
            if crow is not None:
                handles += draw_frontier(ax, crow, crow["x_m"].astype(float), crow["y_m"].astype(float),
                                         color="black", lw=1.1, ls=(0, (4, 1.5)), label=clabel,
                                         gid=f"compare_frontier:mu={mu:g}")
        handles += _draw_anchor_p0(ax, view, p0, anchors)
        handles += _anchors_off_panel(ax, view, anchors, box)
        ax.set_title(title + (f"\n{note}" if note else ""))
        title_lines = max(title_lines, 1 + (note.count("\n") + 1 if note else 0))
        _set_limits(ax, view, box)
        ax.tick_params(direction="out", length=2.5)
        if i // ncols == nrows - 1 or i + ncols >= len(panels):  # the lowest panel of its column
            ax.set_xlabel(_AXIS_LABELS[view][0])
            ax.xaxis.set_tick_params(labelbottom=True)
        if i % ncols == 0:
            ax.set_ylabel(y_label)
    for j in range(len(panels), nrows * ncols):
        axes[j // ncols][j % ncols].set_visible(False)
    used = [axes[i // ncols][i % ncols] for i in range(len(panels))]
    if coloured:
        sm = mpl.cm.ScalarMappable(norm=norm, cmap=cmap)
        cb = fig.colorbar(sm, ax=used, location="bottom", shrink=0.8 if len(panels) == 1 else 0.5,
                          aspect=35, pad=0.02)
        cb.set_label(COLOR_LABELS[color] + (", log scale" if log else ""))
        cb.ax.set_gid("colorbar")
        cb.ax.tick_params(length=2.5)
        if log:
            log_colorbar_ticks(cb, norm)
    hs, ls = _dedupe_handles(handles)
    legend_cols = legend_ncols(ls, width)
    fig.legend(hs, ls, loc="outside lower center", ncols=legend_cols, frameon=False, fontsize=6,
               handlelength=1.6, columnspacing=1.0, borderaxespad=0.2)
    fig.suptitle(suptitle, fontsize=7)
    # panels (with tick labels and a title of two lines, 0.13 in per line more), colour bar,
    # legend rows, suptitle [in]
    # (a legend label of two lines counts twice; the saved page is cropped to what is drawn, so a
    # margin here costs nothing)
    legend_rows = math.ceil(sum(1 + lab.count("\n") for lab in ls) / legend_cols)
    fig.set_size_inches(width, nrows * (axes_h + 0.6 + 0.16 * max(title_lines - 2, 0)) + (0.6 if coloured else 0.0)
                        + 0.15 * legend_rows + 0.45 + 0.16 * suptitle.count("\n"))
    return fig


def _combine_words(color: str, combine: str, over: str, levels) -> str:
    """Title text saying how the points of a view were combined."""
    word = COMBINE[combine][0]
    if color == "miss_distance_m":
        return f"not reached: {word} miss distance over {over} ({_range_text(levels)})"
    return f"colour: {word} over {over} ({_range_text(levels)})"


@_styled
def plot_map(df: pd.DataFrame, mu=None, color: str = "winch_energy_J", overlay: bool = False,
             scene: Scene | None = None, combine: str = "min", log: bool | None = None,
             compare: pd.DataFrame | None = None, compare_label: str = "the other sweep",
             anchors=ORIGIN) -> Figure:
    """Top view (X–Y) of the reachable targets: one marker per (X, Y), coloured by ``color``
    combined over Z with ``combine`` (see the module docstring); faint markers for the points
    not reached; anchor, p0, wall line and friction boundary; obstacle sections when a scene is
    given.  Several mu: small multiples with shared axes and one colour scale, or with
    ``overlay`` each mu's frontier on one map (:mod:`clio_reach.report.plot_outlines`).  ``log``:
    None = logarithmic for energies (:func:`auto_log`).  ``compare``: the rows of another sweep
    (e.g. another model), whose frontier at the panel's mu is drawn dashed over each panel.
    ``anchors``: every rope's anchor (X, Y, Z) [m] (default: one at the origin).  Returns a
    :class:`matplotlib.figure.Figure` (``clio_reach.plot_map``; ``clio-reach plot map`` draws the same)."""
    rows, mus = select_mu(df, mu)
    _check_color(rows, color)
    _check_combine(combine)
    p0, n, t = lift_off(rows, scene)
    pts = combine_points(rows, ("x_m", "y_m"), color, combine)
    z_levels = rows["z_m"].astype(float)
    z_low = float(z_levels.min())
    if overlay:
        return _overlay_map(rows, pts, mus, p0, n, t, scene, z_low, all_rows=df, anchors=anchors)
    mu_col = rows["mu"].astype(float).to_numpy()
    panels = [(f"μ = {m:g}", pts[pts["mu"] == m], m, z_low, rows[np.abs(mu_col - m) <= 1e-9]) for m in mus]
    sup = "top view (X–Y, seen from above)\n" + _combine_words(color, combine, "Z", z_levels)
    if compare is not None:
        _check_frame(compare)
    return _views_figure(panels, "top", ("y_m", "x_m"), color, p0, n, t, scene, log, sup, 0.35, pts,
                         f"section at Z = {_num(z_low)} m (widest)",
                         compare=None if compare is None else (compare, compare_label), refined=df, anchors=anchors)


@_styled
def plot_side(df: pd.DataFrame, mu=None, color: str = "winch_energy_J", scene: Scene | None = None,
              combine: str = "min", log: bool | None = None, anchors=ORIGIN) -> Figure:
    """Side view (Y–Z, seen from the front of the wall) of the same data, combined over X; the
    panel ends at the targets and p0 (an anchor above it is an arrow at its top edge)."""
    rows, mus = select_mu(df, mu)
    _check_color(rows, color)
    p0, n, t = lift_off(rows, scene)
    pts = combine_points(rows, ("y_m", "z_m"), color, combine)
    z_low = float(rows["z_m"].astype(float).min())
    mu_col = rows["mu"].astype(float).to_numpy()
    panels = [(f"μ = {m:g}", pts[pts["mu"] == m], m, z_low, rows[np.abs(mu_col - m) <= 1e-9]) for m in mus]
    sup = "side view (Y–Z, seen facing the wall)\n" + _combine_words(color, combine, "X", rows["x_m"].astype(float))
    return _views_figure(panels, "side", ("y_m", "z_m"), color, p0, n, t, scene, log, sup, 0.6, pts, anchors=anchors)


@_styled
def plot_slices(df: pd.DataFrame, mu=None, color: str = "winch_energy_J", scene: Scene | None = None,
                combine: str = "min", bands: int | None = None, log: bool | None = None,
                anchors=ORIGIN) -> Figure:
    """One top-view panel per Z band (:func:`z_bands`) for one mu, combined over the Z levels
    of each band; shared axes and colour scale."""
    rows, mus = select_mu(df, mu)
    if len(mus) != 1:
        raise InputError("--mu", ", ".join(f"{m:g}" for m in mus), "one friction coefficient for slices")
    _check_color(rows, color)
    p0, n, t = lift_off(rows, scene)
    z_key = np.round(rows["z_m"].astype(float).to_numpy(), KEY_DECIMALS)
    panels, all_pts = [], []
    for levels in z_bands(z_key, bands):
        sub = rows[np.isin(z_key, levels)]
        pts = combine_points(sub, ("x_m", "y_m"), color, combine)
        lo, hi = min(levels), max(levels)
        name = f"Z = {_num(lo)} m" if lo == hi else f"Z ∈ [{_num(lo)}, {_num(hi)}] m ({len(levels)} levels)"
        panels.append((name, pts, mus[0], lo, sub))
        all_pts.append(pts)
    sup = f"top views (X–Y) of Z bands, μ = {mus[0]:g}\n" + _combine_words(color, combine, "the Z levels of each band", rows["z_m"].astype(float))
    return _views_figure(panels, "top", ("y_m", "x_m"), color, p0, n, t, scene, log, sup, 0.35,
                         pd.concat(all_pts, ignore_index=True), "section at the band's lowest Z", grid=rows,
                         anchors=anchors)
