"""The figure of a study (:mod:`clio_reach.sweeps.study`): the reachable wall area against the study
value, one point per value (per mu), with a reference (e.g. the single rope) as a dashed line.

The area is :func:`clio_reach.sweeps.study.wall_area_m2`: the (Y, Z) grid cells of the reachable
targets, as seen facing the wall.  Pure: takes the table of
:func:`clio_reach.sweeps.study.summarise_study` and returns a Figure (see :mod:`clio_reach.report.plot_style`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..errors import InputError
from .plot_style import COLUMN_WIDTH_IN, _figure, _styled

#: axis labels of the study columns clio-reach ships (others: the column name itself)
STUDY_LABELS = {"anchor_spacing_m": "anchor spacing (second anchor's Y) [m]", "ropes": "ropes [-]",
                "fr_max_N": "largest rope force Fr,max [N]", "fu_max_N": "largest push force Fu,max [N]",
                "mass_kg": "mass [kg]"}
AREA_LABEL = "reachable wall area [m²]"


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
                    reference_label: str = "reference") -> Figure:
    """Reachable wall area against the study value (a line of points per mu); ``reference``: a
    summary table with ``mu`` and ``reachable_wall_area_m2`` drawn as a dashed line per mu."""
    need = (column, "mu", "reachable_wall_area_m2")
    if not isinstance(table, pd.DataFrame) or any(c not in table.columns for c in need) or len(table) == 0:
        raise InputError("study", type(table).__name__, "the table of summarise_study() with " + ", ".join(need))
    fig = _figure(COLUMN_WIDTH_IN, 2.6)
    ax = fig.add_subplot(1, 1, 1)
    mus = sorted(set(table["mu"].astype(float)))
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    for i, mu in enumerate(mus):
        t = table[np.isclose(table["mu"].astype(float), mu)].sort_values(column)
        label = f"two ropes, μ = {mu:g}" if column == "anchor_spacing_m" else f"μ = {mu:g}"
        (line,) = ax.plot(t[column].to_numpy(float), t["reachable_wall_area_m2"].to_numpy(float), marker="o",
                          ms=4, lw=1.2, color=colours[i % len(colours)], label=label)
        line.set_gid(f"study_mu_{mu:g}")
        if reference is not None:
            r = reference[np.isclose(reference["mu"].astype(float), mu)]
            if len(r):
                ref = ax.axhline(float(r["reachable_wall_area_m2"].iloc[0]), ls="--", lw=1.0,
                                 color=colours[i % len(colours)], label=f"{reference_label}, μ = {mu:g}")
                ref.set_gid(f"reference_mu_{mu:g}")
    values = sorted(set(table[column].astype(float)))
    ax.set_xticks(values)
    ax.set_xticklabels([f"{v:g}" for v in values])
    ax.set_xlabel(study_label(column))
    ax.set_ylabel(AREA_LABEL)
    ax.set_ylim(bottom=0.0)
    ax.grid(True, lw=0.4, color="0.85")
    ax.legend(loc="best", fontsize=6, frameon=False)
    ax.set_title("Reachable wall area (reachable (Y, Z) grid cells × cell area)", fontsize=7)
    return fig


STUDY_TABLE_COLUMNS = ("mu", "targets", "admissible", "reachable", "reachable_share",
                       "reachable_wall_area_m2", "median_winch_energy_J", "median_solve_time_s")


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
