"""The friction study: per-mu counts, share, area and energy (:func:`friction_summary`), its
Markdown table and figure."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from .errors import InputError
from .plot_data import KEY_DECIMALS, STATUSES, _check_frame, data_mus, grid_widths
from .plot_style import COLUMN_WIDTH_IN, _figure, _styled


def friction_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per mu: target counts by status, ``reachable_share`` (reachable / admissible targets,
    i.e. all but the excluded ones; 0..1), ``reachable_cells`` (distinct reachable (X, Y)),
    ``reachable_area_m2`` (the union of their grid cells, see the module docstring) and
    ``median_winch_energy_J`` over the reachable targets."""
    _check_frame(df)
    wx = grid_widths(df["x_m"].astype(float))
    wy = grid_widths(df["y_m"].astype(float))
    out = []
    status = df["status"].astype(str)
    for m in data_mus(df):
        sel = np.abs(df["mu"].astype(float).to_numpy() - m) <= 1e-9
        st = status[sel]
        counts = {s: int((st == s).sum()) for s in STATUSES}
        reach = df[sel & (status == "reachable").to_numpy()]
        cells = {(float(x), float(y)) for x, y in zip(np.round(reach["x_m"].astype(float), KEY_DECIMALS),
                                                      np.round(reach["y_m"].astype(float), KEY_DECIMALS))}
        area = float(sum(wx[x] * wy[y] for x, y in cells))
        admissible = int(sel.sum()) - counts["excluded"]
        energy = pd.to_numeric(reach["winch_energy_J"], errors="coerce") if "winch_energy_J" in reach else pd.Series([], dtype=float)
        out.append({
            "mu": m, "targets": int(sel.sum()), "admissible": admissible, **counts,
            "reachable_share": counts["reachable"] / admissible if admissible else math.nan,
            "reachable_cells": len(cells),
            "reachable_area_m2": area,
            "median_winch_energy_J": float(energy.median()) if energy.notna().any() else math.nan,
        })
    return pd.DataFrame(out)


def summary_markdown(summary: pd.DataFrame) -> str:
    """The friction summary as a Markdown table, with a note on how the area is counted."""
    cols = [("mu", "μ", "{:g}"), ("targets", "targets", "{:d}"), ("admissible", "admissible", "{:d}"),
            ("reachable", "reachable", "{:d}"), ("unverified", "unverified", "{:d}"), ("failed", "failed", "{:d}"),
            ("error", "error", "{:d}"), ("excluded", "excluded", "{:d}"),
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
