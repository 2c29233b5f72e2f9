"""Nightly reports compared: the per-target table of a report, its per-mu summary, and the
comparison of two reports (targets lost and gained, the median solve time of the targets solved
in both) with the regression rule of ``clio-reach nightly`` (:mod:`clio_reach.report.nightly`).

Pure functions on DataFrames and a :class:`Comparison` dataclass; only the table readers and
writers touch files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .. import status as _status
from ..errors import InputError
from ..sweeps import summary as _summary
from ..sweeps.frontier import grid_rows
from ..keys import KEY_DECIMALS

KEYS = ["mu", "x_m", "y_m", "z_m"]
TARGET_COLUMNS = [*KEYS, "status", "solve_time_s", "mirrored"]
STATUSES = _status.STATUSES

SUMMARY_COLUMNS = [*_summary.SUMMARY_COLUMNS, "solved_now", "wall_time_s"]
CHANGE_KINDS = ("lost", "gained", "new", "missing")


# --------------------------------------------------------------------------- per-target data


def target_table(df: pd.DataFrame) -> pd.DataFrame:
    """The compact per-target table of a sweep DataFrame (:func:`clio_reach.sweeps.store.load_results`):
    :data:`TARGET_COLUMNS`, keys rounded to 1e-6 (the store's key), sorted by key.  Only the grid's
    targets: the rows of the frontier's refinement (``sweep --refine``, ``refine_level`` >= 1) are
    bisection midpoints, not targets, and a night with another ``--refine`` (or none) must not
    list them as new, missing, lost or gained targets (:func:`refined_note`)."""
    missing = [c for c in (*KEYS, "status") if c not in df.columns]
    if missing:
        raise InputError("results", f"columns {sorted(df.columns)}", "sweep rows with "
                         + ", ".join((*KEYS, "status")), hint="missing " + ", ".join(missing))
    df = grid_rows(df)
    out = pd.DataFrame({k: np.round(df[k].astype(float).to_numpy(), KEY_DECIMALS) + 0.0 for k in KEYS})
    out["status"] = df["status"].astype(str).to_numpy()
    out["solve_time_s"] = (pd.to_numeric(df["solve_time_s"], errors="coerce").astype(float).to_numpy()
                           if "solve_time_s" in df.columns else np.nan)
    out["mirrored"] = (df["mirrored"].astype("boolean").fillna(False).astype(bool).to_numpy()
                       if "mirrored" in df.columns else False)
    bad = sorted(set(out["status"]) - set(STATUSES))
    if bad:
        raise InputError("status", bad[0], ", ".join(STATUSES))
    return out.sort_values(KEYS, kind="stable").reset_index(drop=True)


def write_targets(path, targets: pd.DataFrame) -> Path:
    path = Path(path)
    targets[TARGET_COLUMNS].to_csv(path, index=False, float_format="%.9g")
    return path


def read_targets(path) -> pd.DataFrame:
    """A ``targets.csv`` of a report, as :func:`target_table` returns it."""
    path = Path(path)
    try:
        df = pd.read_csv(path, dtype={"status": str})
    except (OSError, ValueError) as exc:
        raise InputError("previous report", str(path), "a targets.csv written by clio_reach.report.nightly",
                         hint=f"{type(exc).__name__}: {exc}") from None
    if "mirrored" in df.columns:
        df["mirrored"] = df["mirrored"].astype(str).str.lower().isin(("true", "1"))
    if "status" in df.columns:  # a report of the old vocabulary: only reachability is compared
        df["status"] = [_status.from_legacy(v) for v in df["status"].astype(str)]
    return target_table(df)


def _solved(t: pd.DataFrame) -> np.ndarray:
    """Rows that were solved by this sweep: not excluded, not a mirrored copy, with a time."""
    return ((t["status"] != "excluded") & ~t["mirrored"].astype(bool)
            & np.isfinite(t["solve_time_s"].astype(float))).to_numpy()


def _median(v) -> float:
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else math.nan


# --------------------------------------------------------------------------- summary

def summarise(df: pd.DataFrame, sweep_info: dict | None = None) -> pd.DataFrame:
    """The per-mu table of a sweep DataFrame (:data:`SUMMARY_COLUMNS`, ascending mu): the table
    of :func:`clio_reach.sweeps.summary.summarise` (the numbers of ``clio-reach summary`` and ``plot
    friction``), plus ``solved_now`` and ``wall_time_s`` from ``sweep_info["per_mu"]`` (keyed by
    ``f"{mu:g}"``; see :func:`run_study`), NaN when there was no sweep."""
    target_table(df)  # checks the columns and statuses
    out = _summary.summarise(df)
    per_mu = (sweep_info or {}).get("per_mu", {})
    runs = [per_mu.get(f"{float(mu):g}", {}) for mu in out["mu"]]
    out["solved_now"] = [float(r["solved_now"]) if "solved_now" in r else math.nan for r in runs]
    out["wall_time_s"] = [float(r["wall_time_s"]) if "wall_time_s" in r else math.nan for r in runs]
    return out[SUMMARY_COLUMNS]


def _fmt(v, fmt: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if fmt == "d":
        return str(int(v))
    out = format(float(v), fmt)
    if out.startswith("-") and float(out) == 0.0:  # no "-0.0"
        out = format(0.0, fmt)
    return out


def _md_table(header: list, rows: list) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _refined(summary: pd.DataFrame) -> int:
    """Rows of the frontier's refinement in a summary (0 for a summary without the column)."""
    return int(pd.to_numeric(summary["refined"], errors="coerce").fillna(0).sum()) if "refined" in summary else 0


def refined_note(summary: pd.DataFrame) -> str:
    """What the report makes of the frontier's refinement (``sweep --refine``): "" without
    refined rows."""
    n = _refined(summary)
    if not n:
        return ""
    return (f"Frontier refinement (sweep --refine): {n} refined row(s), bisection midpoints between a "
            "reachable grid target and an unreachable neighbour. They are not targets: the counts, "
            "shares, energies, solve times, targets.csv and the comparison with another report are "
            "the grid's targets (refine_level = 0) only; the reachable area of a box grid is that of the "
            "refined frontier (the polygon through its crossings of the grid lines, as `clio-reach "
            "summary`; on a surface grid, the grid's cells).")


def summary_markdown(summary: pd.DataFrame) -> str:
    """The per-mu summary as a Markdown table with a note on the definitions (and, with refined
    rows, a column of them and :func:`refined_note`)."""
    refined = _refined(summary) > 0
    cols = [("mu", "μ", "g"), ("targets", "targets", "d"), ("reachable", "reachable", "d"),
            *((st, st.replace("_", " "), "d") for st in STATUSES if st != "reachable"), ("reachable_share", "reachable share [%]", ".1f"),
            ("reachable_area_m2", "reachable area [m²]", ".3g"),
            *((("refined", "refined rows", "d"),) if refined else ()),
            ("median_winch_energy_J", "median winch energy [J]", ".4g"),
            ("median_solve_time_s", "median solve time [s]", ".3g"),
            ("solved_now", "solved tonight", "d"), ("wall_time_s", "wall time [s]", ".4g")]
    rows = []
    for _, r in summary.iterrows():
        cells = []
        for key, _, fmt in cols:
            v = r[key]
            if key == "reachable_share" and isinstance(v, float):
                v = 100.0 * v
            cells.append(_fmt(v, fmt))
        rows.append(cells)
    area = ("X–Y projection, within the refined frontier on a box grid (below)" if refined else
            "X–Y projection, the grid cells of the distinct (X, Y) with a reachable Z level")
    note = ("\nReachable share: reachable / admissible targets (all but the excluded ones). Reachable "
            f"area: {area}. "
            "Median winch energy over the reachable targets; median solve time over the solved "
            "targets (excluded targets and mirrored copies left out). Solved tonight and wall time: "
            "the sweep runs of the report's date (– when the report was made without a sweep).\n")
    if refined:
        note += "\n" + refined_note(summary) + "\n"
    return _md_table([h for _, h, _ in cols], rows) + note


# --------------------------------------------------------------------------- comparison

@dataclass
class Comparison:
    """What changed between two reports (see :func:`compare`)."""
    previous: str
    changes: pd.DataFrame                 # mu, x_m, y_m, z_m, mirrored, before, after, change
    per_mu: pd.DataFrame                  # one row per mu of either report
    common_solved: int = 0                # targets solved in both reports
    median_solve_time_before_s: float = math.nan
    median_solve_time_after_s: float = math.nan
    notes: list = field(default_factory=list)

    def count(self, kind: str) -> int:
        return int((self.changes["change"] == kind).sum())

    @property
    def lost(self) -> int:
        return self.count("lost")

    @property
    def gained(self) -> int:
        return self.count("gained")

    @property
    def solve_time_change_pct(self) -> float:
        b, a = self.median_solve_time_before_s, self.median_solve_time_after_s
        if not (math.isfinite(b) and math.isfinite(a)) or b <= 0:
            return math.nan
        return 100.0 * (a / b - 1.0)


def _pct(before: float, after: float) -> float:
    if not (math.isfinite(before) and math.isfinite(after)) or before <= 0:
        return math.nan
    return 100.0 * (after / before - 1.0)


def compare(previous: pd.DataFrame, current: pd.DataFrame, previous_label: str = "previous") -> Comparison:
    """Compare two per-target tables (:func:`target_table` / ``targets.csv``).

    A target (key rounded to 1e-6) is *lost* when it was reachable in ``previous`` and is
    stored with another status in ``current``, *gained* the other way round, *new* / *missing*
    when it is in one table only.  The solve times are compared over the targets solved in both
    (not excluded, not mirrored copies): their median before and now, per mu and overall."""
    prev, cur = target_table(previous), target_table(current)
    m = prev.merge(cur, on=KEYS, how="outer", suffixes=("_before", "_after"), indicator=True)
    before, after = m["status_before"], m["status_after"]
    change = np.full(len(m), "", dtype=object)
    both = (m["_merge"] == "both").to_numpy()
    change[both & (before == "reachable").to_numpy() & (after != "reachable").to_numpy()] = "lost"
    change[both & (before != "reachable").to_numpy() & (after == "reachable").to_numpy()] = "gained"
    change[(m["_merge"] == "right_only").to_numpy()] = "new"
    change[(m["_merge"] == "left_only").to_numpy()] = "missing"
    m["change"] = change
    m["mirrored"] = m["mirrored_after"].where(m["mirrored_after"].notna(), m["mirrored_before"]).astype(bool)
    changes = (m.loc[m["change"] != "", [*KEYS, "mirrored", "status_before", "status_after", "change"]]
               .rename(columns={"status_before": "before", "status_after": "after"})
               .reset_index(drop=True))

    # solve times over the targets solved in both
    solved_b = both & (m["status_before"] != "excluded").to_numpy() & ~m["mirrored_before"].fillna(False).astype(bool).to_numpy()
    solved_a = both & (m["status_after"] != "excluded").to_numpy() & ~m["mirrored_after"].fillna(False).astype(bool).to_numpy()
    tb, ta = m["solve_time_s_before"].to_numpy(float), m["solve_time_s_after"].to_numpy(float)
    common = solved_b & solved_a & np.isfinite(tb) & np.isfinite(ta)

    rows = []
    mu_col = m["mu"].to_numpy(float)
    for mu in sorted(set(mu_col.tolist())):
        sel = np.abs(mu_col - mu) <= 1e-9
        in_b = sel & (m["_merge"] != "right_only").to_numpy()
        in_a = sel & (m["_merge"] != "left_only").to_numpy()
        mb, ma = _median(tb[sel & common]), _median(ta[sel & common])
        rows.append({
            "mu": mu,
            "targets_before": int(in_b.sum()), "targets_after": int(in_a.sum()),
            "reachable_before": int((in_b & (before == "reachable").to_numpy()).sum()),
            "reachable_after": int((in_a & (after == "reachable").to_numpy()).sum()),
            **{k: int((sel & (change == k)).sum()) for k in CHANGE_KINDS},
            "median_solve_time_before_s": mb, "median_solve_time_after_s": ma,
            "solve_time_change_pct": _pct(mb, ma),
        })
    per_mu = pd.DataFrame(rows, columns=["mu", "targets_before", "targets_after", "reachable_before",
                                         "reachable_after", *CHANGE_KINDS, "median_solve_time_before_s",
                                         "median_solve_time_after_s", "solve_time_change_pct"])
    notes = []
    only_b = sorted(set(prev["mu"]) - set(cur["mu"]))
    only_a = sorted(set(cur["mu"]) - set(prev["mu"]))
    if only_b:
        notes.append("μ only in the previous report: " + ", ".join(f"{x:g}" for x in only_b))
    if only_a:
        notes.append("μ only in this report: " + ", ".join(f"{x:g}" for x in only_a))
    return Comparison(previous=previous_label, changes=changes, per_mu=per_mu,
                      common_solved=int(common.sum()),
                      median_solve_time_before_s=_median(tb[common]),
                      median_solve_time_after_s=_median(ta[common]), notes=notes)


MIN_TIMED_TARGETS = 30
"""Fewest targets solved in both reports for the solve-time verdict: the median of a handful of
0.1 s solves moves by tens of percent with the machine's load alone."""


def regressions(cmp: Comparison | None, max_lost: int = 0, max_slowdown_pct: float | None = None,
                min_timed_targets: int = MIN_TIMED_TARGETS) -> list:
    """The reasons to alert (empty: no regression): more than ``max_lost`` targets lost, or the
    median solve time of the targets solved in both reports up by more than
    ``max_slowdown_pct`` percent (None: not checked; nor with fewer than ``min_timed_targets``
    such targets, see :func:`timing_judged`)."""
    if cmp is None:
        return []
    out = []
    if cmp.lost > max_lost:
        per = ", ".join(f"μ = {r.mu:g}: {r.lost}" for r in cmp.per_mu.itertuples() if r.lost)
        out.append(f"{cmp.lost} target(s) lost since {cmp.previous} (more than --max-lost {max_lost}; {per})")
    pct = cmp.solve_time_change_pct
    if (max_slowdown_pct is not None and timing_judged(cmp, min_timed_targets)
            and math.isfinite(pct) and pct > max_slowdown_pct):
        out.append(f"median solve time up {pct:.1f} % since {cmp.previous} "
                   f"({cmp.median_solve_time_before_s:.4g} s -> {cmp.median_solve_time_after_s:.4g} s over "
                   f"{cmp.common_solved} targets solved in both; more than --max-slowdown-pct {max_slowdown_pct:g})")
    return out


def timing_judged(cmp: Comparison, min_timed_targets: int = MIN_TIMED_TARGETS) -> bool:
    """Whether enough targets were solved in both reports for their median solve time to mean
    something (at least ``min_timed_targets``)."""
    return cmp.common_solved >= min_timed_targets


# --------------------------------------------------------------------------- report folders


def _changes_markdown(cmp: Comparison, kind: str, max_listed: int) -> list:
    title = {"lost": "Targets that became unreachable", "gained": "Targets that became reachable",
             "new": "Targets new in this report", "missing": "Targets missing from this report"}[kind]
    ch = cmp.changes[cmp.changes["change"] == kind]
    lines = [f"### {title} ({len(ch)})", ""]
    if not len(ch):
        return lines + ["none", ""]
    for mu, g in ch.groupby("mu", sort=True):
        lines += [f"#### μ = {mu:g} ({len(g)})", ""]
        rows = [[f"{r.x_m:g}", f"{r.y_m:g}", f"{r.z_m:g}", str(r.before) if isinstance(r.before, str) else "–",
                 str(r.after) if isinstance(r.after, str) else "–", "yes" if r.mirrored else ""]
                for r in g.head(max_listed).itertuples()]
        lines.append(_md_table(["X [m]", "Y [m]", "Z [m]", "before", "now", "mirrored"], rows))
        if len(g) > max_listed:
            lines += [f"… and {len(g) - max_listed} more (all in changes.csv)", ""]
    return lines


def comparison_markdown(cmp: Comparison, max_listed: int = 100,
                        min_timed_targets: int = MIN_TIMED_TARGETS) -> str:
    rows = []
    for r in cmp.per_mu.itertuples():
        rows.append([f"{r.mu:g}", f"{r.reachable_before} → {r.reachable_after}", str(r.lost), str(r.gained),
                     f"{r.new} / {r.missing}",
                     f"{_fmt(r.median_solve_time_before_s, '.3g')} → {_fmt(r.median_solve_time_after_s, '.3g')}",
                     _fmt(r.solve_time_change_pct, '+.1f')])
    lines = [_md_table(["μ", "reachable before → now", "lost", "gained", "new / missing",
                        "median solve time [s] before → now", "change [%]"], rows)]
    lines.append(f"Median solve time over the {cmp.common_solved} targets solved in both reports: "
                 f"{_fmt(cmp.median_solve_time_before_s, '.4g')} s → {_fmt(cmp.median_solve_time_after_s, '.4g')} s "
                 f"({_fmt(cmp.solve_time_change_pct, '+.1f')} %)"
                 + ("." if timing_judged(cmp, min_timed_targets) else
                    f"; too few to judge a slowdown (at least {min_timed_targets} needed)."))
    lines += [f"- {n}" for n in cmp.notes]
    lines.append("")
    for kind in CHANGE_KINDS:
        if kind in ("lost", "gained") or cmp.count(kind):
            lines += _changes_markdown(cmp, kind, max_listed)
    return "\n".join(lines) + "\n"
