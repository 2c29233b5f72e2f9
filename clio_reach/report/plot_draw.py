"""Artists shared by the 2-D views: the wall, obstacle sections, the friction boundary, the anchor
and p0, status markers, limits and legends (see :mod:`clio_reach.report.plots` for the conventions)."""

from __future__ import annotations

import math

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm, Normalize
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

from .. import status as _status
from .plot_style import _PILLAR_COLOR, _WALL_COLOR, text_width_in
from ..physics.scene import HalfCone, Scene


# status -> scatter style of a point that is not reachable (faint, one shape each)
_FAINT = {
    "unreachable": dict(marker="x", c="0.55", linewidths=0.6),
    "solver_failed": dict(marker="o", facecolors="none", edgecolors="0.35", linewidths=0.6),
    "timeout": dict(marker="1", c="tab:orange", linewidths=0.7),
    "error": dict(marker="+", c="tab:purple", linewidths=0.7),
    "excluded": dict(marker=".", c="0.75", linewidths=0.0),
}
_FAINT_LABEL = {st: _status.DESCRIPTIONS[st] for st in _FAINT}


def _view_coords(view: str, p):
    """Plot coordinates (horizontal, vertical) of world points p (..., 3) in a view."""
    p = np.asarray(p, float)
    if view == "top":
        return p[..., 1], p[..., 0]
    return p[..., 1], p[..., 2]


def _draw_wall(ax, view: str, box) -> list:
    """The rock behind X = 0 (top view): a shaded band and the wall line."""
    if view != "top":
        return []
    h0, h1, v0, v1 = box
    band = ax.axhspan(min(v0, v1, 0.0) - 1.0, 0.0, color=_WALL_COLOR, lw=0, zorder=0)
    band.set_gid("wall_rock")
    (line,) = ax.plot([h0 - 100.0, h1 + 100.0], [0.0, 0.0], color="#4a6fa5", lw=1.2, zorder=1,
                      label="wall (X = 0)")
    line.set_gid("wall")
    return [line]


def _draw_obstacles(ax, view: str, scene: Scene | None, z_low: float | None, section: str = "section") -> list:
    """Pillars (half cones) of the scene: in the top view the section at ``z_low`` (the lowest Z
    shown: the widest; ``section`` names it in the legend), in the side view the silhouette
    between the apex and the lowest Z."""
    handles = []
    if scene is None or z_low is None:
        return handles
    for ob in scene.obstacles:
        if not isinstance(ob, HalfCone):
            continue
        ax0, ay0, az0 = (float(c) for c in ob.apex_m)
        k = float(ob.radius_per_depth)
        if view == "top":
            r = k * (az0 - z_low)
            if r <= 0.0:
                continue
            a = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 91)
            poly = np.column_stack([ay0 + r * np.sin(a), ax0 + r * np.cos(a)])
            label = f"{ob.name}: {section}"
        else:
            zb = min(z_low, az0)
            r = k * (az0 - zb)
            poly = np.array([[ay0, az0], [ay0 + r, zb], [ay0 - r, zb]])
            label = f"{ob.name} (silhouette)"
        patch = Polygon(poly, closed=True, facecolor=_PILLAR_COLOR, edgecolor="#7a6240", alpha=0.35,
                        lw=0.8, zorder=1, label=label)
        patch.set_gid(f"obstacle:{ob.name}")
        ax.add_patch(patch)
        handles.append(patch)
    return handles


#: the legend's words for the friction cone: it bounds the push at lift-off, not the targets
FRICTION_LABEL = "friction cone at p0:\npush directions n ± μt"


def _draw_friction(ax, view: str, p0, n, t, mu: float, reach: float, color="red", ls="-",
                   label=None, gid="friction_boundary", shade=True) -> list:
    """The rays p0 + s (n +- mu t) (s >= 0, length ``reach`` in the view), projected: the friction
    cone the push at lift-off stays in (targets lie outside it: the ropes and gravity bend the
    path).  Shaded, its legend entry is a patch with the fill and the edge."""
    if view != "top":
        return []
    h0, v0 = _view_coords("top", p0)
    pts = []
    for sgn in (1.0, -1.0):
        d = np.asarray(n, float) + sgn * mu * np.asarray(t, float)
        dh, dv = _view_coords("top", d)
        norm = math.hypot(dh, dv)
        if norm < 1e-12:
            continue
        pts.append((h0 + reach * dh / norm, v0 + reach * dv / norm))
    if len(pts) < 2:
        return []
    label = label or f"friction cone at p0 (μ = {mu:g}):\npush directions n ± μt"
    (line,) = ax.plot([pts[0][0], h0, pts[1][0]], [pts[0][1], v0, pts[1][1]], color=color, ls=ls, lw=1.0,
                      zorder=4, label="_" + label if shade else label)
    line.set_gid(gid)
    if not shade:
        return [line]
    wedge = Polygon([pts[0], (h0, v0), pts[1]], closed=True, facecolor=color, edgecolor="none",
                    alpha=0.07, zorder=0.5)
    wedge.set_gid("friction_wedge")
    ax.add_patch(wedge)
    from matplotlib.colors import to_rgba

    key = Polygon([[0, 0]], closed=True, facecolor=to_rgba(color, 0.15), edgecolor=color, lw=1.0, ls=ls,
                  label=label)
    return [key]


def _draw_anchor_p0(ax, view: str, p0, anchors=((0.0, 0.0, 0.0),)) -> list:
    """Every rope's anchor (black stars, at their places) and p0 (a green dot drawn over them:
    in the top view p0 is a few centimetres from the first anchor).  An anchor outside the
    panel (the side view ends at the targets and p0, the anchor may be metres above) is drawn
    at the panel's edge as an arrow pointing to it, and the legend says where it is."""
    a = np.asarray(anchors, float).reshape(-1, 3)
    h, v = _view_coords(view, a)
    label = "anchor" if len(a) == 1 else f"{len(a)} anchors"
    (anc,) = ax.plot(h, v, ls="none", marker="*", ms=7.0, color="black", zorder=6, label=label)
    anc.set_gid("anchor")
    h0, v0 = _view_coords(view, p0)
    (lo,) = ax.plot([h0], [v0], ls="none", marker="o", ms=4.5, mfc="limegreen", mec="darkgreen", mew=0.7,
                    zorder=6.5, label="lift-off point p0")
    lo.set_gid("p0")
    return [anc, lo]


def _anchors_off_panel(ax, view: str, anchors, box) -> list:
    """Anchors above a side view's panel: an arrow at the top edge under each, pointing up, and a
    legend entry with their height [m]."""
    if view != "side":
        return []
    a = np.asarray(anchors, float).reshape(-1, 3)
    above = a[a[:, 2] > box[3]]
    if not len(above):
        return []
    if len(above) == len(a):  # no anchor in the panel: the arrow is the legend's only anchor
        for line in ax.get_lines():
            if line.get_gid() == "anchor":
                line.set_label("_anchor")
    (arr,) = ax.plot(above[:, 1], np.full(len(above), box[3]), ls="none", marker=r"$\uparrow$", ms=8, color="black",
                     zorder=6, clip_on=False,
                     label="anchor above, at Z = " + ", ".join(f"{z:g}" for z in sorted(set(above[:, 2]))) + " m")
    arr.set_gid("anchor_above")
    return [arr]


def _box(points_df: pd.DataFrame, keys, p0, view: str, pad: float, anchors=((0.0, 0.0, 0.0),)):
    """(h0, h1, v0, v1): view limits covering the points, p0 and, in the top view, the anchors
    (the side view ends at the targets: an anchor metres above them is marked at the edge,
    :func:`_anchors_off_panel`)."""
    hk, vk = keys
    ah, av = _view_coords(view, np.asarray(anchors, float).reshape(-1, 3))
    if view != "top":
        ah, av = ah[:0], av[:0]
    h = np.concatenate([points_df[hk].to_numpy(float), ah, [_view_coords(view, p0)[0]]])
    v = np.concatenate([points_df[vk].to_numpy(float), av, [_view_coords(view, p0)[1]]])
    return float(h.min() - pad), float(h.max() + pad), float(v.min() - pad), float(v.max() + pad)


def _marker_size(points_df: pd.DataFrame, keys, axes_width_in: float, box) -> float:
    """Scatter size [pt^2]: about 70 % of the smaller grid spacing on screen."""
    h0, h1 = box[0], box[1]
    pt_per_m = axes_width_in * 72.0 / max(h1 - h0, 1e-9)
    spacings = []
    for k in keys:
        u = np.unique(points_df[k].to_numpy(float))
        if len(u) > 1:
            spacings.append(float(np.min(np.diff(u))))
    d_m = min(spacings) if spacings else 0.25
    size_pt = float(np.clip(0.7 * d_m * pt_per_m, 2.0, 9.0))
    return size_pt * size_pt


def _norm(values, log: bool):
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if log:
        v = v[v > 0]
    if v.size == 0:
        return LogNorm(1.0, 10.0) if log else Normalize(0.0, 1.0)
    lo, hi = float(v.min()), float(v.max())
    if hi <= lo:  # one value: a scale just wide enough to draw it
        hi = lo + max(0.01 * abs(lo), 1e-9)
    return LogNorm(lo, hi) if log else Normalize(lo, hi)


def _cmap():
    return mpl.colormaps["viridis"].with_extremes(bad="0.15")


def _scatter_points(ax, pts: pd.DataFrame, keys, color: str, norm, cmap, size: float, mu: float) -> list:
    """The markers of one panel; returns legend handles.  gids: ``reachable:mu=<mu>``,
    ``missed:mu=<mu>`` (miss-distance colouring) and ``<status>:mu=<mu>`` for faint points."""
    hk, vk = keys
    handles = []
    miss_mode = color == "miss_distance_m"
    for st in ("excluded", "error", "timeout", "unreachable", "solver_failed"):
        sub = pts[pts["status"] == st]
        if miss_mode and st != "excluded":
            coloured = sub[np.isfinite(sub["value"].to_numpy(float))]
            sub = sub[~np.isfinite(sub["value"].to_numpy(float))]
        if len(sub):
            kw = dict(_FAINT[st])
            sc = ax.scatter(sub[hk], sub[vk], s=size * (1.0 if st != "excluded" else 0.8), zorder=2,
                            alpha=0.9, label=_FAINT_LABEL[st], **kw)
            sc.set_gid(f"{st}:mu={mu:g}")
            handles.append(sc)
        if miss_mode and st != "excluded" and len(coloured):
            marker = {"solver_failed": "D", "unreachable": "s", "timeout": "v", "error": "P"}[st]
            sc = ax.scatter(coloured[hk], coloured[vk], c=coloured["value"], cmap=cmap, norm=norm, marker=marker,
                            s=size, zorder=3, linewidths=0.3, edgecolors="0.3",
                            label=f"{st}: miss distance")
            sc.set_gid(f"missed:{st}:mu={mu:g}")
            handles.append(sc)
    reach = pts[pts["status"] == "reachable"]
    if len(reach):
        if miss_mode:
            sc = ax.scatter(reach[hk], reach[vk], s=size * 0.6, c="black", marker="o", zorder=3, linewidths=0,
                            label="reachable")
        else:
            sc = ax.scatter(reach[hk], reach[vk], c=reach["value"], cmap=cmap, norm=norm, s=size, marker="o",
                            zorder=3, linewidths=0.25, edgecolors="0.2", plotnonfinite=True, label="reachable")
        sc.set_gid(f"reachable:mu={mu:g}")
        handles.append(sc)
    return handles


_AXIS_LABELS = {"top": ("Y [m]", "X [m] (out of the wall)"), "side": ("Y [m]", "Z [m]")}


#: the smallest panel height [in] of a map: a region grown far along Y (``sweep --grow``) makes the
#: equal-scale panels thin strips, whose axis label and title then run into the next panel
MIN_AXES_H_IN = 1.0


def _fit_box(box, view: str, axes_w: float, axes_h: float, min_h: float) -> tuple[tuple, float]:
    """(box, axes_h): the view box with its vertical range widened, away from the wall (larger X
    in the top view, lower Z in the side view), until the equal-scale panel is ``min_h`` [in] tall."""
    if axes_h >= min_h:
        return box, axes_h
    h0, h1, v0, v1 = box
    extra = (min_h / axes_w) * (h1 - h0) - (v1 - v0)
    return ((h0, h1, v0, v1 + extra) if view == "top" else (h0, h1, v0 - extra, v1)), min_h


def _axis_label(text: str, axes_h: float) -> str:
    """The vertical axis' label, its parenthesis on a second line when one line is longer than
    the panel is tall (it would run past the panel into the title or the next row)."""
    if " (" in text and text_width_in(text, mpl.rcParams["axes.labelsize"]) > axes_h:
        return text.replace(" (", "\n(", 1)
    return text


def _set_limits(ax, view: str, box) -> None:
    h0, h1, v0, v1 = box
    ax.set_xlim(h0, h1)
    if view == "top":
        ax.set_ylim(v1, v0)  # X grows downwards: seen from above with the wall at the top
    else:
        ax.set_ylim(v0, v1)
    ax.set_aspect("equal", adjustable="box")


def _dedupe_handles(handles) -> tuple[list, list]:
    seen, hs, ls = set(), [], []
    for h in handles:
        lab = h.get_label()
        if lab.startswith("_") or lab in seen:
            continue
        seen.add(lab)
        if getattr(h, "get_gid", lambda: None)() and str(h.get_gid()).startswith("reachable") and \
                hasattr(h, "get_array") and h.get_array() is not None:
            proxy = Line2D([], [], ls="none", marker="o", ms=5, mfc=mpl.colormaps["viridis"](0.6), mec="0.2",
                           mew=0.3, label=lab)
            hs.append(proxy)
        else:
            hs.append(h)
        ls.append(lab)
    return hs, ls


def colorbar(fig, mappable, ax, label: str, ticks=None, ticklabels=None, location: str = "bottom"):
    """A colour bar beside ``ax`` with its label (unit in brackets), optional ticks and labels,
    small tick labels and the gid ``colorbar`` (the tests find it by that)."""
    cb = fig.colorbar(mappable, ax=ax, location=location, shrink=0.85 if location == "bottom" else 0.9,
                      aspect=30 if location == "bottom" else 25, pad=0.02)
    cb.set_label(label)
    if ticks is not None:
        cb.set_ticks(list(ticks))
    if ticklabels is not None:
        cb.set_ticklabels(list(ticklabels))
    cb.ax.tick_params(length=2, labelsize=6)
    cb.ax.set_gid("colorbar")
    return cb


def legend_ncols(labels, width_in: float, fontsize: float = 6.0, max_cols: int = 4) -> int:
    """The most legend columns (at most ``max_cols``) whose entries -- handle, gap and the
    widest label of the column -- fit ``width_in`` [in]: a legend never runs off the figure."""
    labels = list(labels)
    for n in range(min(max_cols, max(len(labels), 1)), 0, -1):
        rows = -(-len(labels) // n)
        cols = [labels[i * rows:(i + 1) * rows] for i in range(n)]  # matplotlib fills column by column
        need = sum(max((text_width_in(t, fontsize) for t in c), default=0.0) + 0.32 for c in cols if c)
        if need <= width_in - 0.1:
            return n
    return 1


def legend_below(fig, handles, ncols: int | None = None) -> None:
    """The figure legend under the axes, one entry per label, in as many columns as fit."""
    hs, ls = _dedupe_handles(handles)
    ncols = ncols or legend_ncols(ls, fig.get_figwidth())
    fig.legend(hs, ls, loc="outside lower center", ncols=ncols, frameon=False, fontsize=6, handlelength=1.6,
               columnspacing=0.8)


def log_colorbar_ticks(cb, norm, min_labels: int = 4) -> list:
    """Plain labels on a logarithmic colour bar: at 1, 2, 5 x 10^k, or at every 1..9 x 10^k when
    those give fewer than ``min_labels`` labels inside the range, or else at ``min_labels`` values
    evenly spaced on the log scale (two significant digits) -- a bar spanning less than a decade
    has at least ``min_labels`` labels, never just its two ends.  None on the minor ticks (they
    collide within a decade).  Returns the tick values."""
    from matplotlib.ticker import FixedFormatter, FixedLocator, NullFormatter, NullLocator

    lo, hi = float(norm.vmin), float(norm.vmax)
    decades = range(int(math.floor(math.log10(lo))), int(math.ceil(math.log10(hi))) + 1)
    ticks = []
    for subs in ((1, 2, 5), (1, 2, 3, 4, 5, 6, 7, 8, 9)):
        ticks = [s * 10.0 ** k for k in decades for s in subs if lo * (1 - 1e-9) <= s * 10.0 ** k <= hi * (1 + 1e-9)]
        if len(ticks) >= min_labels:
            break
    if len(ticks) < min_labels:
        ticks = sorted({float(f"{v:.2g}") for v in np.geomspace(lo, hi, min_labels)})
    axis = cb.ax.xaxis if cb.orientation == "horizontal" else cb.ax.yaxis
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(FixedFormatter([f"{v:g}" for v in ticks]))
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())
    return ticks
