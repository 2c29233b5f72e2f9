"""The Parquet store: atomic part files, resume keys, config guard, lock, corrupt files."""

from __future__ import annotations

import json
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from clio_reach.errors import InputError
from clio_reach.sweeps.store import (COLUMN_NAMES, COLUMNS, LOCK_FILE, METADATA_FILE, STATUSES,
                              StoreWarning, SweepStore, dataset_metadata, load_warm_starts,
                              load_results, target_key)

H1, H2 = "1111aaaa2222bbbb", "3333cccc4444dddd"
TOML = 'name = "tiny"\n[grid]\nx = [0.377, 0.754]\n'

SPEC_COLUMNS = [
    "mu", "x_m", "y_m", "z_m", "status", "reason", "solver_status", "iterations", "attempts",
    "warm_start", "solve_time_s", "tf_s", "fun_N", "fut_N", "kf_J", "winch_energy_J",
    "winch_motor_J", "winch_brake_J", "winch_effort", "final_error_m", "miss_distance_m",
    "min_clearance_m", "plan_source", "miss_source", "fr_N", "impulse_model", "tth_s", "mass_kg", "p0_m", "normal", "tangent",
    "mirrored", "config_hash", "clio_reach_version", "casadi_version",
    "fub_N", "push_frame", "fr_ropes_N", "winch_energy_ropes_J", "winch_motor_ropes_J",
    "winch_brake_ropes_J", "winch_effort_ropes",
    "patch_m", "land_x_m", "land_y_m", "land_z_m", "refine_level", "t_controls_s",
    "p0_x_m", "p0_y_m", "p0_z_m",
]


def row(mu, x, y, z, status="reachable", **kw):
    return {"mu": mu, "x_m": x, "y_m": y, "z_m": z, "status": status, **kw}


def grid_rows(mu, xs, ys=(0.0,), z=-8.0, **kw):
    return [row(mu, x, y, z, **kw) for x in xs for y in ys]


def store(root, h=H1, **kw):
    return SweepStore(root, h, TOML, "tiny", **kw)


def listing(root):
    return sorted(str(p.relative_to(root)) for p in Path(root).rglob("*"))


def run_child(code, *args, **kw):
    """Start a Python child running ``code`` (dedented) with ``args`` in sys.argv[1:]."""
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code), *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def wait_for_line(proc, expected, timeout=15.0):
    """Read the child's stdout until a line equal to ``expected``; fail on EOF or timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            proc.wait(5)
            pytest.fail(f"child ended before {expected!r}: {proc.stderr.read()}")
        if line.strip() == expected:
            return
    pytest.fail(f"timeout waiting for {expected!r}")


def kill(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    proc.stdout.close()
    proc.stderr.close()


# --------------------------------------------------------------------------- schema and keys

def test_columns_are_the_specified_ones_in_order():
    assert [n for n, _ in COLUMNS] == SPEC_COLUMNS == COLUMN_NAMES
    types = dict(COLUMNS)
    for name in ("fr_N", "p0_m", "normal", "tangent"):
        assert str(types[name]) == "list<item: double>"
    assert str(types["mirrored"]) == "bool"
    assert str(types["iterations"]) == "int64" and str(types["status"]) == "string"


def test_target_key_rounds_to_micro_and_rejects_non_finite():
    assert target_key(0.7, 0.1 + 0.2, -0.0, -8) == target_key(0.7, 0.3, 0.0, -8.0)
    assert target_key(0.7, 0.3, 0, -8) != target_key(0.7, 0.30001, 0, -8)
    assert target_key(0.7, 1.0000004, 0, -8) == target_key(0.7, 1.0, 0, -8)
    with pytest.raises(ValueError):
        target_key(math.nan, 0, 0, 0)
    with pytest.raises(ValueError):
        target_key(0.7, math.inf, 0, 0)


# --------------------------------------------------------------------------- writing and reading

def test_round_trip_of_all_column_kinds_and_partition_layout(tmp_path):
    root = tmp_path / "out"
    s = store(root)
    full = row(0.7, 0.377, 0.25, -9.0, reason="", solver_status="Solve_Succeeded",
               iterations=np.int64(42), attempts=2, warm_start="neighbour(0.377,0,-8)",
               solve_time_s=0.125, tf_s=1.5, fun_N=-12.5, fut_N=3.25, kf_J=7.0,
               winch_energy_J=1.0, winch_motor_J=2.0, winch_brake_J=-1.0, winch_effort=4.0,
               final_error_m=1e-4, miss_distance_m=0.0, min_clearance_m=0.02,
               fr_N=np.array([-1.0, -2.5, 0.0, -3.0]), impulse_model="dirac", tth_s=0.2,
               mass_kg=20.0, p0_m=[0.24, 0.0, -8.0], normal=(1.0, 0.0, 0.0),
               tangent=[0.0, 1.0, 0.0], mirrored=np.bool_(True))
    sparse = row(1.0, 0.754, -0.25, -10.0, status="excluded", reason="behind the wall",
                 fr_N=[], iterations=math.nan)
    with s.lock():
        written = s.append([sparse, full])
    assert [p.parent.name for p in written] == ["mu_0.7", "mu_1.0"]
    assert all(p.parent.parent == root and p.suffix == ".parquet" for p in written)
    # mu is kept inside each file; the dataset metadata is in every file's schema
    for p in written:
        t = pq.read_table(p)
        assert "mu" in t.column_names
        meta = json.loads(t.schema.metadata[b"clio_reach"])
        assert meta["config_hash"] == H1 and meta["config_toml"] == TOML

    df = load_results(root)
    assert list(df.columns) == SPEC_COLUMNS
    assert df["mu"].tolist() == [0.7, 1.0]  # sorted by mu
    a, b = df.iloc[0], df.iloc[1]
    assert list(a["fr_N"]) == [-1.0, -2.5, 0.0, -3.0]
    assert list(a["p0_m"]) == [0.24, 0.0, -8.0] and list(a["normal"]) == [1.0, 0.0, 0.0]
    assert a["iterations"] == 42 and a["attempts"] == 2 and a["mirrored"] is np.True_
    assert a["warm_start"] == "neighbour(0.377,0,-8)" and a["reason"] == ""
    assert a["fun_N"] == -12.5 and a["final_error_m"] == 1e-4
    # missing columns are nulls; provenance is filled in
    assert list(b["fr_N"]) == [] and b["p0_m"] is None and pd.isna(b["mirrored"])
    assert pd.isna(b["iterations"]) and math.isnan(b["tf_s"]) and pd.isna(b["solver_status"])
    assert b["status"] == "excluded" and b["reason"] == "behind the wall"
    assert set(df["config_hash"]) == {H1}
    assert set(df["clio_reach_version"]) == {__import__("clio_reach").__version__}
    assert df["casadi_version"].notna().all()
    assert str(df["iterations"].dtype) == "Int64" and str(df["mirrored"].dtype) == "boolean"
    # generic readers see one float mu column
    generic = pd.read_parquet(root)
    assert sorted(generic["mu"]) == [0.7, 1.0] and len(generic) == 2
    assert str(generic["mu"].dtype) == "float64"
    md = dataset_metadata(root)
    assert md["config_hash"] == H1 and md["config_toml"] == TOML and md["config_name"] == "tiny"
    assert md["created"].endswith("+00:00")


def test_constructor_writes_nothing_and_lock_creates_folder_and_metadata(tmp_path):
    root = tmp_path / "a" / "b"
    s = store(root)
    assert not (tmp_path / "a").exists()
    assert s.done_keys() == set()
    with s.lock():
        assert (root / LOCK_FILE).exists()
        assert json.loads((root / LOCK_FILE).read_text())["pid"] == os.getpid()
        assert json.loads((root / METADATA_FILE).read_text())["config_hash"] == H1
    assert not (root / LOCK_FILE).exists()
    df = load_results(root)  # an empty dataset loads as an empty frame with every column
    assert len(df) == 0 and list(df.columns) == SPEC_COLUMNS


def test_append_validates_rows(tmp_path):
    s = store(tmp_path / "out")
    with pytest.raises(RuntimeError, match="lock"):
        s.append([row(0.7, 1, 0, -8)])
    with s.lock():
        bad = [
            ([row(0.7, 1, 0, -8, status="ok")], "status"),
            ([row(0.7, math.nan, 0, -8)], "x_m"),
            ([row(None, 1, 0, -8)], "mu"),
            ([row(0.7, 1, 0, -8, fr_N=[[1.0, 2.0]])], "fr_N"),
            ([row(0.7, 1, 0, -8, iterations=2.5)], "iterations"),
            ([row(0.7, 1, 0, -8, reason=3)], "reason"),
            ([row(0.7, 1, 0, -8, bogus=1)], "bogus"),
            ([row(0.7, 1, 0, -8, config_hash=H2)], "config_hash"),
            ([row(0.7, 1, 0, -8), row(0.7, 1.0000001, 0, -8)], "twice"),
        ]
        for rows, word in bad:
            with pytest.raises(ValueError, match=word):
                s.append(rows)
        assert s.append([]) == []
        assert s.append([row(0.7, 1, 0, -8, bogus=1)], extra="ignore")
    assert list(load_results(tmp_path / "out")["x_m"]) == [1.0]  # only the last one was written


def test_on_existing_error_skip_replace_and_last_written_wins(tmp_path):
    root = tmp_path / "out"
    with store(root).lock() as s:
        s.append([row(0.7, 1, 0, -8, status="unreachable"), row(0.7, 2, 0, -8, status="unreachable")])
        with pytest.raises(ValueError, match="already stored"):
            s.append([row(0.7, 1, 0, -8, status="reachable"), row(0.7, 3, 0, -8)])
        assert s.done_keys() == {target_key(0.7, 1, 0, -8), target_key(0.7, 2, 0, -8)}
        assert s.append([row(0.7, 1, 0, -8, status="reachable")], on_existing="skip") == []
    # the hole-filling pass of a later run replaces an unreachable row
    with store(root).lock() as s:
        s.append([row(0.7, 2, 0, -8, status="reachable", attempts=3)], on_existing="replace")
    df = load_results(root)
    assert df["status"].tolist() == ["unreachable", "reachable"] and df["x_m"].tolist() == [1.0, 2.0]
    assert df.attrs["duplicates_dropped"] == 1 and df["attempts"].iloc[1] == 3


def test_resume_keys_continue_across_stores(tmp_path):
    root = tmp_path / "out"
    first = grid_rows(0.7, [0.377, 0.754], ys=[0.0, 0.25]) + grid_rows(0.8, [0.377])
    with store(root).lock() as s:
        s.append(first[:3])
        s.append(first[3:])
    s2 = store(root)
    expected = {target_key(r["mu"], r["x_m"], r["y_m"], r["z_m"]) for r in first}
    assert s2.done_keys() == expected  # read from disk before the lock ...
    with s2.lock():
        assert s2.done_keys() == expected  # ... and under it
        todo = [r for r in grid_rows(0.7, [0.377, 0.754, 1.131], ys=[0.0, 0.25])
                if target_key(r["mu"], r["x_m"], r["y_m"], r["z_m"]) not in s2.done_keys()]
        assert len(todo) == 2
        s2.append(todo)
    df = load_results(root)
    assert len(df) == 7 and df.attrs["duplicates_dropped"] == 0
    seqs = sorted(int(p.name.split("-")[1]) for p in root.rglob("part-*.parquet"))
    assert seqs == list(range(len(seqs)))  # one numbering across runs: "last written" is defined


def test_timeout_and_error_rows_are_not_done_and_their_retry_wins(tmp_path):
    """A resumed sweep retries a key whose last written row is a timeout or an error."""
    root = tmp_path / "out"
    with store(root).lock() as s:
        s.append([row(0.7, 1, 0, -8, status="timeout"), row(0.7, 2, 0, -8, status="error"),
                  row(0.7, 3, 0, -8, status="unreachable"), row(0.7, 4, 0, -8, status="solver_failed")])
        assert len(s.done_keys()) == 4  # this run does not plan them twice
    s2 = store(root)
    assert s2.done_keys() == {target_key(0.7, 3, 0, -8), target_key(0.7, 4, 0, -8)}
    with s2.lock():
        s2.append([row(0.7, 1, 0, -8, status="reachable"), row(0.7, 2, 0, -8, status="error")])
        assert target_key(0.7, 1, 0, -8) in s2.done_keys()
    assert target_key(0.7, 2, 0, -8) not in store(root).done_keys()  # errored again: still to do
    df = load_results(root)
    assert df["status"].tolist() == ["reachable", "error", "unreachable", "solver_failed"]


@pytest.mark.parametrize("old, reason, miss, new", [
    ("unverified", "replay lands 0.02 m from the target", 0.0, "solver_failed"),
    ("failed", "time limit 2 s reached; ", math.nan, "timeout"),
    ("failed", "out of reach: the best plan misses the target by 0.3 m", 0.3, "unreachable"),
    ("failed", "solver: Infeasible_Problem_Detected", 0.0004, "solver_failed"),
    ("failed", "screening failed", math.nan, "solver_failed"),
    ("reachable", "", 0.0, "reachable"),
])
def test_rows_of_the_old_vocabulary_are_read_in_the_new_one(tmp_path, old, reason, miss, new):
    """A dataset written before the status split (failed / unverified) reads with the rule of
    clio_reach.status.from_legacy (the tolerance is the dataset config's verify_tol_m)."""
    root = tmp_path / "out"
    with store(root).lock() as s:
        (part,) = s.append([row(0.7, 1, 0, -8, status="reachable", reason=reason, miss_distance_m=miss)])
    t = pq.read_table(part)
    t = t.set_column(t.schema.get_field_index("status"), "status", pa.array([old], pa.string()))
    pq.write_table(t, part)  # schema metadata kept: a valid old part file
    df = load_results(root)
    assert df["status"].tolist() == [new]


def _warm_rows(mu, xs, **kw):
    return [row(mu, x, 0.0, -8.0, sol_w=[x, 1.0, 2.0], sol_lam_x=[0.5] * 3, sol_lam_g=[0.25], **kw)
            for x in xs]


@pytest.mark.parametrize("reader", ["pandas", "pyarrow", "duckdb"])
def test_generic_readers_open_the_dataset_with_mu_a_float_column(tmp_path, reader):
    """pandas, pyarrow (hive partitioning) and DuckDB (a test dependency) read the result rows,
    mu a float column, and never the warm starts or the metadata."""
    root = tmp_path / "out"
    with store(root).lock() as s:
        s.append(_warm_rows(0.7, [1.0, 2.0]) + grid_rows(1.0, [1.0], status="unreachable"))
    if reader == "pandas":
        df = pd.read_parquet(root)
    elif reader == "pyarrow":
        import pyarrow.dataset as ds
        df = ds.dataset(root, partitioning="hive").to_table().to_pandas()
    else:
        import duckdb
        df = duckdb.sql(f"select * from read_parquet('{root}/**/*.parquet', hive_partitioning=true)").df()
    assert sorted(df["mu"].tolist()) == [0.7, 0.7, 1.0] and str(df["mu"].dtype) == "float64"
    assert not {"sol_w", "sol_lam_x", "sol_lam_g"} & set(df.columns)
    assert sorted(df["status"]) == ["reachable", "reachable", "unreachable"]


def test_warm_starts_are_kept_beside_the_results_and_read_by_key(tmp_path):
    root = tmp_path / "out"
    with store(root).lock() as s:
        s.append(_warm_rows(0.7, [1.0, 2.0]))
        s.append([row(0.7, 3.0, 0.0, -8.0, status="unreachable")])
    warm = load_warm_starts(root, 0.7, H1)
    assert sorted(warm) == [(1.0, 0.0, -8.0), (2.0, 0.0, -8.0)]
    w, lx, lg = warm[(2.0, 0.0, -8.0)]
    assert list(w) == [2.0, 1.0, 2.0] and list(lx) == [0.5] * 3 and list(lg) == [0.25]
    assert load_warm_starts(root, 0.7, H2) == {}  # another config's warm starts are not used
    assert load_warm_starts(root, 0.8, H1) == {}
    assert "sol_w" not in load_results(root).columns


def test_compaction_merges_a_mu_into_one_file_and_keeps_resume_and_last_written(tmp_path):
    root = tmp_path / "out"
    with store(root).lock() as s:
        for x in (1.0, 2.0, 3.0):
            s.append(_warm_rows(0.7, [x]) + grid_rows(0.8, [x]))
        s.append([row(0.7, 2.0, 0.0, -8.0, status="reachable", attempts=7)], on_existing="replace")
        before = load_results(root)
        assert s.compact(0.7) == (4, 1)
    assert len(list((root / "mu_0.7").glob("part-*.parquet"))) == 1
    assert len(list((root / "mu_0.8").glob("part-*.parquet"))) == 3  # not compacted
    assert len(list((root / "_warm" / "mu_0.7").glob("warm-*.arrow"))) == 1
    after = load_results(root)
    pd.testing.assert_frame_equal(after, before)
    assert int(after[(after["mu"] == 0.7) & (after["x_m"] == 2.0)]["attempts"].iloc[0]) == 7
    assert sorted(load_warm_starts(root, 0.7, H1)) == [(1.0, 0.0, -8.0), (2.0, 0.0, -8.0), (3.0, 0.0, -8.0)]
    # resume: the keys are the same, and a new file continues the numbering
    s2 = store(root)
    assert s2.done_keys() == {target_key(r.mu, r.x_m, r.y_m, r.z_m) for r in after.itertuples()}
    with s2.lock():
        s2.append(grid_rows(0.7, [4.0]))
        assert s2.compact(0.7) == (2, 1)
    assert len(load_results(root, mu=0.7)) == 4


def test_compaction_merges_its_own_files_from_memory_into_the_file_a_reader_would_merge(tmp_path, monkeypatch):
    """The files a store wrote under its lock are merged as written, not read back; the files of
    an earlier lock are read; the merged file is the one a compaction reading every file writes."""
    root, copy = tmp_path / "out", tmp_path / "copy"
    with store(root).lock() as s:  # an earlier sweep's file: on disk only
        s.append(grid_rows(0.7, [9.0], winch_energy_J=1.5, fr_N=[-10.0, -20.0]))
    with store(root).lock() as s:
        for x in (1.0, 2.0, 3.0):
            s.append(_warm_rows(0.7, [x], winch_energy_J=x, fr_N=[-x, -2 * x], reason=f"r{x}")
                     + [row(0.7, x, 1.0, -8.0, status="unreachable", miss_distance_m=0.1 * x)])
        s.append([row(0.7, 2.0, 0.0, -8.0, status="reachable", attempts=7)], on_existing="replace")
        shutil.copytree(root, copy)
        read = []
        real = pq.ParquetFile
        monkeypatch.setattr(pq, "ParquetFile", lambda p, *a, **k: read.append(Path(p).name) or real(p, *a, **k))
        assert s.compact(0.7) == (5, 1)
        monkeypatch.setattr(pq, "ParquetFile", real)
    assert len(read) == 1  # the earlier lock's file alone was read
    (copy / LOCK_FILE).unlink(missing_ok=True)  # copied while held: not a stale lock to report
    with store(copy).lock() as s:
        assert s.compact(0.7) == (5, 1)
    merged = [pq.read_table(next((r / "mu_0.7").glob("part-*.parquet"))) for r in (root, copy)]
    assert merged[0].equals(merged[1]) and merged[0].num_rows == 7
    pd.testing.assert_frame_equal(load_results(root), load_results(copy))
    assert int(load_results(root).query("x_m == 2.0 and y_m == 0.0")["attempts"].iloc[0]) == 7


def test_load_results_columns_mu_and_status(tmp_path):
    root = tmp_path / "out"
    with store(root).lock() as s:
        s.append(grid_rows(0.7, [1.0, 2.0], winch_energy_J=5.0)
                 + [row(0.7, 3.0, 0, -8, status="timeout"), row(1.0, 1.0, 0, -8, status="excluded")])
    df = load_results(root, columns=["winch_energy_J"], mu=0.7, status="reachable")
    assert list(df.columns) == ["mu", "x_m", "y_m", "z_m", "winch_energy_J"]
    assert df["x_m"].tolist() == [1.0, 2.0] and df["winch_energy_J"].tolist() == [5.0, 5.0]
    df = load_results(root, columns=["status"], status=["timeout", "excluded"])
    assert df["status"].tolist() == ["timeout", "excluded"]
    with pytest.raises(InputError, match="columns"):
        load_results(root, columns=["nope"])
    with pytest.raises(InputError, match="status"):
        load_results(root, status="failed")


def test_mu_filter(tmp_path):
    root = tmp_path / "out"
    with store(root).lock() as s:
        s.append(grid_rows(0.3, [1.0]) + grid_rows(0.7, [1.0, 2.0]) + grid_rows(1.0, [1.0]))
    assert load_results(root, mu=0.7)["x_m"].tolist() == [1.0, 2.0]
    assert load_results(root, mu=[0.3, 1.0])["mu"].tolist() == [0.3, 1.0]
    assert len(load_results(root, mu=0.5)) == 0


# --------------------------------------------------------------------------- bad output folders

def test_output_path_that_is_a_file(tmp_path):
    f = tmp_path / "results.txt"
    f.write_text("not a folder")
    with pytest.raises(InputError) as e:
        store(f)
    assert e.value.field == "--out" and "file" in str(e.value)
    with pytest.raises(InputError, match="is a file"):
        store(f / "sub")  # its parent cannot be created
    assert f.read_text() == "not a folder"


NOT_WRITABLE_CHILD = """
    import os, sys
    from clio_reach.errors import InputError
    from clio_reach.sweeps.store import SweepStore
    os.setgid(65534); os.setuid(65534)      # drop root: root may write anywhere
    for root in sys.argv[1:]:
        try:
            SweepStore(root, "h", "", "c")
            print("accepted", root)
        except InputError as exc:
            print("refused", exc.field, exc)
"""


def test_output_folder_not_writable(tmp_path):
    ro = Path(tempfile.mkdtemp(prefix="clio-ro-"))
    try:
        ro.chmod(0o555)
        targets = [ro, ro / "new" / "out"]
        if os.geteuid() == 0:
            p = subprocess.run([sys.executable, "-c", textwrap.dedent(NOT_WRITABLE_CHILD),
                                *map(str, targets)], capture_output=True, text=True, timeout=30)
            lines = p.stdout.splitlines()
            assert len(lines) == 2, p.stderr
            assert all(line.startswith("refused --out") and "write" in line for line in lines)
        else:
            for t in targets:
                with pytest.raises(InputError, match="write"):
                    store(t)
        assert listing(ro) == []
    finally:
        ro.chmod(0o755)
        shutil.rmtree(ro)


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs Linux /proc")
def test_output_folder_that_cannot_be_created():
    with pytest.raises(InputError) as e:
        s = store("/proc/clio-reach-test/out")
        with s.lock():
            pass
    assert e.value.field == "--out"


def test_refuses_another_configs_folder_unless_fresh(tmp_path):
    root = tmp_path / "out"
    with store(root, H1).lock() as s:
        s.append(grid_rows(0.7, [1.0, 2.0]))
    (root / "notes.txt").write_text("mine")
    (root / "mu_0.7" / "keep.txt").write_text("mine too")
    before = listing(root)
    with pytest.raises(InputError) as e:
        store(root, H2)
    msg = str(e.value)
    assert e.value.field == "--out" and "--fresh" in msg and H1 in msg and H2 in msg
    assert listing(root) == before  # nothing written or deleted

    s = store(root, H2, fresh=True)
    assert listing(root) == before and s.done_keys() == set()  # deletes only under the lock
    with s.lock():
        assert s.done_keys() == set()
        s.append(grid_rows(0.7, [3.0]))
    with s.lock():  # fresh applies once: the rows of the first session stay
        assert s.done_keys() == {target_key(0.7, 3.0, 0.0, -8.0)}
    assert (root / "notes.txt").read_text() == "mine"
    assert (root / "mu_0.7" / "keep.txt").read_text() == "mine too"
    assert dataset_metadata(root)["config_hash"] == H2
    with pytest.warns(StoreWarning, match="keep.txt: not a part file"):
        df = load_results(root)
    assert df["x_m"].tolist() == [3.0] and set(df["config_hash"]) == {H2}
    assert df.attrs["skipped_files"] == [(str(root / "mu_0.7" / "keep.txt"),
                                          "not a part file of this store; ignored")]


def test_refuses_a_folder_of_foreign_files_even_with_fresh(tmp_path):
    root = tmp_path / "thesis"
    root.mkdir()
    (root / "chapter1.tex").write_text("x")
    for fresh in (False, True):
        with pytest.raises(InputError, match="not made by clio-reach"):
            store(root, fresh=fresh)
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / ".gitkeep").write_text("")
    with store(empty).lock() as s:  # hidden files do not count
        s.append(grid_rows(0.7, [1.0]))
    assert len(load_results(empty)) == 1


def test_lost_metadata_file_is_recovered_from_the_part_files(tmp_path):
    root = tmp_path / "out"
    with store(root).lock() as s:
        s.append(grid_rows(0.7, [1.0]))
    created = dataset_metadata(root)["created"]
    (root / METADATA_FILE).unlink()
    with pytest.raises(InputError, match=H1):
        store(root, H2)  # still recognised as H1's dataset
    with pytest.warns(StoreWarning, match=f"{METADATA_FILE}: missing"):
        assert dataset_metadata(root)["config_hash"] == H1
    with store(root).lock():
        pass
    assert json.loads((root / METADATA_FILE).read_text())["created"] == created


def test_not_a_dataset_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_results(tmp_path / "nope")
    (tmp_path / "plain").mkdir()
    with pytest.raises(InputError, match="clio-reach"):
        load_results(tmp_path / "plain")
    with pytest.raises(InputError):
        dataset_metadata(tmp_path / "plain")


# --------------------------------------------------------------------------- lock

LOCK_HOLDER = """
    import sys, time
    from clio_reach.sweeps.store import SweepStore
    with SweepStore(sys.argv[1], sys.argv[2], "", "tiny").lock():
        print("locked", flush=True)
        time.sleep(60)
"""


def test_lock_held_by_a_live_process_refuses_then_is_taken_over_when_it_dies(tmp_path):
    root = tmp_path / "out"
    holder = run_child(LOCK_HOLDER, root, H1)
    try:
        wait_for_line(holder, "locked")
        with pytest.raises(InputError) as e:
            with store(root).lock():
                pass
        msg = str(e.value)
        assert e.value.field == "--out" and f"pid {holder.pid}" in msg and "another sweep" in msg
        assert json.loads((root / LOCK_FILE).read_text())["pid"] == holder.pid  # left alone
    finally:
        kill(holder)  # SIGKILL: the lock file stays behind
    assert json.loads((root / LOCK_FILE).read_text())["pid"] == holder.pid
    s = store(root)
    with pytest.warns(StoreWarning, match=rf"stale lock.*pid {holder.pid} is not running"):
        with s.lock():
            assert json.loads((root / LOCK_FILE).read_text())["pid"] == os.getpid()
    assert s.stale_lock["pid"] == holder.pid
    assert not (root / LOCK_FILE).exists()


def test_stale_lock_file_of_a_dead_pid_is_reported_and_taken_over(tmp_path):
    root = tmp_path / "out"
    with store(root).lock():
        pass
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (root / LOCK_FILE).write_text(json.dumps({"pid": dead.pid, "host": os.uname().nodename,
                                              "started": "2026-01-01T00:00:00+00:00"}))
    s = store(root)
    with pytest.warns(StoreWarning, match=rf"pid {dead.pid} is not running") as rec:
        with s.lock():
            s.append(grid_rows(0.7, [1.0]))
    assert str(root / LOCK_FILE) in str(rec[0].message)
    assert len(load_results(root)) == 1


def test_second_store_in_the_same_process_is_refused(tmp_path):
    root = tmp_path / "out"
    a = store(root)
    with a.lock():
        with pytest.raises(InputError, match=f"pid {os.getpid()}"):
            with store(root).lock():
                pass
        with pytest.raises(RuntimeError):
            with a.lock():
                pass
        a.append(grid_rows(0.7, [1.0]))  # the refused attempts did not break the holder's lock
        assert json.loads((root / LOCK_FILE).read_text())["pid"] == os.getpid()
    with pytest.raises(RuntimeError):
        a.append(grid_rows(0.7, [2.0]))


# --------------------------------------------------------------------------- crashes and corruption

KILLED_MID_WRITE = """
    import os, sys, time
    from clio_reach.sweeps.store import SweepStore
    real_fsync = os.fsync
    hang = False
    def fsync(fd):
        # hang after a part file's bytes are written, before the rename: then we get SIGKILL
        if hang and "/.part-" in os.readlink(f"/proc/self/fd/{fd}"):
            print("writing", flush=True)
            time.sleep(60)
        real_fsync(fd)
    os.fsync = fsync
    s = SweepStore(sys.argv[1], sys.argv[2], "", "tiny")
    with s.lock():
        s.append([dict(mu=0.7, x_m=1.0, y_m=0.0, z_m=-8.0, status="reachable")])
        hang = True
        s.append([dict(mu=0.7, x_m=float(i), y_m=0.0, z_m=-9.0, status="unreachable",
                       fr_N=[0.5] * 200) for i in range(2, 500)])
"""


@pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="needs Linux /proc")
def test_write_killed_before_rename_leaves_no_partial_data(tmp_path):
    root = tmp_path / "out"
    child = run_child(KILLED_MID_WRITE, root, H1)
    try:
        wait_for_line(child, "writing")
    finally:
        kill(child)
    temps = list((root / "mu_0.7").glob(".part-*.tmp"))
    assert len(temps) == 1 and temps[0].stat().st_size > 1000  # bytes were really written
    assert len(list(root.rglob("part-*.parquet"))) == 1  # only the first, complete, file
    with pytest.warns(StoreWarning, match=temps[0].name):
        df = load_results(root)
    assert df["x_m"].tolist() == [1.0]
    assert [p for p, _ in df.attrs["skipped_files"]] == [str(temps[0])]
    s = store(root)
    with pytest.warns(StoreWarning, match="stale lock"):
        with s.lock():  # the next writer removes the leftover and resumes from complete files
            assert s.done_keys() == {target_key(0.7, 1.0, 0.0, -8.0)}
            assert not temps[0].exists()


APPENDER = """
    import sys
    from clio_reach.sweeps.store import SweepStore
    s = SweepStore(sys.argv[1], sys.argv[2], "", "tiny")
    with s.lock():
        done = s.done_keys()
        for b in range(int(sys.argv[3])):
            rows = [dict(mu=0.7, x_m=float(b), y_m=float(j), z_m=-8.0, status="reachable",
                         attempts=b, fr_N=[float(b)] * 30) for j in range(5)]
            s.append([r for r in rows if (0.7, float(b), float(r["y_m"]), -8.0) not in done])
            print(b, flush=True)
"""


@pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("seed", [1, 2])
def test_sigkill_at_a_random_moment_then_resume_gives_exactly_the_full_dataset(tmp_path, seed):
    rnd = random.Random(seed)
    root = tmp_path / "out"
    n = 60
    child = run_child(APPENDER, root, H1, n)
    try:
        wait_for_line(child, str(rnd.randrange(0, 20)))
        time.sleep(rnd.uniform(0.0, 0.02))
    finally:
        kill(child)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StoreWarning)
        df = load_results(root)
    # only temporary files may be skipped, and every batch is either all there or absent
    assert all(Path(p).name.startswith(".part-") for p, _ in df.attrs["skipped_files"])
    per_batch = df.groupby("x_m").size()
    assert (per_batch == 5).all()
    assert per_batch.index.tolist() == [float(b) for b in range(len(per_batch))]
    assert 0 < len(per_batch) < n
    # the same command again finishes the job
    again = run_child(APPENDER, root, H1, n)
    out, err = again.communicate(timeout=60)
    assert again.returncode == 0, err
    df = load_results(root)
    assert len(df) == 5 * n and df.attrs["duplicates_dropped"] == 0
    assert df.attrs["skipped_files"] == []
    assert df.groupby("x_m")["attempts"].first().tolist() == list(range(n))


def test_truncated_parquet_file_is_reported_by_name_and_skipped(tmp_path):
    root = tmp_path / "out"
    with store(root).lock() as s:
        (good,) = s.append(grid_rows(0.7, [1.0, 2.0]))
        (bad,) = s.append(grid_rows(0.7, [3.0, 4.0]))
        (zeroed,) = s.append(grid_rows(0.8, [1.0]))
    data = bad.read_bytes()
    bad.write_bytes(data[: len(data) // 2])  # a full disk cut it short
    zeroed.write_bytes(b"\0" * len(zeroed.read_bytes()))
    with pytest.warns(StoreWarning) as rec:
        df = load_results(root)
    messages = " ".join(str(w.message) for w in rec)
    assert bad.name in messages and zeroed.name in messages and "truncated" in messages
    assert df["x_m"].tolist() == [1.0, 2.0] and set(df["mu"]) == {0.7}
    assert sorted(p for p, _ in df.attrs["skipped_files"]) == sorted([str(bad), str(zeroed)])
    s2 = store(root)
    with pytest.warns(StoreWarning) as rec:
        with s2.lock():  # their targets are not done: resume solves them again
            assert s2.done_keys() == {target_key(0.7, 1.0, 0.0, -8.0),
                                      target_key(0.7, 2.0, 0.0, -8.0)}
            s2.append(grid_rows(0.7, [3.0, 4.0]) + grid_rows(0.8, [1.0]))
    messages = " ".join(str(w.message) for w in rec)
    assert bad.name in messages and zeroed.name in messages and "not done" in messages
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StoreWarning)
        assert len(load_results(root)) == 5


def test_file_of_another_config_is_not_mixed_in(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    with store(a, H1).lock() as s:
        s.append(grid_rows(0.7, [1.0]))
    with store(b, H2).lock() as s:
        (foreign,) = s.append(grid_rows(0.7, [9.0]))
    copied = a / "mu_0.7" / ("part-99999999-1-abcdef.parquet")
    shutil.copy(foreign, copied)
    with pytest.warns(StoreWarning, match="another config"):
        df = load_results(a)
    assert df["x_m"].tolist() == [1.0] and df.attrs["skipped_files"][0][0] == str(copied)


# --------------------------------------------------------------------------- property

_num = st.none() | st.floats(allow_nan=True, allow_infinity=True)
_txt = st.none() | st.text(max_size=8)
_lst = st.none() | st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=6)
_optional = {
    "reason": _txt, "solver_status": _txt, "warm_start": _txt, "impulse_model": _txt,
    "iterations": st.none() | st.integers(-2**63, 2**63 - 1),
    "attempts": st.none() | st.integers(0, 100),
    "solve_time_s": _num, "tf_s": _num, "fun_N": _num, "miss_distance_m": _num,
    "fr_N": _lst, "p0_m": _lst, "normal": _lst, "mirrored": st.none() | st.booleans(),
}
_rows = st.fixed_dictionaries(
    {"mu": st.sampled_from([0.3, 0.7, 1.0]),
     "x_m": st.integers(1, 3).map(lambda i: 0.377 * i),
     "y_m": st.integers(-2, 2).map(lambda i: 0.25 * i),
     "z_m": st.integers(-10, -8).map(float),
     "status": st.sampled_from(STATUSES)},
    optional=_optional)


def _key(r):
    return target_key(r["mu"], r["x_m"], r["y_m"], r["z_m"])


def _norm(v):
    """Compare stored and loaded values: every kind of null is None, NaN == NaN."""
    if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
        return None
    if isinstance(v, (list, tuple, np.ndarray)):
        return tuple("nan" if math.isnan(c) else float(c) for c in v)
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    return v


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batches=st.lists(st.lists(_rows, max_size=6, unique_by=_key), min_size=1, max_size=4),
       split=st.integers(0, 4))
def test_property_append_then_load_round_trips_last_written_rows(batches, split):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "out"
        expected = {}
        for session in (batches[:split], batches[split:]):  # two runs: a resume in between
            with store(root).lock() as s:
                for batch in session:
                    written = s.append(batch, on_existing="replace")
                    assert len(written) == len({r["mu"] for r in batch})
                    expected.update({_key(r): r for r in batch})
        df = load_results(root)
        assert len(df) == len(expected)
        assert df.attrs["skipped_files"] == []
        assert list(df.columns) == SPEC_COLUMNS
        loaded_keys = [target_key(*k) for k in df[["mu", "x_m", "y_m", "z_m"]].itertuples(index=False)]
        assert loaded_keys == sorted(expected)  # sorted by (mu, x, y, z), one row per key
        for k, (_, got) in zip(loaded_keys, df.iterrows()):
            want = expected[k]
            for name in SPEC_COLUMNS:
                if name in ("config_hash", "clio_reach_version", "casadi_version"):
                    continue
                assert _norm(got[name]) == _norm(want.get(name)), (name, got[name], want.get(name))
        assert store(root).done_keys() == {k for k, r in expected.items()
                                           if r["status"] not in ("timeout", "error")}


# --------------------------------------------------------------------------- bad part files (issue 13.3)

def _with_column(t, name, values, typ=None):
    arr = pa.array(values, typ or t.schema.field(name).type)
    return t.set_column(t.schema.get_field_index(name), pa.field(name, arr.type), arr)


BAD_PARTS = {
    "null mu": lambda t: _with_column(t, "mu", [None, 0.7]),
    "NaN x_m": lambda t: _with_column(t, "x_m", [math.nan, 2.0]),
    "infinite z_m": lambda t: _with_column(t, "z_m", [-8.0, -math.inf]),
    "null status": lambda t: _with_column(t, "status", [None, "reachable"]),
    "unknown status": lambda t: _with_column(t, "status", ["bogus", "reachable"]),
    "no status column": lambda t: t.drop_columns(["status"]),
    "no y_m column": lambda t: t.drop_columns(["y_m"]),
    "x_m of another type": lambda t: _with_column(t, "x_m", ["a", "b"], pa.string()),
    "only foreign columns": lambda t: pa.table({"foo": [1, 2]}).replace_schema_metadata(t.schema.metadata),
}


@pytest.mark.parametrize("case", sorted(BAD_PARTS))
def test_a_part_file_with_bad_rows_is_skipped_named_and_never_counted(tmp_path, case):
    """A part file with valid clio-reach metadata but a null / NaN / infinite key, a bad status
    or another schema: summary, load_results and a resumed store skip it, name it in a warning,
    and never count its rows."""
    root = tmp_path / "out"
    with store(root).lock() as s:
        s.append(grid_rows(0.7, [5.0, 6.0]))
        (good,) = s.append(grid_rows(0.7, [1.0, 2.0]))
    t = pq.read_table(good)
    bad = good.with_name("part-00000099-1-abcdef.parquet")
    pq.write_table(BAD_PARTS[case](t).replace_schema_metadata(t.schema.metadata), bad)
    good.unlink()
    with pytest.warns(StoreWarning, match=bad.name):
        df = load_results(root)
    assert df["x_m"].tolist() == [5.0, 6.0]
    assert [Path(p).name for p, _ in df.attrs["skipped_files"]] == [bad.name]
    with pytest.warns(StoreWarning, match=bad.name):
        df = load_results(root, columns=["status"])
    assert len(df) == 2
    s2 = store(root)
    assert s2.done_keys() == {target_key(0.7, 5.0, 0, -8), target_key(0.7, 6.0, 0, -8)}
    with pytest.warns(StoreWarning, match=bad.name), s2.lock():
        assert len(s2.done_keys()) == 2  # its targets will be solved again
        s2.append(grid_rows(0.7, [1.0, 2.0]))
        s2.compact(0.7)  # the bad file is left alone, the good ones merged
    assert bad.exists()
    from click.testing import CliRunner

    from clio_reach.cli import main
    res = CliRunner().invoke(main, ["summary", str(root), "--format", "csv", "--no-provenance"])
    assert res.exit_code == 0, res.output
    assert "Traceback" not in res.output and bad.name in res.stderr
    assert res.stdout.splitlines()[1].split(",")[1] == "4"  # targets: the good rows only


def test_a_compaction_stopped_before_the_old_files_are_removed_loses_nothing(tmp_path, monkeypatch):
    """The merged file is written (atomically, with the next sequence number) before the files
    it replaces are removed: a crash in between leaves duplicates that readers resolve to the
    same rows, and the next compaction removes them."""
    root = tmp_path / "out"
    with store(root).lock() as s:
        for x in (1.0, 2.0, 3.0):
            s.append(_warm_rows(0.7, [x]))
        s.append([row(0.7, 1.0, 0.0, -8.0, status="reachable", attempts=5)], on_existing="replace")
        before = load_results(root)

        def crash(self, *a, **k):
            raise KeyboardInterrupt("killed during compaction")
        monkeypatch.setattr(Path, "unlink", crash)
        with pytest.raises(KeyboardInterrupt):
            s.compact(0.7)
        monkeypatch.undo()
    assert len(list((root / "mu_0.7").glob("part-*.parquet"))) == 5  # 4 old + the merged one
    pd.testing.assert_frame_equal(load_results(root), before)
    assert store(root).done_keys() == {target_key(0.7, x, 0.0, -8.0) for x in (1.0, 2.0, 3.0)}
    with store(root).lock() as s:
        assert s.compact(0.7) == (5, 1)
    pd.testing.assert_frame_equal(load_results(root), before)
    assert int(load_results(root).loc[lambda d: d["x_m"] == 1.0, "attempts"].iloc[0]) == 5


def test_the_warm_start_reader_cuts_each_plan_from_its_list_column_as_the_per_float_conversion_did():
    """``_float_lists``: a plan's floats cut from the column's values at once give the arrays the
    per-float conversion gave, across chunks, with null entries (a plan without multipliers)
    and empty lists kept as they were."""
    import pyarrow as pa

    from clio_reach.sweeps.dataset import _float_lists

    typ = pa.list_(pa.float64())
    col = pa.chunked_array([pa.array([[1.0, 2.5], None, [], [3.0, None]], typ),
                            pa.array([[4.0, 5.0, 6.0], None], typ)])
    got = _float_lists(col)
    want = [None if v is None else np.asarray(v, float) for v in col.to_pylist()]
    assert len(got) == len(want) == 6
    for g, w in zip(got, want):
        assert (g is None) == (w is None)
        if w is not None:
            assert g.dtype == np.float64 and g.shape == w.shape and np.array_equal(g, w, equal_nan=True)
    assert _float_lists(pa.chunked_array([], typ)) == []
