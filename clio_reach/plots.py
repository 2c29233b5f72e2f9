"""Figures of sweeps and plans: reachable-region maps, side views, Z slices, the friction study
and the trajectory/validation figure of one jump (paper, Section IV).

Every function here is pure: it takes a sweep DataFrame (the rows of
:func:`clio_reach.store.load_results`: one row per (mu, target)) or a plan dict (the
``solve --json`` object of :meth:`clio_reach.planner.Plan.as_dict`) and returns a
:class:`matplotlib.figure.Figure` on an Agg canvas.  pyplot is never imported, so no global
figure state is created or leaked; :func:`save_figure` writes PNG, PDF or SVG by the file's
extension with fixed metadata, so the same data gives the same bytes.

Conventions (world frame of :mod:`clio_reach`: anchor at the origin, X out of the wall, Z up; SI):

* **Top view** (map, slices): seen from above, Z towards the reader.  Y runs to the right and X
  downwards, so the wall line X = 0 is at the top and the reachable region (a few metres out
  of the wall, up to ten metres wide) fits a column.  Both axes have the same scale.
* **Side view**: seen from the front of the wall (from +X), Y to the right, Z up.
* **Combination over a projected axis**: several targets project onto one point of a view
  (in the top view, the Z levels of one (X, Y)).  One marker is drawn per point: a point is
  *reachable* when at least one of its targets is, and its colour is the ``combine``
  aggregate (default ``min``: e.g. the lowest winch energy over Z) of the colour column over
  its reachable targets.  A point with no reachable target is drawn faintly with the best
  status among its targets, in the order of :data:`clio_reach.status.STATUSES`.  With
  ``color="miss_distance_m"`` the not-reached points are coloured instead, by the aggregate
  of the miss distance of their best plans, and reachable points are plain black dots.
  The title says which aggregate was used.
* **Friction boundary**: the directions n +- mu t of the lift-off frame (the stored ``normal``
  and ``tangent``), drawn from p0 as red lines, projected onto the view.
* **Reachable area** (:func:`friction_summary`): the area [m^2] of the union of the grid cells
  of the distinct reachable (X, Y) points.  The cell of a grid point is its Voronoi cell on
  the grid lines of the dataset (all targets tried, of every mu): a grid line's cell width is
  half the distance from its neighbour below to its neighbour above, and the outermost lines
  get the full spacing to their one neighbour.  On a uniform grid this is the number of
  distinct reachable (X, Y) points times dX dY.  :func:`plot_map` with ``overlay=True`` draws
  the outline of exactly these cells.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from pathlib import Path

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

from . import status as _status
from .summary import cell_edges as _cell_edges, grid_widths, summarise  # noqa: F401 - grid_widths re-exported
from .errors import InputError
from .model import RobotParams
from .planner import dense_path_m
from .scene import HalfCone, Scene, lift_off_frame

#: Statuses of a sweep row, best first (the order used to combine points in a view).
STATUSES = _status.STATUSES
NOT_REACHED = _status.NOT_REACHED

#: Columns a map can be coloured by, with their axis label (unit in brackets).
COLOR_LABELS = {
    "winch_energy_J": "winch energy [J]",
    "winch_motor_J": "winch motor energy [J]",
    "winch_brake_J": "winch brake energy [J]",
    "winch_effort": "winch effort ∫(Fr·l̇)² dt [W²·s]",
    "kf_J": "landing kinetic energy K(tf) [J]",
    "tf_s": "jump duration tf [s]",
    "fun_N": "normal push Fu,n [N]",
    "fut_N": "tangential push Fu,t [N]",
    "miss_distance_m": "miss distance [m]",
    "final_error_m": "replay landing error [m]",
    "min_clearance_m": "smallest clearance [m]",
    "solve_time_s": "solve time [s]",
    "iterations": "IPOPT iterations [-]",
    "attempts": "solve attempts [-]",
}

#: Aggregates over a projected axis: name -> (words for the title, function).
COMBINE = {
    "min": ("lowest", "min"),
    "max": ("highest", "max"),
    "median": ("median", "median"),
    "mean": ("mean", "mean"),
}

COLUMN_WIDTH_IN = 3.5   # one column of a two-column paper
PAGE_WIDTH_IN = 7.16    # both columns
KEY_DECIMALS = 6        # grid coordinates are matched after rounding to 1 um

#: rcParams every figure is made and saved with (column-width fonts, deterministic output).
STYLE = {
    "font.family": "DejaVu Sans",
    "font.size": 8,
    "axes.titlesize": 8,
    "axes.labelsize": 8,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "legend.fontsize": 7,
    "legend.title_fontsize": 7,
    "figure.dpi": 100,
    "savefig.dpi": 300,
    "svg.hashsalt": "clio-reach",
    "svg.fonttype": "path",
    "pdf.fonttype": 42,
    "axes.grid": False,
    "image.cmap": "viridis",
}
SAVE_FORMATS = ("png", "pdf", "svg")
_METADATA = {
    "png": {"Software": None},
    "pdf": {"Creator": None, "Producer": None, "CreationDate": None},
    "svg": {"Creator": None, "Date": None},
}

# status -> scatter style of a point that is not reachable (faint, one shape each)
_FAINT = {
    "unreachable": dict(marker="x", c="0.55", linewidths=0.6),
    "solver_failed": dict(marker="o", facecolors="none", edgecolors="0.35", linewidths=0.6),
    "timeout": dict(marker="1", c="tab:orange", linewidths=0.7),
    "error": dict(marker="+", c="tab:purple", linewidths=0.7),
    "excluded": dict(marker=".", c="0.75", linewidths=0.0),
}
_FAINT_LABEL = {st: _status.DESCRIPTIONS[st] for st in _FAINT}
_WALL_COLOR = "#c9d6e8"      # the rock face, as the paper's blue shading
_PILLAR_COLOR = "#b59a72"


# --------------------------------------------------------------------------------------------
# input checks and data preparation
# --------------------------------------------------------------------------------------------


def _figure(width_in: float, height_in: float) -> Figure:
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _styled(func):
    """Build the figure under :data:`STYLE` (rcParams are read when artists are created)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with mpl.rc_context(STYLE):
            return func(*args, **kwargs)

    return wrapper


def figure_format(path) -> str:
    """The format of a figure file by its extension (png, pdf, svg); InputError otherwise."""
    ext = Path(path).suffix.lower().lstrip(".")
    if ext not in SAVE_FORMATS:
        raise InputError("-o", str(path), "a file name ending in " + ", ".join("." + e for e in SAVE_FORMATS))
    return ext


def save_figure(fig: Figure, path) -> Path:
    """Write ``fig`` to ``path``; the format is the extension (.png, .pdf, .svg).  Metadata that
    would change from run to run (dates, versions) is left out.  Returns the path."""
    path = Path(path)
    ext = figure_format(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with mpl.rc_context(STYLE):
        fig.savefig(path, format=ext, metadata=_METADATA[ext])
    return path


def _check_frame(df: pd.DataFrame, need=("mu", "x_m", "y_m", "z_m", "status")) -> None:
    if not isinstance(df, pd.DataFrame):
        raise InputError("results", type(df).__name__, "a pandas DataFrame of sweep rows")
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise InputError("results", f"columns {sorted(df.columns)}", "sweep rows with the columns " + ", ".join(need),
                         hint="missing " + ", ".join(missing))
    if len(df) == 0:
        raise InputError("results", "0 rows", "a dataset with at least one row")
    bad = sorted(set(df["status"].astype(str)) - set(STATUSES))
    if bad:
        raise InputError("status", bad[0], ", ".join(STATUSES))


def _check_color(df: pd.DataFrame, color: str) -> None:
    allowed = [c for c in COLOR_LABELS if c in df.columns]
    if color not in allowed:
        raise InputError("--color", color, ", ".join(allowed))


def _check_combine(combine: str) -> None:
    if combine not in COMBINE:
        raise InputError("--combine", combine, ", ".join(COMBINE))


def data_mus(df: pd.DataFrame) -> list:
    """The distinct friction coefficients of a dataset, ascending."""
    return sorted(float(m) for m in pd.unique(df["mu"].astype(float)))


def select_mu(df: pd.DataFrame, mu=None) -> tuple[pd.DataFrame, list]:
    """Rows of the requested mu (a number, a sequence, or None for all); returns (rows, mus).
    A mu is matched within 1e-9; one that is not in the data raises InputError."""
    _check_frame(df)
    have = data_mus(df)
    if mu is None:
        return df, have
    wanted = [mu] if np.isscalar(mu) else list(mu)
    if not wanted:
        return df, have
    chosen = []
    for m in wanted:
        try:
            m = float(m)
        except (TypeError, ValueError):
            raise InputError("--mu", m, "numbers, one of " + ", ".join(f"{h:g}" for h in have)) from None
        hit = [h for h in have if abs(h - m) <= 1e-9]
        if not hit:
            raise InputError("--mu", m, "a friction coefficient of the dataset: " + ", ".join(f"{h:g}" for h in have))
        if hit[0] not in chosen:
            chosen.append(hit[0])
    chosen.sort()
    mask = np.zeros(len(df), bool)
    mu_col = df["mu"].astype(float).to_numpy()
    for m in chosen:
        mask |= np.abs(mu_col - m) <= 1e-9
    return df[mask], chosen


def combine_points(df: pd.DataFrame, keys=("x_m", "y_m"), color: str = "winch_energy_J",
                   combine: str = "min") -> pd.DataFrame:
    """Collapse the rows of a dataset onto the points of a view (see the module docstring).

    Returns one row per (mu, *keys) with the key coordinates (rounded to 1 um), ``status``
    (reachable if any row is, else the best status of the rows), ``n_rows``, ``n_reachable``
    and ``value``: the ``combine`` aggregate of ``color`` over the reachable rows (for
    ``miss_distance_m``: over the rows of the points not reached, :data:`NOT_REACHED`),
    NaN where there is none.
    """
    _check_frame(df, ("mu", *keys, "status"))
    _check_color(df, color)
    _check_combine(combine)
    rank = {s: i for i, s in enumerate(STATUSES)}
    d = pd.DataFrame({k: np.round(df[k].astype(float).to_numpy(), KEY_DECIMALS) for k in keys})
    d.insert(0, "mu", df["mu"].astype(float).to_numpy())
    status = df["status"].astype(str).to_numpy()
    d["_rank"] = [rank[s] for s in status]
    d["_reach"] = status == "reachable"
    valued = np.isin(status, NOT_REACHED) if color == "miss_distance_m" else status == "reachable"
    d["_value"] = np.where(valued, pd.to_numeric(df[color], errors="coerce").to_numpy(float), np.nan)
    g = d.groupby(["mu", *keys], sort=True)
    out = g.agg(_rank=("_rank", "min"), n_rows=("_rank", "size"), n_reachable=("_reach", "sum"),
                value=("_value", COMBINE[combine][1])).reset_index()
    out.insert(len(keys) + 1, "status", [STATUSES[i] for i in out.pop("_rank")])
    out["n_reachable"] = out["n_reachable"].astype(int)
    if color == "miss_distance_m":  # a reachable point is not coloured by the misses of its other targets
        out.loc[out["status"] == "reachable", "value"] = np.nan
    return out


def _as_vec(v):
    if v is None:
        return None
    try:
        a = np.asarray(v, float).reshape(-1)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (3,) and np.all(np.isfinite(a)) else None


def lift_off(df: pd.DataFrame, scene: Scene | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p0, n, t) of a dataset: p0 from ``p0_m`` (one lift-off point per dataset), n and t
    from the first row that stores them (a sweep mirrored about Y = 0 stores the same frame),
    else from the scene's lift-off frame at p0."""
    if "p0_m" not in df.columns:
        raise InputError("results", "no p0_m column", "sweep rows with the lift-off point p0_m")
    p0s = [v for v in (_as_vec(x) for x in df["p0_m"]) if v is not None]
    if not p0s:
        raise InputError("p0_m", "no value", "the lift-off point [X, Y, Z] in m")
    p0 = p0s[0]
    for p in p0s[1:]:
        if np.max(np.abs(p - p0)) > 1e-9:
            raise InputError("p0_m", [float(c) for c in p], f"one lift-off point per dataset (first row: {list(map(float, p0))})")
    n = t = None
    if "normal" in df.columns and "tangent" in df.columns:
        for nv, tv in zip(df["normal"], df["tangent"]):
            n, t = _as_vec(nv), _as_vec(tv)
            if n is not None and t is not None:
                break
            n = t = None
    if n is None:
        fr = lift_off_frame(scene or Scene(), p0)
        n, t = np.asarray(fr.normal, float), np.asarray(fr.tangent, float)
    return p0, n, t


# --------------------------------------------------------------------------------------------
# drawing helpers
# --------------------------------------------------------------------------------------------


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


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


def _draw_friction(ax, view: str, p0, n, t, mu: float, reach: float, color="red", ls="-",
                   label=None, gid="friction_boundary", shade=True) -> list:
    """The rays p0 + s (n +- mu t) (s >= 0, length ``reach`` in the view), projected."""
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
    (line,) = ax.plot([pts[0][0], h0, pts[1][0]], [pts[0][1], v0, pts[1][1]], color=color, ls=ls, lw=1.0,
                      zorder=4, label=label or f"friction boundary n ± μt (μ = {mu:g})")
    line.set_gid(gid)
    out = [line]
    if shade:
        wedge = Polygon([pts[0], (h0, v0), pts[1]], closed=True, facecolor=color, edgecolor="none",
                        alpha=0.07, zorder=0.5)
        wedge.set_gid("friction_wedge")
        ax.add_patch(wedge)
    return out


def _draw_anchor_p0(ax, view: str, p0) -> list:
    (anc,) = ax.plot([0.0], [0.0], ls="none", marker="*", ms=9, color="black", zorder=6, label="anchor")
    anc.set_gid("anchor")
    h, v = _view_coords(view, p0)
    (lo,) = ax.plot([h], [v], ls="none", marker="o", ms=6.5, mfc="limegreen", mec="darkgreen", mew=0.8,
                    zorder=6, label="lift-off point p0")
    lo.set_gid("p0")
    return [anc, lo]


def _box(points_df: pd.DataFrame, keys, p0, view: str, pad: float):
    """(h0, h1, v0, v1): view limits covering the points, the anchor and p0."""
    hk, vk = keys
    h = np.concatenate([points_df[hk].to_numpy(float), [0.0], [_view_coords(view, p0)[0]]])
    v = np.concatenate([points_df[vk].to_numpy(float), [0.0], [_view_coords(view, p0)[1]]])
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


def _num(v: float) -> str:
    """A number for a label, with a real minus sign (as on the tick labels)."""
    return f"{float(v):g}".replace("-", "\u2212")


def _range_text(values, unit="m") -> str:
    v = np.unique(np.round(np.asarray(values, float), KEY_DECIMALS))
    if len(v) == 1:
        return f"{_num(v[0])} {unit}"
    return f"{_num(v.min())}…{_num(v.max())} {unit}, {len(v)} levels"


# --------------------------------------------------------------------------------------------
# views of a sweep
# --------------------------------------------------------------------------------------------


def _panel_grid(n: int, ncols_max: int) -> tuple[int, int]:
    ncols = min(n, ncols_max)
    return ncols, int(math.ceil(n / ncols))


def _views_figure(panels, view: str, keys, color: str, p0, n, t, scene, log: bool,
                  suptitle: str, pad: float, all_points: pd.DataFrame, section: str = "section") -> Figure:
    """Small multiples with shared axes and one colour scale.  ``panels``: list of
    (title, points DataFrame of :func:`combine_points`, mu, z_low) per panel."""
    ncols, nrows = _panel_grid(len(panels), 2 if view == "top" else 3)
    box = _box(all_points, keys, p0, view, pad)
    h_span, v_span = box[1] - box[0], box[3] - box[2]
    width = COLUMN_WIDTH_IN if len(panels) == 1 else PAGE_WIDTH_IN
    axes_w = (width - 0.7) / ncols - (0.1 if ncols > 1 else 0.0)
    axes_h = axes_w * v_span / h_span
    max_h = 4.2 if nrows == 1 else 2.6   # tall views (Y-Z) keep the equal scale and get narrower
    if axes_h > max_h:
        axes_h, axes_w = max_h, max_h * h_span / v_span
        width = max(COLUMN_WIDTH_IN, min(width, ncols * (axes_w + 0.8) + 0.3))
    fig = _figure(width, nrows * (axes_h + 0.45) + 1.5)  # the height is set when the legend is known
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)
    values = np.concatenate([p["value"].to_numpy(float) for _, p, _, _ in panels]) if panels else np.zeros(0)
    if log and np.any(values[np.isfinite(values)] <= 0.0):
        raise InputError("--log", color, "a column whose shown values are all positive (else a linear scale)")
    norm = _norm(values, log)
    cmap = _cmap()
    size = _marker_size(all_points, keys, axes_w, box)
    reach_len = math.hypot(h_span, v_span)
    handles = []
    coloured = False
    one_mu = len({mu for _, _, mu, _ in panels}) == 1
    for i, (title, pts, mu, z_low) in enumerate(panels):
        ax = axes[i // ncols][i % ncols]
        handles += _draw_wall(ax, view, box)
        handles += _draw_obstacles(ax, view, scene, z_low, section)
        handles += _draw_friction(ax, view, p0, n, t, mu, reach_len,
                                  label=None if one_mu else "friction boundary n ± μt (μ of the panel)")
        hs = _scatter_points(ax, pts, keys, color, norm, cmap, size, mu)
        coloured |= any(hasattr(h, "get_array") and h.get_array() is not None for h in hs)
        handles += hs
        handles += _draw_anchor_p0(ax, view, p0)
        ax.set_title(title)
        _set_limits(ax, view, box)
        ax.tick_params(direction="out", length=2.5)
        if i // ncols == nrows - 1 or i + ncols >= len(panels):  # the lowest panel of its column
            ax.set_xlabel(_AXIS_LABELS[view][0])
            ax.xaxis.set_tick_params(labelbottom=True)
        if i % ncols == 0:
            ax.set_ylabel(_AXIS_LABELS[view][1])
    for j in range(len(panels), nrows * ncols):
        axes[j // ncols][j % ncols].set_visible(False)
    used = [axes[i // ncols][i % ncols] for i in range(len(panels))]
    if coloured:
        sm = mpl.cm.ScalarMappable(norm=norm, cmap=cmap)
        cb = fig.colorbar(sm, ax=used, location="bottom", shrink=0.8 if len(panels) == 1 else 0.5,
                          aspect=35, pad=0.02)
        cb.set_label(COLOR_LABELS[color])
        cb.ax.set_gid("colorbar")
        cb.ax.tick_params(length=2.5)
        if log:  # labels at 1, 2, 5 x 10^k, none on the minor ticks (they collide within a decade)
            cb.ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            cb.ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
            cb.ax.xaxis.set_minor_formatter(NullFormatter())
    hs, ls = _dedupe_handles(handles)
    legend_cols = 2 if width < 5 else 4
    fig.legend(hs, ls, loc="outside lower center", ncols=legend_cols, frameon=False,
               handlelength=1.6, columnspacing=1.0, borderaxespad=0.2)
    fig.suptitle(suptitle, fontsize=7)
    # panels (with title and tick labels), colour bar, legend rows, suptitle [in]
    fig.set_size_inches(width, nrows * (axes_h + 0.5) + (0.6 if coloured else 0.0)
                        + 0.15 * math.ceil(len(hs) / legend_cols) + 0.35)
    return fig


def _combine_words(color: str, combine: str, over: str, levels) -> str:
    """Title text saying how the points of a view were combined."""
    word = COMBINE[combine][0]
    if color == "miss_distance_m":
        return f"not reached: {word} miss distance over {over} ({_range_text(levels)})"
    return f"colour: {word} over {over} ({_range_text(levels)})"


@_styled
def plot_map(df: pd.DataFrame, mu=None, color: str = "winch_energy_J", overlay: bool = False,
             scene: Scene | None = None, combine: str = "min", log: bool = False) -> Figure:
    """Top view (X–Y) of the reachable targets: one marker per (X, Y), coloured by ``color``
    combined over Z with ``combine`` (see the module docstring); faint markers for the points
    not reached; anchor, p0, wall line and friction boundary; obstacle sections when a scene is
    given.  Several mu: small multiples with shared axes and one colour scale, or with
    ``overlay`` each mu's reachable-region outline on one map (:func:`reachable_outline`)."""
    rows, mus = select_mu(df, mu)
    _check_color(rows, color)
    _check_combine(combine)
    p0, n, t = lift_off(rows, scene)
    pts = combine_points(rows, ("x_m", "y_m"), color, combine)
    z_levels = rows["z_m"].astype(float)
    z_low = float(z_levels.min())
    if overlay:
        return _overlay_map(rows, pts, mus, p0, n, t, scene, z_low)
    panels = [(f"μ = {m:g}", pts[pts["mu"] == m], m, z_low) for m in mus]
    sup = _combine_words(color, combine, "Z", z_levels)
    return _views_figure(panels, "top", ("y_m", "x_m"), color, p0, n, t, scene, log, sup, 0.35, pts,
                         f"section at Z = {_num(z_low)} m (widest)")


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


@_styled
def plot_side(df: pd.DataFrame, mu=None, color: str = "winch_energy_J", scene: Scene | None = None,
              combine: str = "min", log: bool = False) -> Figure:
    """Side view (Y–Z, seen from the front of the wall) of the same data, combined over X."""
    rows, mus = select_mu(df, mu)
    _check_color(rows, color)
    p0, n, t = lift_off(rows, scene)
    pts = combine_points(rows, ("y_m", "z_m"), color, combine)
    z_low = float(rows["z_m"].astype(float).min())
    panels = [(f"μ = {m:g}", pts[pts["mu"] == m], m, z_low) for m in mus]
    sup = _combine_words(color, combine, "X", rows["x_m"].astype(float))
    return _views_figure(panels, "side", ("y_m", "z_m"), color, p0, n, t, scene, log, sup, 0.6, pts)


def z_bands(z_values, bands: int | None = None) -> list:
    """Split the distinct Z levels into ``bands`` groups of consecutive levels (as equal in
    size as possible; default min(levels, 6)), highest first; returns lists of levels."""
    levels = np.unique(np.round(np.asarray(z_values, float), KEY_DECIMALS))[::-1]
    if bands is None:
        bands = min(len(levels), 6)
    if not isinstance(bands, (int, np.integer)) or bands < 1:
        raise InputError("--bands", bands, f"a whole number from 1 to {len(levels)}")
    bands = min(int(bands), len(levels))
    return [list(map(float, g)) for g in np.array_split(levels, bands)]


@_styled
def plot_slices(df: pd.DataFrame, mu=None, color: str = "winch_energy_J", scene: Scene | None = None,
                combine: str = "min", bands: int | None = None, log: bool = False) -> Figure:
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
        panels.append((name, pts, mus[0], lo))
        all_pts.append(pts)
    sup = f"μ = {mus[0]:g}; " + _combine_words(color, combine, "the Z levels of each band", rows["z_m"].astype(float))
    return _views_figure(panels, "top", ("y_m", "x_m"), color, p0, n, t, scene, log, sup, 0.35,
                         pd.concat(all_pts, ignore_index=True), "section at the band's lowest Z")


# --------------------------------------------------------------------------------------------
# friction study
# --------------------------------------------------------------------------------------------


def friction_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per mu: the table of :func:`clio_reach.summary.summarise` (counts by status,
    ``reachable_share`` 0..1, ``reachable_cells``, ``reachable_area_m2``, winch energy and
    solve-time statistics): the numbers of ``clio-reach summary`` and the nightly report."""
    _check_frame(df)
    return summarise(df)


def summary_markdown(summary: pd.DataFrame) -> str:
    """The friction summary as a Markdown table, with a note on how the area is counted."""
    cols = [("mu", "μ", "{:g}"), ("targets", "targets", "{:d}"), ("admissible", "admissible", "{:d}"),
            *((st, st.replace("_", " "), "{:d}") for st in STATUSES),
            ("reachable_share", "reachable share [%]", "{:.1f}"), ("reachable_cells", "reachable (X, Y) cells", "{:d}"),
            ("reachable_area_m2", "reachable area [m²]", "{:.3g}"),
            ("median_winch_energy_J", "median winch energy [J]", "{:.4g}")]
    lines = ["| " + " | ".join(h for _, h, _ in cols) + " |", "|" + "|".join("---:" for _ in cols) + "|"]
    for _, r in summary.iterrows():
        cells = []
        for key, _, fmt in cols:
            v = r[key]
            if key == "reachable_share":
                v = 100.0 * v
            if isinstance(v, float) and not math.isfinite(v):
                cells.append("–")
            else:
                cells.append(fmt.format(int(v)) if fmt == "{:d}" else fmt.format(float(v)))
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Reachable share: reachable / admissible targets (all but the excluded ones). Reachable area: "
              "X–Y projection, the union of the grid cells of the distinct (X, Y) with at least one reachable "
              "Z level (cell = grid spacing dX × dY on a uniform grid). Median winch energy over the reachable "
              "targets."]
    return "\n".join(lines) + "\n"


@_styled
def plot_friction(summary: pd.DataFrame) -> Figure:
    """Reachable share, reachable area and median winch energy against mu (three stacked
    panels with a shared mu axis), from :func:`friction_summary`."""
    need = ("mu", "reachable_share", "reachable_area_m2", "median_winch_energy_J")
    if not isinstance(summary, pd.DataFrame) or any(c not in summary.columns for c in need) or len(summary) == 0:
        raise InputError("summary", type(summary).__name__, "the DataFrame of friction_summary() with " + ", ".join(need))
    fig = _figure(COLUMN_WIDTH_IN, 4.4)
    axes = fig.subplots(3, 1, sharex=True)
    mu = summary["mu"].to_numpy(float)
    series = [
        (100.0 * summary["reachable_share"].to_numpy(float), "reachable share [%]", "share", "tab:blue"),
        (summary["reachable_area_m2"].to_numpy(float), "reachable area,\nX–Y projection [m²]", "area", "tab:green"),
        (summary["median_winch_energy_J"].to_numpy(float), "median winch energy\nof reachable targets [J]", "energy",
         "tab:orange"),
    ]
    for ax, (y, label, gid, col) in zip(axes, series):
        (line,) = ax.plot(mu, y, marker="o", ms=3.5, color=col, lw=1.2)
        line.set_gid(gid)
        ax.set_ylabel(label)
        ax.grid(True, lw=0.4, color="0.85")
        ax.tick_params(direction="out", length=2.5)
        finite = y[np.isfinite(y)]
        if finite.size and gid != "energy":  # share and area from zero; the share at most 100 %
            top = max(float(finite.max()) * 1.1, 1e-9)
            ax.set_ylim(0.0, min(top, 105.0) if gid == "share" else top)
    axes[-1].set_xlabel("friction coefficient μ [-]")
    axes[-1].set_xticks(mu)
    axes[-1].set_xticklabels([f"{m:g}" for m in mu])
    fig.suptitle("Friction study (area: distinct reachable (X, Y) grid cells × cell area)", fontsize=7)
    return fig


# --------------------------------------------------------------------------------------------
# one jump: trajectory, winch force, validation error
# --------------------------------------------------------------------------------------------

PLAN_KEYS = ("p0_m", "target_m", "normal", "tangent", "fun_N", "fut_N", "fr_N", "tf_s", "mu", "path_t_s", "path_m")


def _check_plan(plan) -> None:
    if not isinstance(plan, dict):
        raise InputError("plan", type(plan).__name__, "a plan dict (solve --json)")
    missing = [k for k in PLAN_KEYS if k not in plan]
    if missing:
        raise InputError("plan", "keys " + ", ".join(sorted(plan)), "a plan of solve --json with " + ", ".join(PLAN_KEYS),
                         hint="missing " + ", ".join(missing))
    if not (isinstance(plan["tf_s"], (int, float)) and math.isfinite(plan["tf_s"]) and plan["tf_s"] > 0):
        raise InputError("plan.tf_s", plan["tf_s"], "a positive jump duration [s]")
    if len(plan["fr_N"]) == 0 or len(plan["path_t_s"]) < 2:
        raise InputError("plan", f"{len(plan['fr_N'])} controls, {len(plan['path_t_s'])} path nodes",
                         "a plan with its controls fr_N and planned path")


def replay_for_plot(plan: dict, scene: Scene | None = None, params: RobotParams | None = None):
    """Replay of a plan (:func:`clio_reach.simulate.replay_plan`) with the plan's own mass and
    thrust duration; the scene must be the plan's (one threshold per surface)."""
    from .simulate import replay_plan

    _check_plan(plan)
    params = params or RobotParams()
    params = replace(params, mass_kg=float(plan.get("mass_kg", params.mass_kg)),
                     tth_s=float(plan.get("tth_s", params.tth_s)))
    thr = plan.get("thresholds_m")
    if scene is None:
        scene_r, thr = Scene(), None
    else:
        scene_r = scene
        if thr is not None and len(thr) != len(scene.surfaces):
            raise InputError("--config", f"a scene with {len(scene.surfaces)} surfaces",
                             f"the scene the plan was made in ({len(thr)} surfaces, one threshold each)")
    return replay_plan(plan, scene_r, params, thr), params


def validation_error(plan: dict, replay) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], e (n, 3) [m]): planned minus replayed position at the plan's node times up to
    the end of the replay.  The replay is interpolated with cubic Hermite splines on its own
    positions and velocities (dense RK45 samples), so the interpolation error is far below the
    error being shown."""
    from scipy.interpolate import CubicHermiteSpline

    t_plan = np.asarray(plan["path_t_s"], float)
    p_plan = np.asarray(plan["path_m"], float).reshape(-1, 3)
    t_rep = np.asarray(replay.t_s, float)
    x_rep = np.asarray(replay.x, float)
    keep = np.concatenate([[True], np.diff(t_rep) > 1e-12])
    t_rep, x_rep = t_rep[keep], x_rep[keep]
    spline = CubicHermiteSpline(t_rep, x_rep[:, 0:3], x_rep[:, 3:6], axis=0)
    inside = (t_plan >= t_rep[0]) & (t_plan <= t_rep[-1] + 1e-12)
    t = t_plan[inside]
    return t, p_plan[inside] - spline(np.minimum(t, t_rep[-1]))


Z_BOX_MAX = 1.5  # the 3-D box is at most this many times taller than wide (X and Y keep one scale)


def _set_box_3d(ax, lo, hi) -> None:
    """Limits lo..hi; X and Y on one scale, Z on the same scale unless the box would be more
    than :data:`Z_BOX_MAX` times taller than wide (then Z is compressed: read its ticks)."""
    span = np.maximum(np.asarray(hi) - np.asarray(lo), 1e-3)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect((span[0], span[1], min(span[2], Z_BOX_MAX * max(span[0], span[1]))))


def _length_unit(max_m: float) -> tuple[float, str]:
    """(factor, unit) that shows lengths up to ``max_m`` [m] with a few digits."""
    if not math.isfinite(max_m) or max_m >= 0.1:
        return 1.0, "m"
    if max_m >= 1e-4:
        return 1e3, "mm"
    if max_m >= 1e-7:
        return 1e6, "µm"
    return 1e9, "nm"


@_styled
def plot_jump(plan: dict, scene: Scene | None = None, params: RobotParams | None = None, replay=None) -> Figure:
    """The trajectory figure of one plan: (top) the 3-D path from p0 to pf (planned and
    replayed) with the wall, the anchor, the obstacle surfaces of ``scene`` and the friction
    wedge n +- mu t at lift-off; (middle) Fr(t), piecewise constant on N equal intervals of
    [0, tf]; (bottom) the validation error |planned - replayed| over time at the plan's nodes
    (:func:`validation_error`).  ``replay`` defaults to :func:`replay_for_plot`."""
    from matplotlib.ticker import MaxNLocator
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    _check_plan(plan)
    if replay is None:
        replay, params = replay_for_plot(plan, scene, params)
    params = params or RobotParams()
    p0 = np.asarray(plan["p0_m"], float)
    pf = np.asarray(plan["target_m"], float)
    n = np.asarray(plan["normal"], float)
    tan = np.asarray(plan["tangent"], float)
    mu = float(plan["mu"])
    path = dense_path_m(plan)
    rep_p = np.asarray(replay.x, float)[:, 0:3]

    fig = _figure(COLUMN_WIDTH_IN, 6.6)
    gs = fig.add_gridspec(4, 1, height_ratios=[3.0, 0.4, 1.0, 1.1])
    ax3 = fig.add_subplot(gs[0], projection="3d")
    ax3.set_gid("trajectory")
    reach = 0.25 * float(np.linalg.norm(pf - p0))  # length of the friction wedge's sides [m]
    tips = [p0 + reach * _unit(n + s * mu * tan) for s in (1.0, -1.0)]
    every = np.vstack([path, rep_p, [[0.0, 0.0, 0.0]], p0[None], pf[None], tips])
    lo, hi = every.min(axis=0), every.max(axis=0)
    margin = np.maximum(0.05 * (hi - lo), 0.2)
    lo, hi = lo - margin, hi + margin
    lo[0] = min(lo[0], 0.0)
    hi[2] = max(hi[2], 0.0)

    # wall (rock face) X = 0
    yy, zz = np.meshgrid([lo[1], hi[1]], [lo[2], hi[2]])
    wall = ax3.plot_surface(np.zeros_like(yy), yy, zz, color="tab:blue", alpha=0.12, linewidth=0, shade=False)
    wall.set_gid("wall")
    handles = [Polygon([[0, 0]], facecolor="tab:blue", alpha=0.25, label="wall (X = 0)")]
    # obstacles: half cones between the apex and the lowest point shown
    for ob in (scene.obstacles if scene is not None else ()):
        if not isinstance(ob, HalfCone):
            continue
        ax0, ay0, az0 = (float(c) for c in ob.apex_m)
        k = float(ob.radius_per_depth)
        # a fine mesh: the facets crossing the box are dropped (axlim_clip), the edge stays smooth
        a = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 121)
        A, Z = np.meshgrid(a, np.linspace(min(lo[2], az0), az0, 61))
        R = k * (az0 - Z)
        surf = ax3.plot_surface(ax0 + R * np.cos(A), ay0 + R * np.sin(A), Z, color=_PILLAR_COLOR, alpha=0.3,
                                linewidth=0.15, edgecolor="#7a6240", shade=False, axlim_clip=True)
        surf.set_gid(f"obstacle:{ob.name}")
        handles.append(Polygon([[0, 0]], facecolor=_PILLAR_COLOR, alpha=0.5, label=ob.name))
    # friction wedge at lift-off: the push directions n +- mu t
    wedge = Poly3DCollection([[p0, tips[0], tips[1]]], facecolors=[(1.0, 0.0, 0.0, 0.25)], edgecolors=["red"],
                             linewidths=0.8)
    wedge.set_gid("friction_wedge")
    ax3.add_collection3d(wedge)
    handles.append(Polygon([[0, 0]], facecolor="red", alpha=0.3, edgecolor="red",
                           label=f"friction wedge n ± μt (μ = {mu:g})"))
    (lp,) = ax3.plot(path[:, 0], path[:, 1], path[:, 2], color="black", lw=1.2, label="planned path")
    lp.set_gid("planned_path")
    (lr,) = ax3.plot(rep_p[:, 0], rep_p[:, 1], rep_p[:, 2], color="tab:orange", lw=1.0, ls="--",
                     label="replay (RK45)")
    lr.set_gid("replay_path")
    (la,) = ax3.plot([0.0], [0.0], [0.0], ls="none", marker="*", ms=9, color="black", label="anchor")
    la.set_gid("anchor")
    (l0,) = ax3.plot([p0[0]], [p0[1]], [p0[2]], ls="none", marker="o", ms=6, mfc="limegreen", mec="darkgreen",
                     label="lift-off point p0")
    l0.set_gid("p0")
    (lf,) = ax3.plot([pf[0]], [pf[1]], [pf[2]], ls="none", marker="o", ms=6, mfc="red", mec="darkred",
                     label="target pf")
    lf.set_gid("pf")
    handles += [lp, lr, la, l0, lf]
    _set_box_3d(ax3, lo, hi)
    ax3.view_init(elev=16.0, azim=-40.0)
    for axis in (ax3.xaxis, ax3.yaxis, ax3.zaxis):
        axis.set_major_locator(MaxNLocator(3 if axis is not ax3.zaxis else 4))
    ax3.set_xlabel("X [m]", labelpad=-7)
    ax3.set_ylabel("Y [m]", labelpad=-7)
    ax3.set_zlabel("Z [m]", labelpad=-6)
    ax3.tick_params(labelsize=6, pad=-3)
    status = plan.get("status", "?")
    fu = f"({plan['fun_N']:.0f}, {plan['fut_N']:.0f})".replace("-", "\u2212")
    ax3.set_title(f"p0 = ({', '.join(_num(c) for c in p0)}) m → pf = ({', '.join(_num(c) for c in pf)}) m\n"
                  f"μ = {mu:g}, tf = {plan['tf_s']:.3g} s, Fu = {fu} N, {status}"
                  + ("" if scene is not None else "\nobstacles not drawn: no scene given"), fontsize=7)
    axl = fig.add_subplot(gs[1])
    axl.set_axis_off()
    axl.legend(handles=handles, loc="center", ncols=3, fontsize=6, frameon=False, handlelength=1.4,
               columnspacing=0.8, borderaxespad=0.0)

    # winch force
    axf = fig.add_subplot(gs[2])
    axf.set_gid("winch_force")
    fr = np.asarray(plan["fr_N"], float)
    edges = np.linspace(0.0, float(plan["tf_s"]), len(fr) + 1)
    st = axf.stairs(fr, edges, color="tab:blue", lw=1.2, baseline=None, label="Fr")
    st.set_gid("fr")
    bound = axf.axhline(-params.fr_max_N, color="0.5", ls=":", lw=0.8)
    bound.set_gid("fr_bound")
    axf.text(0.99, -params.fr_max_N, "−Fr,max", transform=axf.get_yaxis_transform(), ha="right", va="bottom",
             fontsize=6, color="0.4")
    axf.axhline(0.0, color="0.3", lw=0.5)
    axf.set_ylabel("winch force\nFr [N]")
    axf.set_xlim(0.0, float(plan["tf_s"]))
    axf.set_ylim(-1.1 * params.fr_max_N, 0.1 * params.fr_max_N)
    axf.set_title(f"Fr(t): {len(fr)} piecewise-constant steps on [0, tf]", fontsize=7)
    axf.tick_params(direction="out", length=2.5, labelbottom=False)

    # validation error
    axe = fig.add_subplot(gs[3], sharex=axf)
    axe.set_gid("validation_error")
    t, e = validation_error(plan, replay)
    norm_e = np.linalg.norm(e, axis=1)
    fe = float(getattr(replay, "final_error_m", math.nan))
    scale, unit = _length_unit(float(np.nanmax(norm_e)) if norm_e.size else math.nan)
    for i, (name, col) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"))):
        (lc,) = axe.plot(t, scale * np.abs(e[:, i]), color=col, lw=0.6, alpha=0.8, label=f"|e{name}|")
        lc.set_gid(f"error_{name}")
    (ln,) = axe.plot(t, scale * norm_e, color="black", lw=1.0, marker="o", ms=1.4, label="‖e‖")
    ln.set_gid("error_norm")
    if getattr(replay, "wall_contact_s", None) is not None:
        axe.axvline(replay.wall_contact_s, color="red", ls="--", lw=0.8, label="replay hits the wall")
    axe.set_ylabel(f"planned − replayed\n[{unit}]")
    axe.set_xlabel("t [s]")
    axe.set_ylim(bottom=0.0)
    axe.legend(loc="upper right", fontsize=6, frameon=False, ncols=4, handlelength=1.2, columnspacing=0.8)
    axe.tick_params(direction="out", length=2.5)
    fscale, funit = _length_unit(fe)
    axe.set_title(f"validation at the plan's nodes; replay landing error {fscale * fe:.3g} {funit}", fontsize=7)
    return fig
