"""The nightly friction study: run the sweep, write a dated report, compare it with the last one.

``clio-reach nightly --config configs/friction-study.toml --results results/friction-study
--reports results/nightly`` (what ``make nightly`` runs; the command is :mod:`clio_reach.cli.nightly`):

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
       the next report compares against.  The grid's targets only: the rows of the frontier's
       refinement (``sweep --refine``, ``refine_level`` >= 1) are bisection midpoints, counted in
       the summary's ``refined`` column and in its area (a box grid's reachable area is that of the
       refined frontier, as ``clio-reach summary``'s), never as targets, new or lost;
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
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from .nightly_compare import (KEYS, target_table, write_targets, read_targets, summarise, _fmt, summary_markdown, Comparison, compare, MIN_TIMED_TARGETS, regressions, timing_judged, comparison_markdown)  # noqa: F401 - re-exported

format_value = _fmt  # a number of a report's text (``nan`` as "–"), for the command's lines

DATE_RE = re.compile(r"^\d{4}-\d{2}-\d{2}$")
SWEEP_MODES = ("daily", "resume", "fresh")
FIGURE_FILES = ("friction.png", "map.png")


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
        from ..sweeps.study import study_datasets

        flags = {dataset_flag(folder, vcfg) for _, vcfg, folder in study_datasets(cfg, out)}
        return "--fresh" if "--fresh" in flags else "--resume"
    return dataset_flag(out, cfg)


def graph_stale(config_path, out) -> str:
    """"stale" when the graph folder ``out`` (:mod:`clio_reach.sweeps.graph`) holds a lift-off
    node's edges of another config hash (another config or package version: building would
    refuse the folder), else "" (also for a missing folder, or one interrupted and resumable).
    Used by the Makefile, which then builds the graph afresh."""
    from ..config import load_config
    from ..sweeps.graph import graph_config, node_config, node_dir_name, node_points

    out = Path(out)
    try:
        cfg = load_config(config_path)
        gcfg = graph_config(cfg)
    except InputError:
        return ""
    lat = gcfg.sweep.grid
    for (iy, iz), p in node_points(gcfg).items():
        folder = out / node_dir_name(lat.y_m[iy], lat.z_m[iz])
        if folder.is_dir() and np.all(np.isfinite(p)) and dataset_flag(folder, node_config(gcfg, p)[0]) == "--fresh":
            return "stale"
    return ""


def dataset_flag(out: Path, cfg) -> str:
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


def _refined_change(previous: Path, summary: pd.DataFrame) -> str:
    """A note for the comparison when the previous report holds another number of refined rows
    (``sweep --refine``; a report without the column: none): the grid's targets are compared
    as ever, but the reachable area of a refined frontier is not that of the grid's cells."""
    try:
        prev = int(pd.to_numeric(pd.read_csv(previous / "summary.csv").get("refined", pd.Series(dtype=float)),
                                 errors="coerce").fillna(0).sum())
    except (OSError, ValueError):
        return ""
    now = int(pd.to_numeric(summary["refined"], errors="coerce").fillna(0).sum()) if "refined" in summary else 0
    if prev == now:
        return ""
    return (f"refined rows (sweep --refine): {prev} in {previous.name}, {now} now; they are not compared as "
            "targets, but the reachable area follows them (the refined frontier's, else the grid cells')")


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
        note = _refined_change(previous, summary)
        if note:
            cmp.notes.append(note)
        try:
            prev_hash = json.loads((previous / "report.json").read_text(encoding="utf-8"))["meta"]["config_hash"]
        except (OSError, ValueError, KeyError, TypeError):
            prev_hash = None
    thresholds = {"max_lost": max_lost, "max_slowdown_pct": max_slowdown_pct,
                  "min_timed_targets": min_timed_targets}
    problems = regressions(cmp, max_lost, max_slowdown_pct, min_timed_targets)
    folder.mkdir(parents=True, exist_ok=True)
    if figures:
        figs = write_figures(folder, df, stored_scene(dmeta))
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
    ``<reports>/<column>_<value>/<date>/``, each value's dataset ``<results>/<column>_<value>/``
    swept (with ``config``, a config with ``[sweep.study]``) and compared with its own previous
    report as :func:`run_nightly` does.  Without ``config``: the values stored in the study
    folder ``results``.  Returns [(value folder, NightlyResult)]."""
    from ..config import load_config
    from ..sweeps.study import prepare_study, read_study_metadata

    results, reports = Path(results), Path(reports)
    if config is not None:
        cfg = load_config(config)
        if cfg.study is None:
            raise InputError("--config", str(config), "a config with [sweep.study] (or run_nightly)")
        variants = [(folder.name, vcfg) for _, vcfg, folder in prepare_study(cfg, results)]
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


def stored_scene(meta: dict):
    """The scene of the config a dataset's metadata ``meta`` records (None without one: the
    figures then draw no obstacles)."""
    from ..config import load_config_text

    text = (meta or {}).get("config_toml")
    return load_config_text(text).scene if text else None


def is_study(results, config) -> bool:
    """Whether the nightly of ``results`` (with ``config``, when given) is a study's."""
    from ..config import load_config
    from ..sweeps.study import STUDY_FILE

    if config is not None:
        return load_config(config).study is not None
    return (Path(results) / STUDY_FILE).is_file()
