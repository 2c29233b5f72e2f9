"""The friction study: per-mu counts, share, area and energy (:func:`friction_summary`), its
Markdown table and figure."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..errors import InputError
from .plot_data import KEY_DECIMALS, STATUSES, _check_frame, data_mus, grid_widths, lift_off
from .plot_style import COLUMN_WIDTH_IN, _figure, _styled
from ..sweeps.summary import summarise


def friction_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per mu: the table of :func:`clio_reach.sweeps.summary.summarise` (counts by status,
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


def cone_area_m2(df: pd.DataFrame, mu: float) -> float:
    """The friction cone's own area [m^2] on the tried grid: the cells (as the reachable area
    counts them) of the distinct tried (X, Y) whose centre lies in the X-Y projection of the
    wedge p0 + a (n + mu t) + b (n - mu t), a, b >= 0."""
    p0, n, t = lift_off(df)
    dp = np.array([n[0] + mu * t[0], n[1] + mu * t[1]])
    dm = np.array([n[0] - mu * t[0], n[1] - mu * t[1]])
    A = np.column_stack([dp, dm])
    if abs(np.linalg.det(A)) < 1e-12:
        return 0.0
    wx = grid_widths(df["x_m"].astype(float))
    wy = grid_widths(df["y_m"].astype(float))
    area = 0.0
    for x, w_x in wx.items():
        for y, w_y in wy.items():
            a, b = np.linalg.solve(A, np.array([x - p0[0], y - p0[1]]))
            if a >= -1e-9 and b >= -1e-9:
                area += w_x * w_y
    return float(area)


def common_energy(df: pd.DataFrame, column: str = "winch_energy_J") -> pd.DataFrame:
    """Per mu, ``column`` over the fixed set of targets reachable at every mu of the dataset
    (so that a change with mu is not a change of the set): ``n`` targets, ``median``, ``q25``
    and ``q75`` [the column's unit]."""
    _check_frame(df)
    mus = data_mus(df)
    key = pd.Series(list(zip(np.round(df["x_m"].astype(float), KEY_DECIMALS), np.round(df["y_m"].astype(float), KEY_DECIMALS),
                             np.round(df["z_m"].astype(float), KEY_DECIMALS))), index=df.index)
    reach = df["status"].astype(str) == "reachable"
    mu_col = df["mu"].astype(float).to_numpy()
    sets = [set(key[reach & (np.abs(mu_col - m) <= 1e-9)]) for m in mus]
    common = set.intersection(*sets) if sets else set()
    out = []
    for m in mus:
        sel = reach & (np.abs(mu_col - m) <= 1e-9) & key.isin(common)
        v = pd.to_numeric(df.loc[sel, column], errors="coerce").dropna().to_numpy(float) if column in df else np.zeros(0)
        q = np.percentile(v, [25, 50, 75]) if v.size else [math.nan] * 3
        out.append({"mu": m, "n": int(v.size), "q25": float(q[0]), "median": float(q[1]), "q75": float(q[2])})
    return pd.DataFrame(out)


@_styled
def plot_friction(summary: pd.DataFrame, df: pd.DataFrame | None = None) -> Figure:
    """Reachable share, reachable area and winch energy against mu (three stacked panels with
    a shared mu axis), from :func:`friction_summary`.  With the sweep rows ``df``: the area
    panel gets the friction cone's own area (:func:`cone_area_m2`) as a reference line, and the
    energy panel shows the median and interquartile range over the targets reachable at every
    mu (:func:`common_energy`), a fixed set, on an axis from zero so that noise does not read
    as a trend.  Without ``df``: the median over each mu's own reachable targets."""
    need = ("mu", "reachable_share", "reachable_area_m2", "median_winch_energy_J")
    if not isinstance(summary, pd.DataFrame) or any(c not in summary.columns for c in need) or len(summary) == 0:
        raise InputError("summary", type(summary).__name__, "the DataFrame of friction_summary() with " + ", ".join(need))
    fig = _figure(COLUMN_WIDTH_IN, 4.6)
    axes = fig.subplots(3, 1, sharex=True)
    mu = summary["mu"].to_numpy(float)
    share = 100.0 * summary["reachable_share"].to_numpy(float)
    area = summary["reachable_area_m2"].to_numpy(float)
    for ax in axes:
        ax.grid(True, lw=0.4, color="0.85")
        ax.tick_params(direction="out", length=2.5)
    (l_share,) = axes[0].plot(mu, share, marker="o", ms=3.5, color="tab:blue", lw=1.2)
    l_share.set_gid("share")
    axes[0].set_ylabel("reachable share\nof admissible targets [%]")
    axes[0].set_ylim(0.0, min(max(np.nanmax(share) * 1.15, 1e-9), 105.0) if np.isfinite(share).any() else 100.0)
    (l_area,) = axes[1].plot(mu, area, marker="o", ms=3.5, color="tab:green", lw=1.2, label="reachable")
    l_area.set_gid("area")
    top = np.nanmax(area) if np.isfinite(area).any() else 1.0
    if df is not None:
        cone = np.array([cone_area_m2(df, m) for m in mu])
        (l_cone,) = axes[1].plot(mu, cone, color="red", ls="--", lw=1.0, label="friction cone n ± μt")
        l_cone.set_gid("cone_area")
        top = max(top, float(np.nanmax(cone)))
        axes[1].legend(loc="best", fontsize=6, frameon=False)  # where it covers the least data
    axes[1].set_ylim(0.0, 1.1 * max(top, 1e-9))
    axes[1].set_ylabel("area, X–Y projection\nof the tried grid [m²]")
    if df is not None:
        ce = common_energy(df)
        (l_e,) = axes[2].plot(ce["mu"], ce["median"], marker="o", ms=3.5, color="tab:orange", lw=1.2, label="median")
        l_e.set_gid("energy")
        band = axes[2].fill_between(ce["mu"], ce["q25"], ce["q75"], color="tab:orange", alpha=0.25, lw=0,
                                    label="25–75 %")
        band.set_gid("energy_spread")
        n_common = int(ce["n"].max()) if len(ce) else 0
        axes[2].set_ylabel("winch energy [J]")
        axes[2].set_title(f"winch energy of the {n_common} targets reachable at every μ", fontsize=7)
        axes[2].legend(loc="best", fontsize=6, frameon=False, ncols=2)
        hi = float(np.nanmax(ce["q75"])) if np.isfinite(ce["q75"]).any() else 1.0
    else:
        y = summary["median_winch_energy_J"].to_numpy(float)
        (l_e,) = axes[2].plot(mu, y, marker="o", ms=3.5, color="tab:orange", lw=1.2)
        l_e.set_gid("energy")
        axes[2].set_ylabel("median winch energy\nof reachable targets [J]")
        hi = float(np.nanmax(y)) if np.isfinite(y).any() else 1.0
    axes[2].set_ylim(0.0, 1.25 * max(hi, 1e-9))
    axes[-1].set_xlabel("friction coefficient μ [-]")
    axes[-1].set_xticks(mu)
    axes[-1].set_xticklabels([f"{m:g}" for m in mu])
    refined = "refined" in summary and bool((pd.to_numeric(summary["refined"], errors="coerce").fillna(0) > 0).any())
    fig.suptitle("Friction study (area: distinct reachable (X, Y) grid cells × cell area"
                 + (";\non a box grid bounded by the refined frontier of sweep --refine)" if refined else ")"),
                 fontsize=7)
    return fig
