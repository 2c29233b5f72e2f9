"""The per-mu summary of a sweep: the one table behind ``clio-reach summary``, ``plot friction``
(and the CSV / Markdown beside it) and the nightly report, so their numbers agree.

Definitions (per mu):

* ``targets``: rows (excluded targets and mirrored copies included); ``admissible``: all but
  the excluded ones; one count per status of :data:`clio_reach.status.STATUSES`;
* ``reachable_share``: reachable / admissible, a fraction 0..1 (0.351, not 35.1: one unit in
  :func:`summarise`, ``clio-reach summary`` in every format and the study tables);
* ``reachable_cells``: distinct (X, Y) with a reachable Z level; ``reachable_area_m2``: the
  union of their grid cells in the X-Y projection (cell = the Voronoi cell of a grid line,
  :func:`grid_widths`: the grid spacing on a uniform grid, also on a grid grown by ``sweep
  --grow``, which adds lines at the same spacing; a dataset holding the rows of grids of
  different spacings, which the grid's absence from the result hash allows, gets the cells of
  the union of their lines, narrower than the coarse grid's where only it was tried); with
  refined rows (``sweep --refine K``) on a box grid, that area corrected by the refined frontier
  along the bisected edges (:func:`clio_reach.sweeps.frontier.refined_area`, which converges as K grows);
  on a wall grid (targets on a surface, or a box grid of one X line) the reachable (Y, Z) cells
  and their wall area as seen facing the wall, refined likewise
  (:func:`clio_reach.sweeps.grid_edges.wall_cells_area`);
* ``refined``: rows of the frontier's refinement (``refine_level`` >= 1); they are not
  ``targets`` and count in no other column but the area: the counts and shares are the grid's;
* ``reachable_volume_m3``: grid cell volume dX dY dZ summed over the reachable targets;
* ``median_winch_energy_J`` / ``total_winch_energy_J``: over the reachable targets;
* solve times over the *solved* targets -- not excluded, not mirrored copies (their row repeats
  the solve of the +Y target), with a finite time: ``solved``, ``median_solve_time_s``,
  ``mean_solve_time_s``, ``p90_solve_time_s``, ``max_solve_time_s``, ``total_solve_time_s``;
* ``grid_faces_cut``: the outer grid faces that reachable targets lie on and beyond which the
  grid could grow (:func:`clio_reach.sweeps.grid_edges.touched_faces`; not the wall side, not the
  mirror plane), e.g. ``x_max,z_min``: the region is cut off there, so its area and volume are
  lower bounds; ``none`` when it closes inside the grid.

Imports only numpy and pandas (no solver, no matplotlib).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd

from ..errors import InputError
from .frontier import cell_bounds, is_surface, map_grid, refined_area, split_refined
from .grid_edges import touched_faces, wall_cells_area
from ..keys import KEY_DECIMALS
from ..status import EXCLUDED, REACHABLE, STATUSES

#: columns of a dataset that :func:`summarise` reads (``load_results(path, columns=...)``)
NEEDED_COLUMNS = ("status", "winch_energy_J", "solve_time_s", "mirrored", "refine_level")
SUMMARY_COLUMNS = ["mu", "targets", "admissible", *STATUSES, "reachable_share", "reachable_cells",
                   "reachable_area_m2", "reachable_volume_m3", "median_winch_energy_J",
                   "total_winch_energy_J", "solved", "median_solve_time_s", "mean_solve_time_s",
                   "p90_solve_time_s", "max_solve_time_s", "total_solve_time_s", "grid_faces_cut", "refined"]
#: text columns of the summary (neither rounded nor counts)
TEXT_COLUMNS = ("grid_faces_cut",)
#: significant digits of the rounded table (counts stay integers)
DIGITS = {"mu": 6, "reachable_share": 3, "reachable_area_m2": 4, "reachable_volume_m3": 4,
          "median_winch_energy_J": 4, "total_winch_energy_J": 5, "median_solve_time_s": 3,
          "mean_solve_time_s": 3, "p90_solve_time_s": 3, "max_solve_time_s": 3,
          "total_solve_time_s": 4}
FORMATS = ("table", "csv", "json", "markdown")
#: the rows of the ``table`` format, in this order (every column is in ``--format json``, ``csv``)
TABLE_ROWS = ("mu", "targets", "admissible", *STATUSES, "reachable_share", "reachable_cells", "reachable_area_m2",
              "reachable_volume_m3", "median_winch_energy_J", "median_solve_time_s", "total_solve_time_s",
              "grid_faces_cut", "refined")
#: the width [characters] the ``table`` format fits in
TABLE_WIDTH = 100


def cell_edges(values) -> dict:
    """(low, high) edges [m] of each grid line's Voronoi cell, keyed by the rounded coordinate
    (half-way to the neighbours, the full spacing beyond the ends); a single line has no cell
    (NaN edges)."""
    v = np.unique(np.round(np.asarray(values, float), KEY_DECIMALS))
    lo, hi = cell_bounds(v)
    return {float(a): (float(b), float(c)) for a, b, c in zip(v, lo, hi)}


def grid_widths(values) -> dict:
    """Cell width [m] of each grid line: half the distance between its neighbours, the full
    spacing at the ends (NaN for a single line); keyed by the rounded coordinate."""
    return {a: hi - lo for a, (lo, hi) in cell_edges(values).items()}


def _check(df: pd.DataFrame) -> None:
    need = ("mu", "x_m", "y_m", "z_m", "status")
    if not isinstance(df, pd.DataFrame):
        raise InputError("results", type(df).__name__, "a pandas DataFrame of sweep rows")
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise InputError("results", f"columns {sorted(df.columns)}", "sweep rows with the columns "
                         + ", ".join(need), hint="missing " + ", ".join(missing))
    bad = sorted(str(v) for v in set(pd.unique(df["status"])) - set(STATUSES))
    if bad:
        raise InputError("status", bad[0], ", ".join(STATUSES))


def _column(df, name) -> np.ndarray:
    if name not in df.columns:
        return np.full(len(df), np.nan)
    return pd.to_numeric(df[name], errors="coerce").to_numpy(float)


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """The per-mu table of sweep rows (:data:`SUMMARY_COLUMNS`, ascending mu, unrounded; see the
    module docstring).  ``df``: rows of :func:`clio_reach.sweeps.store.load_results` (the key columns and
    :data:`NEEDED_COLUMNS` suffice)."""
    _check(df)
    if len(df) == 0:
        return pd.DataFrame({c: pd.Series(dtype="float64") for c in SUMMARY_COLUMNS})
    df, refined = split_refined(df)
    refined_mu = np.round(refined["mu"].astype(float).to_numpy(), KEY_DECIMALS) + 0.0
    keys = {k: np.round(df[k].astype(float).to_numpy(), KEY_DECIMALS) + 0.0 for k in ("mu", "x_m", "y_m", "z_m")}
    wx, wy, wz = (grid_widths(keys[k]) for k in ("x_m", "y_m", "z_m"))
    status = df["status"].to_numpy(dtype=object)
    energy = _column(df, "winch_energy_J")
    times = _column(df, "solve_time_s")
    mirrored = (df["mirrored"].astype("boolean").fillna(False).to_numpy(bool)
                if "mirrored" in df.columns else np.zeros(len(df), bool))
    # the grid faces (clio_reach.sweeps.grid_edges) the reachable region runs into, where the grid could
    # grow: its area and volume are then lower bounds ("none": the region closes inside the grid)
    cut = {round(float(m), KEY_DECIMALS): ",".join(f.name for f in faces if f.extendable) or "none"
           for m, faces in touched_faces(df).items()}
    rows = []
    for mu in sorted(set(keys["mu"].tolist())):
        sel = keys["mu"] == mu
        st = status[sel]
        counts = {s: int((st == s).sum()) for s in STATUSES}
        reach = sel & (status == REACHABLE)
        xs, ys, zs = keys["x_m"][reach], keys["y_m"][reach], keys["z_m"][reach]
        ref = refined[refined_mu == mu]
        if is_surface(df[sel]):  # a wall grid: its (Y, Z) cells and wall area (grid_edges)
            n_cells, area = wall_cells_area(df[sel], ref)
        else:
            cells = set(zip(xs.tolist(), ys.tolist()))
            n_cells, area = len(cells), float(sum(wx[x] * wy[y] for x, y in cells))
            if len(ref):
                area = refined_area(map_grid(df[sel], surface=False), ref)
        volume = float(sum(wx[x] * wy[y] * wz[z] for x, y, z in zip(xs.tolist(), ys.tolist(), zs.tolist())))
        e = energy[reach]
        e = e[np.isfinite(e)]
        t = times[sel & (status != EXCLUDED) & ~mirrored]
        t = t[np.isfinite(t)]
        admissible = int(sel.sum()) - counts[EXCLUDED]
        rows.append({
            "mu": float(mu), "targets": int(sel.sum()), "admissible": admissible, **counts,
            "reachable_share": counts[REACHABLE] / admissible if admissible else math.nan,
            "reachable_cells": n_cells, "reachable_area_m2": area, "reachable_volume_m3": volume,
            "median_winch_energy_J": float(np.median(e)) if e.size else math.nan,
            "total_winch_energy_J": float(e.sum()),
            "solved": int(t.size),
            "median_solve_time_s": float(np.median(t)) if t.size else math.nan,
            "mean_solve_time_s": float(t.mean()) if t.size else math.nan,
            "p90_solve_time_s": float(np.percentile(t, 90)) if t.size else math.nan,
            "max_solve_time_s": float(t.max()) if t.size else math.nan,
            "total_solve_time_s": float(t.sum()),
            "grid_faces_cut": cut.get(round(float(mu), KEY_DECIMALS), "none"),
            "refined": int(len(ref)),
        })
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


def _sig(v: float, digits: int) -> float:
    if not math.isfinite(v) or v == 0:
        return v
    return float(f"{v:.{digits}g}")


def rounded(summary: pd.DataFrame) -> pd.DataFrame:
    """The summary for people: floats rounded to :data:`DIGITS` significant digits, counts as
    integers (the share stays a fraction 0..1, as :func:`summarise` gives it)."""
    out = summary.copy()
    for col, digits in DIGITS.items():
        if col in out.columns:
            out[col] = [_sig(float(v), digits) for v in out[col]]
    for col in out.columns:
        if col not in DIGITS and col in SUMMARY_COLUMNS and col not in TEXT_COLUMNS and len(out):
            out[col] = out[col].astype("int64")
    return out


def _cell(v) -> str:
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(v):
            return "–"
        return f"{float(v):g}" if abs(v) < 1e15 else f"{float(v):.6g}"
    return str(v)


def format_summary(summary: pd.DataFrame, fmt: str = "table", provenance: dict | None = None,
                   width: int = TABLE_WIDTH) -> str:
    """The rounded summary as ``table`` (aligned text, one line per quantity and a column per
    mu, at most ``width`` characters wide: :func:`_table_lines`), ``csv``, ``json`` (an object with
    ``summary``: one record per mu, and ``provenance``) or ``markdown``.  ``provenance``: shown
    under the table (a ``# ``-commented header in CSV)."""
    if fmt not in FORMATS:
        raise InputError("--format", fmt, ", ".join(FORMATS))
    r = rounded(summary)
    prov = provenance or {}
    if fmt == "json":
        recs = [{k: (None if isinstance(v, float) and not math.isfinite(v) else
                     (int(v) if isinstance(v, (np.integer,)) else v)) for k, v in rec.items()}
                for rec in r.to_dict(orient="records")]
        return json.dumps({"summary": recs, "provenance": prov}, indent=1, default=str) + "\n"
    if fmt == "csv":
        head = "".join(f"# {k}: {v}\n" for k, v in _flat(prov))
        return head + r.to_csv(index=False)
    cells = [[_cell(v) for v in row] for row in r.itertuples(index=False)]
    header = list(r.columns)
    if fmt == "markdown":
        lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" for _ in header) + "|"]
        lines += ["| " + " | ".join(c) + " |" for c in cells]
        if prov:
            lines += ["", *(f"- {k}: {v}" for k, v in _flat(prov))]
        return "\n".join(lines) + "\n"
    lines = _table_lines(r, width)
    if prov:
        import textwrap

        lines += [""] + [ln for k, v in _flat(prov) for ln in textwrap.wrap(f"{k}: {v}", width, subsequent_indent="  ")]
    return "\n".join(lines) + "\n"


def _table_lines(r: pd.DataFrame, width: int = TABLE_WIDTH) -> list[str]:
    """The rounded summary turned on its side, one line per quantity (:data:`TABLE_ROWS`, after
    any column that is not a summary column, e.g. a study's value) and one column per mu,
    in blocks of columns that fit ``width`` characters."""
    names = [c for c in r.columns if c not in SUMMARY_COLUMNS] + [c for c in TABLE_ROWS if c in r.columns]
    if "refined" in names and not (r["refined"].astype(float) > 0).any():
        names.remove("refined")
    cols = [[_cell(v) for v in r[n]] for n in names]
    w0 = max(len(n) for n in names)
    per = [max(len(c[j]) for c in cols) for j in range(len(r))]
    lines, j = [], 0
    while j < len(r) or not lines:
        used, k = w0, j
        while k < len(r) and (k == j or used + 2 + per[k] <= width):
            used += 2 + per[k]
            k += 1
        if lines:
            lines.append("")
        lines += [n.ljust(w0) + "".join("  " + c[i].rjust(per[i]) for i in range(j, k)) for n, c in zip(names, cols)]
        j = k
        if k == len(r):
            break
    return lines


def _flat(d: dict, prefix: str = ""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flat(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v
