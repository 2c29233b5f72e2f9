"""The nightly friction study: run the sweep, write a dated report, compare it with the last one.

``python -m clio_reach.report.nightly --config configs/friction-study.toml --results results/friction-study
--reports results/nightly`` (what ``make nightly`` runs):

1. **Sweep** (only with ``--config``).  ``--sweep daily`` (default) starts the dataset over once
   per report date and resumes it on any later run of the same date: a nightly that resumed a
   finished dataset would solve nothing and could never see a regression, while a run killed
   in the night still continues where it stopped when restarted.  ``resume`` never starts
   over (a dataset of another config or package version is an error then), ``fresh`` always
   does.  The runs of a date are recorded in ``<report>/sweep.json`` (mode, targets solved,
   wall time per mu, summed over the runs of the date).
2. **Report** ``<reports>/YYYY-MM-DD/``:

   ``summary.csv``, ``summary.md``
       per mu: targets, status counts, reachable share (of the admissible targets), reachable
       area [m²] (X-Y projection, as in ``clio-reach plot friction``), median winch energy of
       the reachable targets, median solve time of the solved targets (mirrored copies and
       excluded targets left out), total solve time, targets solved by tonight's sweep and
       its wall time;
   ``targets.csv``
       one row per (mu, target): ``mu, x_m, y_m, z_m, status, solve_time_s, mirrored`` -- what
       the next report compares against;
   ``friction.png``, ``map.png``
       the friction plot and the top-view maps of every mu (small multiples);
   ``changes.csv``
       every target whose reachability changed since the previous report (``lost``: reachable
       then, not now; ``gained``; ``new`` / ``missing``: in one report only);
   ``report.md``, ``report.json``
       all of it for a reader and for a machine: metadata, summary, the comparison (per mu:
       reachable before and now, lost and gained targets listed, median solve time before and
       now over the targets solved in both reports), thresholds and the verdict.
3. **Verdict**.  The previous report is the latest ``YYYY-MM-DD`` folder before the report's
   date that holds a ``targets.csv``.  Exit code 1 when more than ``--max-lost`` targets were
   lost or the median solve time of the targets solved in both reports went up by more than
   ``--max-slowdown-pct`` percent (judged only over at least ``--min-timed-targets`` such
   targets: the median of a few short solves is noise); 0 otherwise (also when there is no
   previous report); 2 on bad input (one line, as every clio-reach command).

The functions are pure where they can be: :func:`target_table`, :func:`summarise`,
:func:`compare` and :func:`regressions` take and return DataFrames / dataclasses;
:func:`write_report` writes a folder; :func:`run_nightly` does everything.
Add the command to the main CLI with ``main.add_command(nightly)`` (``clio-reach nightly``).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import click
import numpy as np
import pandas as pd

from .. import status as _status
from ..sweeps import summary as _summary
from ..errors import InputError

KEYS = ["mu", "x_m", "y_m", "z_m"]
TARGET_COLUMNS = [*KEYS, "status", "solve_time_s", "mirrored"]
STATUSES = _status.STATUSES
KEY_DECIMALS = 6
DATE_RE = re.compile(r"^\d{4}-\d{2}-\d{2}$")
SWEEP_MODES = ("daily", "resume", "fresh")

SUMMARY_COLUMNS = [*_summary.SUMMARY_COLUMNS, "solved_now", "wall_time_s"]
CHANGE_KINDS = ("lost", "gained", "new", "missing")
FIGURE_FILES = ("friction.png", "map.png")


# --------------------------------------------------------------------------- per-target data

def target_table(df: pd.DataFrame) -> pd.DataFrame:
    """The compact per-target table of a sweep DataFrame (:func:`clio_reach.sweeps.store.load_results`):
    :data:`TARGET_COLUMNS`, keys rounded to 1e-6 (the store's key), sorted by key."""
    missing = [c for c in (*KEYS, "status") if c not in df.columns]
    if missing:
        raise InputError("results", f"columns {sorted(df.columns)}", "sweep rows with "
                         + ", ".join((*KEYS, "status")), hint="missing " + ", ".join(missing))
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


def summary_markdown(summary: pd.DataFrame) -> str:
    """The per-mu summary as a Markdown table with a note on the definitions."""
    cols = [("mu", "μ", "g"), ("targets", "targets", "d"), ("reachable", "reachable", "d"),
            *((st, st.replace("_", " "), "d") for st in STATUSES if st != "reachable"), ("reachable_share", "reachable share [%]", ".1f"),
            ("reachable_area_m2", "reachable area [m²]", ".3g"),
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
    note = ("\nReachable share: reachable / admissible targets (all but the excluded ones). Reachable "
            "area: X–Y projection, the grid cells of the distinct (X, Y) with a reachable Z level. "
            "Median winch energy over the reachable targets; median solve time over the solved "
            "targets (excluded targets and mirrored copies left out). Solved tonight and wall time: "
            "the sweep runs of the report's date (– when the report was made without a sweep).\n")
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

def check_date(date: str) -> str:
    if not isinstance(date, str) or not DATE_RE.match(date):
        raise InputError("--date", date, "a date YYYY-MM-DD")
    try:
        _dt.date.fromisoformat(date)
    except ValueError:
        raise InputError("--date", date, "a valid calendar date YYYY-MM-DD") from None
    return date


def find_previous(reports, date: str) -> Path | None:
    """The latest report folder ``YYYY-MM-DD`` before ``date`` in ``reports`` that holds a
    ``targets.csv``, or None."""
    reports = Path(reports)
    if not reports.is_dir():
        return None
    found = []
    for e in os.scandir(reports):
        if e.is_dir() and DATE_RE.match(e.name) and e.name < date and (Path(e.path) / "targets.csv").is_file():
            try:
                _dt.date.fromisoformat(e.name)
            except ValueError:
                continue
            found.append(e.name)
    return reports / max(found) if found else None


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


def _json_safe(v):
    if isinstance(v, dict):
        return {str(k): _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, (np.bool_,)):
        return bool(v)
    return v


def _records(df: pd.DataFrame) -> list:
    return [_json_safe(r) for r in df.to_dict(orient="records")]


def write_figures(folder, df: pd.DataFrame, scene=None) -> list:
    """``friction.png`` (share, area, median energy against mu) and ``map.png`` (top view of
    every mu, small multiples) of a sweep DataFrame into ``folder``; returns the paths."""
    from . import plots

    folder = Path(folder)
    return [plots.save_figure(plots.plot_friction(plots.friction_summary(df)), folder / FIGURE_FILES[0]),
            plots.save_figure(plots.plot_map(df, scene=scene), folder / FIGURE_FILES[1])]


def write_report(folder, summary: pd.DataFrame, targets: pd.DataFrame, comparison: Comparison | None,
                 problems: list, meta: dict, thresholds: dict, figures=(), max_listed: int = 100) -> list:
    """Write the report files (summary.csv/.md, targets.csv, changes.csv, report.md/.json) into
    ``folder``; ``figures`` are file names in the folder to show in report.md.  Returns the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    summary.to_csv(folder / "summary.csv", index=False, float_format="%.6g")
    (folder / "summary.md").write_text(summary_markdown(summary), encoding="utf-8")
    written += [folder / "summary.csv", folder / "summary.md", write_targets(folder / "targets.csv", targets)]
    changes = comparison.changes if comparison is not None else pd.DataFrame(
        columns=[*KEYS, "mirrored", "before", "after", "change"])
    changes.to_csv(folder / "changes.csv", index=False, float_format="%.9g")
    written.append(folder / "changes.csv")

    date = meta.get("date", folder.name)
    verdict = "REGRESSION" if problems else "OK"
    md = [f"# Nightly friction study: {date}", ""]
    md.append(f"**{verdict}**" + (": " + "; ".join(problems) if problems else
                                  (f": nothing beyond the thresholds since {comparison.previous}" if comparison
                                   else ": no previous report to compare with")))
    md.append("")
    md.append(f"- dataset `{meta.get('dataset')}`: config `{meta.get('config_name')}` (hash {meta.get('config_hash')}), "
              f"written by clio-reach {meta.get('dataset_version')}; report by clio-reach {meta.get('clio_reach_version')}")
    sw = meta.get("sweep")
    if sw:
        md.append(f"- sweep of `{sw.get('config')}` with {sw.get('jobs')} job(s): {len(sw.get('runs', []))} run(s) on "
                  f"this date, first {sw['runs'][0]['mode'] if sw.get('runs') else '?'}; "
                  f"{sw.get('solved_now', 0)} target(s) solved, wall time {sw.get('wall_time_s', 0.0):.1f} s")
    else:
        md.append("- no sweep run by this report (the dataset as stored)")
    if meta.get("skipped_files"):
        md.append(f"- {len(meta['skipped_files'])} file(s) of the dataset skipped while reading: "
                  + "; ".join(f"{p}: {why}" for p, why in meta["skipped_files"][:5]))
    md.append(f"- thresholds: more than {thresholds.get('max_lost')} target(s) lost, median solve time up more "
              f"than {_fmt(thresholds.get('max_slowdown_pct'), 'g')} % (judged over at least "
              f"{thresholds.get('min_timed_targets', MIN_TIMED_TARGETS)} targets solved in both reports)")
    md += ["", "## Per-μ summary", "", summary_markdown(summary)]
    for f in figures:
        md += [f"![{Path(f).stem}]({Path(f).name})", ""]
    if comparison is not None:
        md += [f"## Changes since {comparison.previous}", ""]
        if meta.get("previous_config_hash") and meta.get("previous_config_hash") != meta.get("config_hash"):
            md += [f"The dataset's config or package version changed since then (hash "
                   f"{meta['previous_config_hash']} → {meta.get('config_hash')}): some changes may be intended.", ""]
        md.append(comparison_markdown(comparison, max_listed,
                                      thresholds.get("min_timed_targets", MIN_TIMED_TARGETS)))
    else:
        md += ["## Changes", "", "No previous report in the reports folder: nothing to compare.", ""]
    (folder / "report.md").write_text("\n".join(md), encoding="utf-8")
    written.append(folder / "report.md")

    rep = {"date": date, "ok": not problems, "regressions": problems, "thresholds": thresholds,
           "meta": meta, "summary": _records(summary), "figures": [Path(f).name for f in figures]}
    if comparison is not None:
        rep["comparison"] = {
            "previous": comparison.previous, "lost": comparison.lost, "gained": comparison.gained,
            "new": comparison.count("new"), "missing": comparison.count("missing"),
            "common_solved": comparison.common_solved,
            "median_solve_time_before_s": comparison.median_solve_time_before_s,
            "median_solve_time_after_s": comparison.median_solve_time_after_s,
            "solve_time_change_pct": comparison.solve_time_change_pct,
            "notes": comparison.notes, "per_mu": _records(comparison.per_mu),
        }
    (folder / "report.json").write_text(json.dumps(_json_safe(rep), indent=1), encoding="utf-8")
    written.append(folder / "report.json")
    return written


# --------------------------------------------------------------------------- the sweep

def sweep_flag(config_path, out) -> str:
    """``--fresh`` when the dataset folder ``out`` holds results of another config hash (another
    config or package version: ``clio-reach sweep --resume`` would refuse it), else
    ``--resume`` (also for a missing or empty folder); a study folder (:mod:`clio_reach.sweeps.study`):
    ``--fresh`` when any value's dataset is another config's.  Used by the Makefile."""
    from ..config import load_config

    out = Path(out)
    try:
        cfg = load_config(config_path)
    except InputError:
        return "--resume"
    if cfg.study is not None:  # a study folder: --fresh when any value's dataset is another config's
        from ..sweeps.study import variant_configs

        flags = {_dataset_flag(out / cfg.study.folder(v), vcfg) for v, vcfg in variant_configs(cfg)}
        return "--fresh" if "--fresh" in flags else "--resume"
    return _dataset_flag(out, cfg)


def _dataset_flag(out: Path, cfg) -> str:
    from ..sweeps.store import METADATA_FILE, dataset_metadata, resolve_config_hash

    if not (out / METADATA_FILE).is_file() and not any(out.glob("mu[=_]*/part-*.parquet")):
        return "--resume"
    try:
        meta = dataset_metadata(out)
    except InputError:  # the sweep itself reports a bad dataset
        return "--resume"
    # a dataset stored before the grid left the hash keeps its (legacy) hash and resumes
    return "--resume" if meta.get("config_hash") == resolve_config_hash(out, cfg) else "--fresh"


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def run_study(config_path, results, report_dir, jobs: int = 0, mode: str = "daily", progress: bool = False,
              echo=print) -> dict:
    """Run (or resume) the sweep of ``config_path`` into ``results`` and record it in
    ``<report_dir>/sweep.json`` (see the module docstring for ``mode``).  Returns the record:
    config, config_hash, dataset, jobs, runs (one per call: mode, started, finished,
    wall_time_s, per_mu), and per_mu / solved_now / wall_time_s summed over the runs."""
    from ..config import load_config
    from ..sweeps.runner import format_report, run_sweep

    if mode not in SWEEP_MODES:
        raise InputError("--sweep", mode, ", ".join(SWEEP_MODES))
    cfg = load_config(config_path) if isinstance(config_path, (str, Path)) else config_path  # or a Config
    if cfg.sweep.grid is None:
        raise InputError("sweep.grid", "(missing)", "a [sweep.grid] table with x_m, y_m, z_m")
    report_dir = Path(report_dir)
    report_dir.mkdir(parents=True, exist_ok=True)
    rec_path = report_dir / "sweep.json"
    rec = None
    if rec_path.is_file():
        try:
            rec = json.loads(rec_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            rec = None
    from ..sweeps.store import resolve_config_hash

    same = (isinstance(rec, dict)
            and rec.get("config_hash") in (cfg.result_hash(), resolve_config_hash(results, cfg))
            and Path(rec.get("dataset", "")).resolve() == Path(results).resolve())
    if mode == "daily":
        fresh = not same
    else:
        fresh = mode == "fresh"
    if not same or fresh:
        rec = {"config": str(config_path) if isinstance(config_path, (str, Path)) else cfg.name,
               "config_hash": cfg.result_hash(), "dataset": str(results), "runs": []}
    run = {"mode": "fresh" if fresh else "resume", "started": _now(), "finished": None, "per_mu": {}}
    rec["jobs"] = jobs
    rec["runs"].append(run)
    rec_path.write_text(json.dumps(rec, indent=1), encoding="utf-8")  # a killed run is on record
    t0 = time.perf_counter()
    report = run_sweep(cfg, results, jobs=jobs, fresh=fresh, progress=progress)
    run["wall_time_s"] = time.perf_counter() - t0
    run["finished"] = _now()
    run["per_mu"] = {f"{r.mu:g}": {"solved_now": r.solved_now, "wall_time_s": r.wall_time_s} for r in report.per_mu}
    total: dict = {}
    for r in rec["runs"]:
        for k, v in (r.get("per_mu") or {}).items():
            t = total.setdefault(k, {"solved_now": 0, "wall_time_s": 0.0})
            t["solved_now"] += v["solved_now"]
            t["wall_time_s"] += v["wall_time_s"]
    rec["per_mu"] = total
    rec["solved_now"] = sum(v["solved_now"] for v in total.values())
    rec["wall_time_s"] = sum(r.get("wall_time_s") or 0.0 for r in rec["runs"])
    rec_path.write_text(json.dumps(rec, indent=1), encoding="utf-8")
    echo(format_report(report))
    return rec


# --------------------------------------------------------------------------- everything

@dataclass
class NightlyResult:
    folder: Path
    summary: pd.DataFrame
    comparison: Comparison | None
    problems: list
    written: list

    @property
    def exit_code(self) -> int:
        return 1 if self.problems else 0


def run_nightly(results, reports, date: str | None = None, config=None, jobs: int = 0, sweep: str = "daily",
                max_lost: int = 0, max_slowdown_pct: float | None = 25.0,
                min_timed_targets: int = MIN_TIMED_TARGETS, figures: bool = True, stamp=None,
                max_listed: int = 100, progress: bool = False, echo=print) -> NightlyResult:
    """Sweep (with ``config``), summarise ``results``, write ``<reports>/<date>/`` and compare it
    with the previous report.  ``stamp``: a file touched once the sweep has finished (the
    Makefile's ``.done`` file of the dataset)."""
    from .. import __version__
    from ..cli.plot import dataset_scene
    from ..sweeps.store import dataset_metadata, load_results

    date = check_date(date or _dt.date.today().isoformat())
    if not isinstance(max_lost, int) or max_lost < 0:
        raise InputError("--max-lost", max_lost, "an integer >= 0")
    if max_slowdown_pct is not None and not (math.isfinite(max_slowdown_pct) and max_slowdown_pct >= 0):
        raise InputError("--max-slowdown-pct", max_slowdown_pct, "a number >= 0 [%]")
    if not isinstance(min_timed_targets, int) or min_timed_targets < 1:
        raise InputError("--min-timed-targets", min_timed_targets, "an integer >= 1")
    reports = Path(reports)
    folder = reports / date
    previous = find_previous(reports, date)  # before this run adds anything
    sweep_info = None
    if config is not None:
        sweep_info = run_study(config, results, folder, jobs=jobs, mode=sweep, progress=progress, echo=echo)
        if stamp:
            Path(stamp).parent.mkdir(parents=True, exist_ok=True)
            Path(stamp).touch()
    elif (folder / "sweep.json").is_file():  # a report re-made later the same day keeps the sweep's times
        try:
            sweep_info = json.loads((folder / "sweep.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            sweep_info = None
        if sweep_info and Path(sweep_info.get("dataset", "")).resolve() != Path(results).resolve():
            sweep_info = None
    df = load_results(results)
    if len(df) == 0:
        raise InputError("--results", str(results), "a dataset with at least one stored target")
    dmeta = dataset_metadata(results)
    summary = summarise(df, sweep_info)
    targets = target_table(df)
    cmp, prev_hash = None, None
    if previous is not None:
        cmp = compare(read_targets(previous / "targets.csv"), targets, previous.name)
        try:
            prev_hash = json.loads((previous / "report.json").read_text(encoding="utf-8"))["meta"]["config_hash"]
        except (OSError, ValueError, KeyError, TypeError):
            prev_hash = None
    thresholds = {"max_lost": max_lost, "max_slowdown_pct": max_slowdown_pct,
                  "min_timed_targets": min_timed_targets}
    problems = regressions(cmp, max_lost, max_slowdown_pct, min_timed_targets)
    folder.mkdir(parents=True, exist_ok=True)
    if figures:
        figs = write_figures(folder, df, dataset_scene(Path(results), None))
    else:
        figs = []
        for name in FIGURE_FILES:  # figures of an earlier report of this date would not match
            (folder / name).unlink(missing_ok=True)
    meta = {"date": date, "dataset": str(results), "config_name": dmeta.get("config_name"),
            "config_hash": dmeta.get("config_hash"), "dataset_version": dmeta.get("clio_reach_version"),
            "clio_reach_version": __version__, "generated": _now(), "sweep": sweep_info,
            "previous": previous.name if previous is not None else None, "previous_config_hash": prev_hash,
            "skipped_files": [list(x) for x in df.attrs.get("skipped_files", [])]}
    written = write_report(folder, summary, targets, cmp, problems, meta, thresholds, figs, max_listed)
    return NightlyResult(folder=folder, summary=summary, comparison=cmp, problems=problems,
                         written=[*figs, *written])


def run_nightly_study(results, reports, config=None, stamp=None, **kw) -> list:
    """The nightly of a study (:mod:`clio_reach.sweeps.study`): one report history per study value,
    ``<reports>/<column>=<value>/<date>/``, each value's dataset ``<results>/<column>=<value>/``
    swept (with ``config``, a config with ``[sweep.study]``) and compared with its own previous
    report as :func:`run_nightly` does.  Without ``config``: the values stored in the study
    folder ``results``.  Returns [(value folder, NightlyResult)]."""
    from ..config import load_config
    from ..sweeps.study import _write_root, read_study_metadata, study_root_metadata, variant_configs

    results, reports = Path(results), Path(reports)
    if config is not None:
        cfg = load_config(config)
        if cfg.study is None:
            raise InputError("--config", str(config), "a config with [sweep.study] (or run_nightly)")
        variants = [(cfg.study.folder(v), vcfg) for v, vcfg in variant_configs(cfg)]
        _write_root(results, study_root_metadata(cfg))
    else:
        meta = read_study_metadata(results)
        if meta is None:
            raise InputError("--results", str(results), "a study folder (or --config of a study)")
        variants = [(f, None) for f in meta.get("folders") or [] if (results / f).is_dir()]
    out = [(folder, run_nightly(results / folder, reports / folder, config=vcfg, **kw)) for folder, vcfg in variants]
    if stamp and config is not None:
        Path(stamp).parent.mkdir(parents=True, exist_ok=True)
        Path(stamp).touch()
    return out


def _is_study(results, config) -> bool:
    from ..config import load_config
    from ..sweeps.study import STUDY_FILE

    if config is not None:
        return load_config(config).study is not None
    return (Path(results) / STUDY_FILE).is_file()


@click.command("nightly")
@click.option("--results", type=click.Path(path_type=Path), default=Path("results/friction-study"),
              show_default=True, help="Dataset folder of the study.")
@click.option("--reports", type=click.Path(path_type=Path), default=Path("results/nightly"),
              show_default=True, help="Folder of the dated report folders.")
@click.option("--config", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Run (or resume) this config's sweep into --results first (make nightly: "
                   "configs/friction-study.toml); without it, only report on the stored dataset.")
@click.option("--sweep", "sweep_mode", type=click.Choice(SWEEP_MODES), default="daily", show_default=True,
              help="With --config: daily = start over on the first run of a date, resume later runs "
                   "of that date; resume; fresh.")
@click.option("--jobs", type=int, default=0, show_default=True, help="Worker processes (0: sweep.jobs / all cores).")
@click.option("--date", default=None, help="Report date YYYY-MM-DD (default: today).")
@click.option("--max-lost", type=int, default=0, show_default=True,
              help="Exit 1 when more targets than this became unreachable since the previous report.")
@click.option("--max-slowdown-pct", type=float, default=25.0, show_default=True,
              help="Exit 1 when the median solve time went up by more than this many percent; "
                   "a negative value disables the check.")
@click.option("--min-timed-targets", type=int, default=MIN_TIMED_TARGETS, show_default=True,
              help="Judge the solve time only when at least this many targets were solved in both reports.")
@click.option("--figures/--no-figures", default=True, show_default=True, help="Draw friction.png and map.png.")
@click.option("--stamp", type=click.Path(path_type=Path), default=None,
              help="File to touch once the sweep has finished (the Makefile's .done file).")
@click.option("--max-listed", type=int, default=100, show_default=True,
              help="Changed targets listed per mu and kind in report.md (all are in changes.csv).")
@click.option("--progress/--no-progress", default=False, show_default=True, help="Progress bars of the sweep.")
@click.pass_context
def nightly(ctx, results, reports, config, sweep_mode, jobs, date, max_lost, max_slowdown_pct, min_timed_targets,
            figures, stamp, max_listed, progress):
    """Run the friction study, write a dated report and compare it with the previous one;
    exit 1 on a regression beyond the thresholds (for a scheduler to alert)."""
    try:
        from ..config import check_jobs

        check_jobs(jobs, "--jobs", allow_zero=True)
        if math.isnan(max_slowdown_pct):
            raise InputError("--max-slowdown-pct", max_slowdown_pct,
                             "a number of percent (a negative one disables the check)")
        kw = dict(date=date, config=config, jobs=jobs, sweep=sweep_mode, max_lost=max_lost,
                  max_slowdown_pct=None if max_slowdown_pct < 0 else max_slowdown_pct,
                  min_timed_targets=min_timed_targets, figures=figures, stamp=stamp, max_listed=max_listed,
                  progress=progress, echo=click.echo)
        if _is_study(results, config):  # one report per study value, each with its own history
            results_of = run_nightly_study(results, reports, **kw)
        else:
            results_of = [(None, run_nightly(results, reports, **kw))]
    except InputError as exc:
        click.echo(f"clio-reach: error: {exc}", err=True)
        ctx.exit(2)
    except OSError as exc:  # an unwritable --reports, a full disk: the dataset is kept
        where = getattr(exc, "filename", None) or reports
        click.echo(f"clio-reach: error: writing the report in {where} failed: {exc.strerror or exc}; "
                   f"the dataset {results} is kept", err=True)
        ctx.exit(1)
    for value, res in results_of:
        _echo_result(res, min_timed_targets, value)
    ctx.exit(max(res.exit_code for _, res in results_of))


def _echo_result(res: NightlyResult, min_timed_targets: int, value=None) -> None:
    if value is not None:
        click.echo(f"{value}:")
    click.echo(f"report {res.folder}/report.md")
    click.echo(summary_markdown(res.summary).split("\n\n")[0])
    c = res.comparison
    if c is None:
        click.echo("no previous report: nothing to compare")
    else:
        click.echo(f"since {c.previous}: {c.lost} lost, {c.gained} gained, {c.count('new')} new, "
                   f"{c.count('missing')} missing; median solve time {_fmt(c.median_solve_time_before_s, '.4g')} s -> "
                   f"{_fmt(c.median_solve_time_after_s, '.4g')} s ({_fmt(c.solve_time_change_pct, '+.1f')} %)"
                   + ("" if timing_judged(c, min_timed_targets) else
                      f", over {c.common_solved} targets: too few to judge (--min-timed-targets {min_timed_targets})"))
    for p in res.problems:
        click.echo(f"REGRESSION: {p}", err=True)


if __name__ == "__main__":  # pragma: no cover
    nightly(prog_name="python -m clio_reach.report.nightly")
