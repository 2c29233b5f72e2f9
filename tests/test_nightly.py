"""The nightly report: summary, per-target comparison with the previous report, exit codes.

One real tiny sweep (2 mu x 4 targets, mirrored to 7 per mu) is the base; changed datasets are
made from a copy of it by replacing rows through the store (``on_existing="replace"``), so that
what changed is known exactly."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from clio_reach.config import load_config
from clio_reach.cli.nightly import nightly
from clio_reach.report.nightly import (compare, find_previous, read_targets, regressions, run_nightly,
                                summarise, sweep_flag, target_table, timing_judged)
from clio_reach.sweeps.runner import run_sweep
from clio_reach.sweeps.store import StoreWarning, SweepStore, dataset_metadata, load_results

# the wall-clock limits are a safety net far above any solve of this grid, so that no row is
# stopped by them on a loaded machine (a stopped row is a timeout: "lost" to the comparison)
TINY = """
name = "tiny"
[ocp]
n_intervals = 12
max_cpu_time_s = 300.0
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7, 0.3]
screen_intervals = 8
target_time_limit_s = 600.0
[sweep.grid]
x_m = [0.754]
y_m = [0.0, 0.5, 1.0, 1.5]
z_m = [-14.0]
"""
D1, D2, D3 = "2025-03-01", "2025-03-02", "2025-03-03"


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    d = tmp_path_factory.mktemp("nightly")
    cfg_path = d / "tiny.toml"
    cfg_path.write_text(TINY)
    run_sweep(load_config(cfg_path), d / "ds1", jobs=1, progress=False)
    df = load_results(d / "ds1")
    # the comparison tests need both kinds of target at both mu
    for mu in (0.3, 0.7):
        st = df.loc[df["mu"] == mu, "status"]
        assert (st == "reachable").any() and (st != "reachable").any(), df[["mu", "y_m", "status"]]
    return d, cfg_path, df


def _derive(base_dir, name, edit):
    """A copy of ds1 with the rows chosen by ``edit(row) -> row or None`` replaced."""
    src, dst = base_dir / "ds1", base_dir / name
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst)
    meta = dataset_metadata(dst)
    df = load_results(dst)
    rows = []
    for _, r in df.iterrows():
        new = edit(r.to_dict())
        if new is not None:
            rows.append(new)
    store = SweepStore(dst, meta["config_hash"], meta["config_toml"], meta["config_name"])
    with store.lock():
        store.append(rows, on_existing="replace")
    return dst


def _key(r):
    return (round(r["mu"], 6), round(r["y_m"], 6))


def _flip_targets(df):
    """One reachable target at mu 0.7 (y > 0, not mirrored) and one unreached at mu 0.3."""
    t = df[~df["mirrored"].astype(bool) & (df["y_m"] > 0)]
    lose = t[(t["mu"] == 0.7) & (t["status"] == "reachable")].iloc[0]
    gain = t[(t["mu"] == 0.3) & (t["status"] != "reachable")].iloc[0]
    return lose, gain


def _edit_flip(lose, gain):
    def edit(r):
        if _key(r) == _key(lose) and not r["mirrored"]:
            return {**r, "status": "unreachable", "reason": "test: made unreachable", "sol_w": None,
                    "sol_lam_x": None, "sol_lam_g": None}
        if _key(r) == _key(gain) and not r["mirrored"]:
            return {**r, "status": "reachable", "reason": None, "winch_energy_J": 123.0}
        return None
    return edit


def test_summary_counts_and_medians_match_the_dataset(base):
    _, _, df = base
    s = summarise(df).set_index("mu")
    for mu in (0.3, 0.7):
        rows = df[df["mu"] == mu]
        assert s.loc[mu, "targets"] == len(rows) == 7
        assert s.loc[mu, "reachable"] == (rows["status"] == "reachable").sum()
        assert s.loc[mu, "reachable_share"] == pytest.approx((rows["status"] == "reachable").mean())
        solved = rows[~rows["mirrored"].astype(bool)]
        assert s.loc[mu, "solved"] == 4
        assert s.loc[mu, "median_solve_time_s"] == pytest.approx(solved["solve_time_s"].median())
        reach = rows[rows["status"] == "reachable"]
        assert s.loc[mu, "median_winch_energy_J"] == pytest.approx(reach["winch_energy_J"].median())
    assert s["wall_time_s"].isna().all()  # no sweep record given


def test_targets_csv_round_trips(base, tmp_path):
    _, _, df = base
    t = target_table(df)
    t.to_csv(tmp_path / "targets.csv", index=False, float_format="%.9g")
    back = read_targets(tmp_path / "targets.csv")
    pd.testing.assert_frame_equal(back, t)
    assert compare(t, back).changes.empty


def test_compare_lists_lost_gained_new_and_missing_targets(base):
    _, _, df = base
    t = target_table(df)
    lose, gain = _flip_targets(df)
    cur = t.copy()
    i_lose = cur.index[(cur["mu"] == 0.7) & (cur["y_m"] == lose["y_m"]) & ~cur["mirrored"]][0]
    i_gain = cur.index[(cur["mu"] == 0.3) & (cur["y_m"] == gain["y_m"]) & ~cur["mirrored"]][0]
    cur.loc[i_lose, "status"] = "unreachable"
    cur.loc[i_gain, "status"] = "reachable"
    dropped = cur[(cur["mu"] == 0.3) & (cur["y_m"] == -1.5)]
    cur = cur.drop(dropped.index)
    extra = cur.iloc[[0]].assign(z_m=-15.0, status="reachable")
    cur = pd.concat([cur, extra], ignore_index=True)
    c = compare(t, cur, "yesterday")
    by = {k: c.changes[c.changes["change"] == k] for k in ("lost", "gained", "new", "missing")}
    assert len(by["lost"]) == 1 and by["lost"].iloc[0][["mu", "y_m"]].tolist() == [0.7, lose["y_m"]]
    assert by["lost"].iloc[0]["before"] == "reachable" and by["lost"].iloc[0]["after"] == "unreachable"
    assert len(by["gained"]) == 1 and by["gained"].iloc[0][["mu", "y_m"]].tolist() == [0.3, gain["y_m"]]
    assert len(by["missing"]) == 1 and by["missing"].iloc[0]["z_m"] == -14.0
    assert len(by["new"]) == 1 and by["new"].iloc[0]["z_m"] == -15.0
    pm = c.per_mu.set_index("mu")
    assert pm.loc[0.7, "lost"] == 1 and pm.loc[0.3, "gained"] == 1 and pm.loc[0.7, "gained"] == 0
    assert regressions(c, max_lost=0) and not regressions(c, max_lost=1)


def test_slowdown_is_measured_on_targets_solved_in_both(base):
    _, _, df = base
    t = target_table(df)
    slow = t.assign(solve_time_s=t["solve_time_s"] * 3.0)
    c = compare(t, slow)
    assert c.common_solved == 8
    assert c.solve_time_change_pct == pytest.approx(200.0)
    assert c.per_mu["solve_time_change_pct"].to_numpy() == pytest.approx([200.0, 200.0])
    assert regressions(c, max_lost=0, max_slowdown_pct=150.0, min_timed_targets=8)
    assert not regressions(c, max_lost=0, max_slowdown_pct=250.0, min_timed_targets=8)
    assert not regressions(c, max_lost=0, max_slowdown_pct=None, min_timed_targets=8)
    # a faster night is never a regression
    assert not regressions(compare(slow, t), max_lost=0, max_slowdown_pct=0.0, min_timed_targets=8)
    # 8 targets are too few to judge by default: their median moves with the machine's load alone
    assert not timing_judged(c) and timing_judged(c, 8)
    assert not regressions(c, max_lost=0, max_slowdown_pct=150.0)


def test_two_reports_compare_and_exit_codes(base, tmp_path):
    d, _, df = base
    reports = tmp_path / "reports"
    r1 = run_nightly(d / "ds1", reports, date=D1)
    assert r1.comparison is None and r1.exit_code == 0
    for f in ("summary.csv", "summary.md", "targets.csv", "changes.csv", "report.md", "report.json",
              "friction.png", "map.png"):
        assert (reports / D1 / f).stat().st_size > 0, f
    assert "no previous report" in (reports / D1 / "report.md").read_text().lower()
    s1 = pd.read_csv(reports / D1 / "summary.csv")
    assert s1["targets"].tolist() == [7, 7] and s1["mu"].tolist() == [0.3, 0.7]

    lose, gain = _flip_targets(df)
    ds2 = _derive(d, "ds2", _edit_flip(lose, gain))
    r2 = run_nightly(ds2, reports, date=D2, max_lost=0, figures=False)
    assert r2.comparison.previous == D1
    assert r2.comparison.lost == 1 and r2.comparison.gained == 1
    assert r2.exit_code == 1 and "1 target(s) lost" in r2.problems[0]
    md = (reports / D2 / "report.md").read_text()
    assert "**REGRESSION**" in md
    lost_part = md.split("Targets that became unreachable")[1].split("Targets that became reachable")[0]
    gained_part = md.split("Targets that became reachable")[1]
    assert "μ = 0.7 (1)" in lost_part and f"| 0.754 | {lose['y_m']:g} | -14 | reachable | unreachable |" in lost_part
    assert "μ = 0.3 (1)" in gained_part and f"| 0.754 | {gain['y_m']:g} | -14 |" in gained_part
    ch = pd.read_csv(reports / D2 / "changes.csv")
    assert sorted(ch["change"]) == ["gained", "lost"]
    rep = json.loads((reports / D2 / "report.json").read_text())
    assert rep["ok"] is False and rep["comparison"]["lost"] == 1 and rep["meta"]["previous"] == D1

    # the same day again with a tolerance of one lost target: compared with D1 again, no alert
    r2b = run_nightly(ds2, reports, date=D2, max_lost=1, figures=False)
    assert r2b.comparison.previous == D1 and r2b.exit_code == 0
    assert json.loads((reports / D2 / "report.json").read_text())["ok"] is True

    # the next day compares with D2: nothing changed since
    r3 = run_nightly(ds2, reports, date=D3, max_lost=0, figures=False)
    assert r3.comparison.previous == D2 and r3.comparison.changes.empty and r3.exit_code == 0

    # a report re-made without figures does not keep the figures of the earlier one
    run_nightly(d / "ds1", reports, date=D1, figures=False)
    assert not (reports / D1 / "map.png").exists() and "![map]" not in (reports / D1 / "report.md").read_text()


def test_cli_exit_codes(base, tmp_path):
    d, _, df = base
    reports = tmp_path / "reports"
    runner = CliRunner()
    ok = runner.invoke(nightly, ["--results", str(d / "ds1"), "--reports", str(reports), "--date", D1,
                                 "--no-figures"])
    assert ok.exit_code == 0, ok.output
    slow = _derive(d, "slow", lambda r: {**r, "solve_time_s": 2.0 * r["solve_time_s"]})
    args = ["--results", str(slow), "--reports", str(reports), "--date", D2, "--no-figures"]
    res = runner.invoke(nightly, args + ["--max-slowdown-pct", "50"])
    assert res.exit_code == 0, res.output  # 8 timed targets: fewer than the default 30
    assert "too few to judge (--min-timed-targets 30)" in res.output
    assert "too few to judge a slowdown (at least 30 needed)" in (reports / D2 / "report.md").read_text()
    args += ["--min-timed-targets", "8"]
    res = runner.invoke(nightly, args + ["--max-slowdown-pct", "50"])
    assert res.exit_code == 1, res.output
    assert "REGRESSION: median solve time up 100.0 %" in res.output
    res = runner.invoke(nightly, args + ["--max-slowdown-pct", "150"])
    assert res.exit_code == 0, res.output
    assert "0 lost, 0 gained" in res.output
    res = runner.invoke(nightly, args + ["--max-slowdown-pct", "-1"])  # check disabled
    assert res.exit_code == 0, res.output
    bad = runner.invoke(nightly, ["--results", str(d / "ds1"), "--reports", str(reports), "--date", "2025-13-01"])
    assert bad.exit_code == 2 and "--date" in bad.output
    bad = runner.invoke(nightly, args + ["--min-timed-targets", "0"])
    assert bad.exit_code == 2 and "--min-timed-targets" in bad.output and ">= 1" in bad.output
    missing = runner.invoke(nightly, ["--results", str(tmp_path / "nope"), "--reports", str(reports)])
    assert missing.exit_code == 2 and "nope" in missing.output


def test_find_previous_takes_the_latest_earlier_report(tmp_path):
    for name in ("2025-01-01", "2025-01-05", "2025-01-09", "notes", "2025-02-30"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "targets.csv").write_text("mu\n")
    (tmp_path / "2025-01-07").mkdir()  # no targets.csv: an interrupted report
    assert find_previous(tmp_path, "2025-01-08").name == "2025-01-05"
    assert find_previous(tmp_path, "2025-01-05").name == "2025-01-01"
    assert find_previous(tmp_path, "2025-01-01") is None
    assert find_previous(tmp_path / "none", "2025-01-01") is None


def test_sweep_runs_fresh_once_a_day_and_resumes_later_runs(base, tmp_path):
    d, cfg_path, df = base
    out, reports, stamp = tmp_path / "study", tmp_path / "reports", tmp_path / "study" / ".done-test"
    r1 = run_nightly(out, reports, date=D1, config=cfg_path, jobs=1, figures=False, stamp=stamp, echo=lambda s: None)
    rec = json.loads((reports / D1 / "sweep.json").read_text())
    assert [r["mode"] for r in rec["runs"]] == ["fresh"] and rec["solved_now"] == 8
    assert stamp.is_file()
    assert np.isfinite(r1.summary["wall_time_s"]).all() and (r1.summary["solved_now"] == 4).all()
    # the same day: resumed, nothing left to solve, the wall time of both runs is summed
    run_nightly(out, reports, date=D1, config=cfg_path, jobs=1, figures=False, echo=lambda s: None)
    rec = json.loads((reports / D1 / "sweep.json").read_text())
    assert [r["mode"] for r in rec["runs"]] == ["fresh", "resume"] and rec["solved_now"] == 8
    # the next day: started over, compared with the first report (same solver, same statuses)
    r3 = run_nightly(out, reports, date=D2, config=cfg_path, jobs=1, figures=False, echo=lambda s: None)
    rec = json.loads((reports / D2 / "sweep.json").read_text())
    assert [r["mode"] for r in rec["runs"]] == ["fresh"] and rec["solved_now"] == 8
    assert r3.comparison.previous == D1 and r3.comparison.lost == 0 and r3.comparison.gained == 0
    assert r3.comparison.common_solved == 8
    # statuses equal those of the module's sweep of the same config
    assert (target_table(load_results(out))["status"] == target_table(df)["status"]).all()


def test_sweep_flag_starts_over_only_for_another_config(base, tmp_path):
    d, cfg_path, _ = base
    assert sweep_flag(cfg_path, d / "ds1") == "--resume"
    assert sweep_flag(cfg_path, tmp_path / "new") == "--resume"
    other = tmp_path / "other.toml"
    other.write_text(TINY.replace("n_intervals = 12", "n_intervals = 14"))
    assert sweep_flag(other, d / "ds1") == "--fresh"
    # the mu list is not part of the result hash: a longer list resumes
    more = tmp_path / "more.toml"
    more.write_text(TINY.replace("mu = [0.7, 0.3]", "mu = [0.7, 0.3, 0.5]"))
    assert sweep_flag(more, d / "ds1") == "--resume"
    # metadata file lost: the part files (mu_<value>/) still tell the config
    lost = tmp_path / "lost"
    shutil.copytree(d / "ds1", lost)
    (lost / "_clio_reach.json").unlink()
    with pytest.warns(StoreWarning, match="missing"):
        assert sweep_flag(other, lost) == "--fresh" and sweep_flag(cfg_path, lost) == "--resume"


def test_a_report_of_the_old_vocabulary_is_read_in_the_new_one(tmp_path):
    """targets.csv written before the status split (failed / unverified): only reachability is
    compared, so a report of 0.1.0 still serves as the previous report (a "failed" row without
    its miss distance reads as solver_failed, the rule of clio_reach.status.from_legacy)."""
    p = tmp_path / "targets.csv"
    p.write_text("mu,x_m,y_m,z_m,status,solve_time_s,mirrored\n"
                 "0.7,1,0,-9,reachable,0.1,False\n0.7,2,0,-9,failed,0.2,False\n"
                 "0.7,3,0,-9,unverified,0.3,True\n0.7,4,0,-9,excluded,0,False\n")
    t = read_targets(p)
    assert t["status"].tolist() == ["reachable", "solver_failed", "solver_failed", "excluded"]


def _with_refined(base_dir, name, status_of):
    """A copy of ds1 plus refined rows (``refine_level`` 1, as ``sweep --refine`` stores them):
    at every mu the Y midpoints between the grid's targets, each with ``status_of(mu, y)``."""
    dst = _derive(base_dir, name, lambda r: None)
    meta = dataset_metadata(dst)
    df = load_results(dst)
    rows = []
    for mu in (0.3, 0.7):
        grid = df[(df["mu"] == mu) & ~df["mirrored"].astype(bool)].sort_values("y_m")
        for (_, a), (_, b) in zip(grid.iterrows(), grid.iloc[1:].iterrows()):
            y = round(0.5 * (a["y_m"] + b["y_m"]), 6)
            st = status_of(mu, y)
            rows.append({**a.to_dict(), "y_m": y, "refine_level": 1, "status": st, "solve_time_s": 9.0,
                         "reason": None if st == "reachable" else "test: refined, missed"})
    store = SweepStore(dst, meta["config_hash"], meta["config_toml"], meta["config_name"])
    with store.lock():
        store.append(rows)
    return dst


def test_refined_rows_are_no_targets_of_the_report(base, tmp_path):
    """Rows of the frontier's refinement (sweep --refine, refine_level >= 1) are bisection
    midpoints: a night that refines (or refines otherwise) adds no new, missing, lost or gained
    targets, leaves the counts and the median solve time the grid's and says so in the report
    (they listed as 'new' targets, turned reachable counts 12 -> 16, and a refined midpoint that
    flipped counted as a lost target)."""
    d, _, df = base
    reports = tmp_path / "reports"
    r1 = run_nightly(d / "ds1", reports, date=D1, figures=False)
    ds_ref = _with_refined(d, "ds_ref", lambda mu, y: "reachable")
    assert (load_results(ds_ref)["refine_level"].fillna(0) > 0).sum() == 6   # 3 midpoints x 2 mu
    r2 = run_nightly(ds_ref, reports, date=D2, max_lost=0, figures=False)
    c = r2.comparison
    assert (c.count("new"), c.count("missing"), c.lost, c.gained) == (0, 0, 0, 0)
    assert (c.per_mu["reachable_before"] == c.per_mu["reachable_after"]).all()
    assert c.common_solved == 8 and c.median_solve_time_after_s == pytest.approx(c.median_solve_time_before_s)  # no 9 s
    pd.testing.assert_frame_equal(pd.read_csv(reports / D2 / "targets.csv"), pd.read_csv(reports / D1 / "targets.csv"))
    s1, s2 = r1.summary.set_index("mu"), r2.summary.set_index("mu")
    for col in ("targets", "reachable", "unreachable", "median_solve_time_s"):
        assert (s2[col] == s1[col]).all(), col
    assert s2["refined"].tolist() == [3, 3] and s1["refined"].tolist() == [0, 0]
    md = (reports / D2 / "report.md").read_text()
    assert "refined rows" in md.split("## Changes")[0]  # the summary's column
    assert "Frontier refinement (sweep --refine): 6 refined row(s)" in md and "refine_level = 0" in md
    assert f"refined rows (sweep --refine): 0 in {D1}, 6 now" in md
    assert "Frontier refinement" not in (reports / D1 / "report.md").read_text()
    from clio_reach.report.plots import plot_friction  # the report's friction.png says what its area is

    assert "refined frontier" in plot_friction(r2.summary)._suptitle.get_text()
    assert "refined" not in plot_friction(r1.summary)._suptitle.get_text()
    # the next night the refined midpoints miss: nothing lost (no grid target changed)
    ds_ref2 = _with_refined(d, "ds_ref2", lambda mu, y: "unreachable")
    r3 = run_nightly(ds_ref2, reports, date=D3, max_lost=0, figures=False)
    assert r3.comparison.changes.empty and r3.exit_code == 0
