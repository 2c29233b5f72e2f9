"""The results as data: the README's Python example, the public API, summary / export and the
dataset's provenance."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from clio_reach.cli import main
from clio_reach.sweeps.store import METADATA_FILE, StoreWarning, SweepStore, load_results, warn_if_other_solver
from clio_reach.sweeps.summary import format_summary, rounded, summarise

ROOT = Path(__file__).resolve().parents[1]


def readme_python_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Python\n", 1)[1].split("\n## ", 1)[0]
    (code,) = re.findall(r"```python\n(.*?)```", section, re.S)
    return code


@pytest.fixture(scope="module")
def small_results(tmp_path_factory):
    """The README's Python example, run as it is from a folder holding the configs."""
    d = tmp_path_factory.mktemp("readme")
    (d / "configs").symlink_to(ROOT / "configs")
    p = subprocess.run([sys.executable, "-c", readme_python_example()], cwd=d, capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return d / "results" / "small", p.stdout


def test_the_readme_python_example_runs_and_prints_its_numbers(small_results):
    out, stdout = small_results
    assert stdout.startswith("reachable tf = ")
    assert "reachable_area_m2" in stdout and "winch_energy_J" in stdout
    df = load_results(out)
    assert sorted(set(df["mu"])) == [0.7, 1.0] and len(df) == 2 * 2 * 7 * 2
    # generic readers: mu a float column, no warm starts
    for generic in (pd.read_parquet(out),):
        assert str(generic["mu"].dtype) == "float64" and len(generic) == len(df)
        assert "sol_w" not in generic.columns


def test_import_is_cheap_and_the_api_is_lazy():
    code = ("import sys, clio_reach; heavy = [m for m in ('casadi', 'matplotlib', 'pandas', 'scipy') "
            "if m in sys.modules]; print(heavy); clio_reach.load_results; print('pandas' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split("\n")[:2] == ["[]", "True"]
    import clio_reach
    assert set(clio_reach.__all__) >= {"load_config", "Planner", "plan_jump", "sweep", "load_results",
                                       "summarise"}
    with pytest.raises(AttributeError):
        clio_reach.no_such_thing  # noqa: B018


def test_summary_formats_agree_with_the_function(small_results):
    out, _ = small_results
    table = summarise(load_results(out))
    r = rounded(table)
    assert list(r["mu"]) == [0.7, 1.0]
    assert (table["reachable"] + table["unreachable"] + table["solver_failed"] + table["timeout"]
            + table["error"] + table["excluded"] == table["targets"]).all()
    res = CliRunner().invoke(main, ["summary", str(out), "--format", "json"])
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    assert [s["reachable"] for s in got["summary"]] == table["reachable"].tolist()
    assert got["summary"][0]["reachable_area_m2"] == r["reachable_area_m2"].iloc[0]
    prov = got["provenance"]
    assert prov["solver_source_hash"] and prov["clio_reach_version"] and "numpy" in prov["libraries"]
    assert "clio_reach" in prov["command"] or "-c" in prov["command"]
    res = CliRunner().invoke(main, ["summary", str(out), "--format", "csv", "--no-provenance"])
    csv = pd.read_csv(__import__("io").StringIO(res.stdout))
    assert csv["median_solve_time_s"].tolist() == r["median_solve_time_s"].tolist()
    for fmt in ("table", "markdown"):
        res = CliRunner().invoke(main, ["summary", str(out), "--format", fmt])
        assert res.exit_code == 0 and "reachable_share" in res.stdout and "solver_source_hash" in res.stdout
        assert "reachable_share_pct" not in res.stdout    # one name and one unit (0..1) in every format
    assert got["summary"][0]["reachable_share"] == pytest.approx(r["reachable_share"].iloc[0], abs=1e-3)
    table_text = CliRunner().invoke(main, ["summary", str(out)]).stdout
    assert max(len(line) for line in table_text.splitlines()) <= 100    # the table fits 100 columns


def test_summary_definitions_on_a_hand_made_table():
    df = pd.DataFrame({
        "mu": 0.7, "x_m": [1.0, 1.0, 2.0, 2.0, 2.0, 3.0], "y_m": [0.0, 1.0, 0.0, 0.0, -1.0, 0.0],
        "z_m": [-9.0, -9.0, -9.0, -10.0, -9.0, -9.0],
        "status": ["reachable", "reachable", "reachable", "unreachable", "reachable", "excluded"],
        "winch_energy_J": [1.0, 2.0, 3.0, float("nan"), 4.0, float("nan")],
        "solve_time_s": [1.0, 2.0, 3.0, 4.0, 2.0, 0.0],
        "mirrored": [False, False, False, False, True, False],
    })
    (s,) = summarise(df).to_dict(orient="records")
    assert s["targets"] == 6 and s["admissible"] == 5 and s["reachable"] == 4 and s["excluded"] == 1
    assert s["reachable_share"] == pytest.approx(0.8)
    # cells: X widths 1, Y widths 1, Z widths 1 -> 4 distinct (X, Y), 4 reachable targets
    assert s["reachable_cells"] == 4 and s["reachable_area_m2"] == pytest.approx(4.0)
    assert s["reachable_volume_m3"] == pytest.approx(4.0)
    assert s["median_winch_energy_J"] == 2.5 and s["total_winch_energy_J"] == 10.0
    # solve times: not excluded, not mirrored
    assert s["solved"] == 4 and s["median_solve_time_s"] == 2.5 and s["total_solve_time_s"] == 10.0
    md = format_summary(summarise(df), "markdown")
    assert md.startswith("| mu | targets |") and "| 0.8 |" in md   # the share a fraction, as summarise gives it


def test_export_csv_and_parquet_are_flat_with_units(small_results, tmp_path):
    out, _ = small_results
    n = len(load_results(out))
    for name in ("rows.csv", "rows.parquet"):
        res = CliRunner().invoke(main, ["export", str(out), "-o", str(tmp_path / name)])
        assert res.exit_code == 0, res.output
    csv = pd.read_csv(tmp_path / "rows.csv")
    pq_ = pd.read_parquet(tmp_path / "rows.parquet")
    assert len(csv) == len(pq_) == n
    assert {"mu", "x_m", "status", "plan_source", "tf_s", "fr_N", "winch_energy_J"} <= set(csv.columns)
    reach = csv[csv["status"] == "reachable"]
    assert reach["fr_N"].str.count(";").min() > 0  # the Fr profile, one number per interval
    # the times of the controls and each rope's force: what the Fr profile needs to be read
    assert {"t_controls_s", "fr_ropes_N", "fub_N", "land_x_m", "winch_energy_ropes_J"} <= set(csv.columns)
    first = reach.iloc[0]
    assert first["t_controls_s"].count(";") == first["fr_N"].count(";") + 1   # the intervals' ends
    assert first["fr_ropes_N"].split("|")[0] == first["fr_N"]   # one rope: its force is Fr
    assert list(pq_["fr_ropes_N"][pq_["status"] == "reachable"].iloc[0][0]) == \
        list(pq_["fr_N"][pq_["status"] == "reachable"].iloc[0])
    res = CliRunner().invoke(main, ["export", str(out), "-o", str(tmp_path / "rows.txt")])
    assert res.exit_code == 2 and "--format" in res.output


def _fsyncs(monkeypatch) -> list:
    """The paths that clio_reach.sweeps.atomic fsyncs (files and folders), recorded."""
    import os

    import clio_reach.sweeps.atomic as atomic

    seen, real = [], os.fsync

    def record(fd):
        seen.append(Path(os.readlink(f"/proc/self/fd/{fd}")))
        real(fd)

    monkeypatch.setattr(atomic.os, "fsync", record)
    return seen


def test_export_and_the_study_file_are_on_disk_when_written(small_results, tmp_path, monkeypatch):
    # both are written as the store's files are: a temporary file, fsync'ed, renamed, the
    # folder fsync'ed (before, a crash just after "wrote ..." could leave an empty file)
    from clio_reach.sweeps.study import STUDY_FILE, write_study_root

    out, _ = small_results
    seen = _fsyncs(monkeypatch)
    for name in ("rows.csv", "rows.parquet"):
        res = CliRunner().invoke(main, ["export", str(out), "-o", str(tmp_path / name)])
        assert res.exit_code == 0, res.output
    assert len(seen) == 4 and seen[1] == seen[3] == tmp_path  # each file, then its folder
    assert [p.suffix for p in seen[::2]] == [".tmp", ".tmp"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rows.csv", "rows.parquet"]  # no temporary file left
    seen.clear()
    write_study_root(tmp_path / "study", {"column": "mu", "values": [0.7]})
    assert len(seen) == 2 and seen[1] == tmp_path / "study"
    assert json.loads((tmp_path / "study" / STUDY_FILE).read_text())["column"] == "mu"


def test_a_dataset_of_other_solver_code_is_flagged(tmp_path):
    root = tmp_path / "out"
    with SweepStore(root, "1111aaaa2222bbbb", "", "tiny").lock() as s:
        s.append([{"mu": 0.7, "x_m": 1.0, "y_m": 0.0, "z_m": -9.0, "status": "reachable"}])
    assert warn_if_other_solver(root) is None
    meta = json.loads((root / METADATA_FILE).read_text())
    meta["provenance"]["solver_source_hash"] = "0123456789abcdef"
    (root / METADATA_FILE).write_text(json.dumps(meta))
    with pytest.warns(StoreWarning, match="other solver code"):
        assert "0123456789abcdef" in warn_if_other_solver(root)
    # resuming with this code records it
    with SweepStore(root, "1111aaaa2222bbbb", "", "tiny").lock():
        pass
    meta = json.loads((root / METADATA_FILE).read_text())
    assert len(meta["resumed_by"]) == 1


def test_the_summary_names_the_grid_faces_that_cut_the_region_off():
    """Issue 15: a region that reaches the grid's largest X is cut off there (its area is a lower
    bound); one that closes inside the grid says none; the wall side (X towards 0) only counts
    where the grid could grow beyond it."""
    import itertools

    import pandas as pd

    from clio_reach.sweeps.summary import summarise

    pts = list(itertools.product([0.5, 1.0, 1.5], [0.0, 1.0, 2.0], [-12.0, -11.0, -10.0]))

    def rows(mu, reachable):
        return [dict(mu=mu, x_m=x, y_m=y, z_m=z, status="reachable" if reachable(x, y, z) else "unreachable",
                     winch_energy_J=1.0, solve_time_s=0.1, mirrored=False) for x, y, z in pts]

    df = pd.DataFrame(rows(0.5, lambda x, y, z: (x, y, z) == (1.0, 1.0, -11.0))
                      + rows(0.9, lambda x, y, z: y == 1.0 and z == -11.0))
    s = summarise(df).set_index("mu")
    assert s.loc[0.5, "grid_faces_cut"] == "none"
    assert s.loc[0.9, "grid_faces_cut"] == "x_max"  # not x_min: one step beyond it, X = 0, is the wall


def test_the_api_sweep_stays_a_function_after_the_engine_is_imported():
    """``clio_reach.sweep`` is the API function: no submodule of that name may shadow it once the
    sweep engine has been imported (a second call in a notebook failed: 'module' not callable)."""
    import clio_reach
    import clio_reach.sweeps.runner  # noqa: F401 - imports the chains and the store
    from clio_reach import api

    assert clio_reach.sweep is api.sweep and callable(clio_reach.sweep)


def test_the_solver_source_hash_covers_every_module_that_decides_a_row():
    """A dataset resumed by other solver code is flagged by its solver-source hash: every module
    of the physics and of one jump must be in it (the compiled replay and the reach bound were
    missing: a change of either could change verdicts unflagged).  plan_check only checks plan
    files; compiled gives IPOPT and fatrop the same NLP functions as C (tests/test_compiled.py,
    tests/test_fatrop.py)."""
    from clio_reach.sweeps.provenance import PACKAGE_DIR, SOLVER_FILES

    modules = {f"{sub}/{p.name}" for sub in ("physics", "jump") for p in (PACKAGE_DIR / sub).glob("*.py")
               if p.name != "__init__.py"}
    assert modules - set(SOLVER_FILES) == {"jump/plan_check.py", "jump/compiled.py"}
    assert all((PACKAGE_DIR / name).is_file() for name in SOLVER_FILES)
