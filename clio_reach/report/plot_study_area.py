"""The figure of a study (:mod:`clio_reach.sweeps.study`): a quantity of each value's dataset
(:data:`QUANTITIES`: the reachable count, the top-view area, the wall area, the volume or the median
winch energy) against the study value, one point per value (per mu), with a reference (e.g. the
single rope) as a dashed line.

The wall area is :func:`clio_reach.sweeps.study.wall_area_m2`: the (Y, Z) grid cells of the
reachable targets, as seen facing the wall; the others are :func:`clio_reach.sweeps.summary.summarise`'s.
:func:`default_quantity` picks the one that fits the grid's kind.  Pure: takes the table of
:func:`clio_reach.sweeps.study.summarise_study` and returns a Figure (see :mod:`clio_reach.report.plot_style`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..errors import InputError
from ..keys import KEY_DECIMALS
from .plot_style import COLUMN_WIDTH_IN, _figure, _styled

#: axis labels of the study columns clio-reach ships (others: the column name itself)
STUDY_LABELS = {"anchor_spacing_m": "anchor spacing (second anchor's Y) [m]", "ropes": "ropes [-]",
                "fr_max_N": "largest rope force Fr,max [N]", "fu_max_N": "largest push force Fu,max [N]",
                "mass_kg": "mass [kg]"}
AREA_LABEL = "reachable wall area [m²]"

#: ``plot study --quantity``: name -> (the summary column, the axis label, the title)
QUANTITIES = {
    "reachable": ("reachable", "reachable targets [-]", "Reachable targets"),
    "area": ("reachable_area_m2", "reachable top-view area [m²]",
             "Reachable top-view area (reachable (X, Y) grid cells × cell area)"),
    "wall-area": ("reachable_wall_area_m2", AREA_LABEL,
                  "Reachable wall area (reachable (Y, Z) grid cells × cell area)"),
    "volume": ("reachable_volume_m3", "reachable volume [m³]", "Reachable volume (reachable grid cells × cell volume)"),
    "energy": ("median_winch_energy_J", "median winch energy [J]", "Median winch energy of the reachable targets"),
}


def default_quantity(df: pd.DataFrame, column: str) -> str:
    """The quantity that fits a study's grid (its rows ``df``, the study value in ``column``):
    ``wall-area`` for targets on a wall (a surface grid, or a box grid of one X value:
    :func:`clio_reach.sweeps.frontier.is_surface`), ``area`` for one height (one Z value), else
    ``volume``."""
    from ..sweeps.frontier import is_surface

    if not len(df):
        return "wall-area"
    one = df[(df[column] == df[column].iloc[0]) & np.isclose(df["mu"].astype(float), float(df["mu"].iloc[0]))]
    one = one[~one["mirrored"].fillna(False).astype(bool)] if "mirrored" in one.columns else one
    if is_surface(one):
        return "wall-area"
    return "area" if one["z_m"].round(KEY_DECIMALS).nunique() <= 1 else "volume"


def study_label(column: str) -> str:
    """The axis label of a study column, with its unit (from the column name's suffix)."""
    if column in STUDY_LABELS:
        return STUDY_LABELS[column]
    for suffix, unit in (("_m", "m"), ("_N", "N"), ("_kg", "kg"), ("_s", "s")):
        if column.endswith(suffix):
            return f"{column[: -len(suffix)]} [{unit}]"
    return f"{column} [-]"


@_styled
def plot_study_area(table: pd.DataFrame, column: str, reference: pd.DataFrame | None = None,
                    reference_label: str = "reference", quantity: str = "wall-area") -> Figure:
    """A quantity (:data:`QUANTITIES`) against the study value (a line of points per mu);
    ``reference``: a summary table with ``mu`` and the quantity's column, drawn as a dashed line
    per mu."""
    if quantity not in QUANTITIES:
        raise InputError("--quantity", quantity, " or ".join(QUANTITIES))
    q_col, q_label, q_title = QUANTITIES[quantity]
    need = (column, "mu", q_col)
    if not isinstance(table, pd.DataFrame) or any(c not in table.columns for c in need) or len(table) == 0:
        raise InputError("study", type(table).__name__, "the table of summarise_study() with " + ", ".join(need))
    fig = _figure(COLUMN_WIDTH_IN, 2.6)
    ax = fig.add_subplot(1, 1, 1)
    mus = sorted(set(table["mu"].astype(float)))
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    for i, mu in enumerate(mus):
        t = table[np.isclose(table["mu"].astype(float), mu)].sort_values(column)
        label = f"two ropes, μ = {mu:g}" if column == "anchor_spacing_m" else f"μ = {mu:g}"
        (line,) = ax.plot(t[column].to_numpy(float), t[q_col].to_numpy(float), marker="o",
                          ms=4, lw=1.2, color=colours[i % len(colours)], label=label)
        line.set_gid(f"study_mu_{mu:g}")
        if reference is not None:
            r = reference[np.isclose(reference["mu"].astype(float), mu)]
            if len(r) and q_col in r.columns:
                ref = ax.axhline(float(r[q_col].iloc[0]), ls="--", lw=1.0,
                                 color=colours[i % len(colours)], label=f"{reference_label}, μ = {mu:g}")
                ref.set_gid(f"reference_mu_{mu:g}")
    values = sorted(set(table[column].astype(float)))
    ax.set_xticks(values)
    ax.set_xticklabels([f"{v:g}" for v in values])
    ax.set_xlabel(study_label(column))
    ax.set_ylabel(q_label)
    ax.set_ylim(bottom=0.0)
    ax.grid(True, lw=0.4, color="0.85")
    ax.legend(loc="best", fontsize=6, frameon=False)
    ax.set_title(q_title, fontsize=7)
    return fig


STUDY_TABLE_COLUMNS = ("mu", "targets", "admissible", "reachable", "reachable_share", "reachable_area_m2",
                       "reachable_wall_area_m2", "reachable_volume_m3", "median_winch_energy_J",
                       "median_solve_time_s")


def study_table(table: pd.DataFrame, column: str, reference: pd.DataFrame | None = None,
                reference_label: str = "reference") -> pd.DataFrame:
    """The figure's numbers: one row per (value, mu), the reference rows first (value NaN, a
    ``case`` column naming them)."""
    cols = [column] + [c for c in STUDY_TABLE_COLUMNS if c in table.columns]
    out = table[cols].copy()
    out.insert(0, "case", f"{column} = " + out[column].map(lambda v: f"{v:g}"))
    if reference is not None:
        ref = reference[[c for c in cols if c in reference.columns]].copy()
        ref.insert(0, "case", reference_label)
        ref[column] = np.nan
        out = pd.concat([ref[out.columns], out], ignore_index=True)
    return out


def table_markdown(t: pd.DataFrame) -> str:
    def cell(v):
        if isinstance(v, (float, np.floating)):
            return "–" if not np.isfinite(v) else f"{float(v):.4g}"
        return str(v)

    lines = ["| " + " | ".join(t.columns) + " |", "|" + "|".join("---:" for _ in t.columns) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in t.itertuples(index=False)]
    return "\n".join(lines) + "\n"
