"""Hostile input and faults, one group each (issue 33): a sweep killed while its pool starts,
duplicated warnings, the jump length of several ropes, SIGTERM / SIGINT during grow, refine and
study runs, a disk filling up (during compaction, during a grow round), two processes compiling
the same NLP at once.  Each ends with exit 2 and one line, or its documented exit code (1: a
write failed, 128 + signal: interrupted), and nothing is lost.  The moments are waited for, never
timed: the `hang-once` fault's marker says when a worker holds a target of the phase, and which
one.  Workers killed or stopped during these runs: tests/test_hostile_workers.py; hostile height
maps: tests/test_wall.py; more faults: tests/test_faults.py; fuzzed configs: tests/test_fuzz.py."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from .conftest import alarm
from .test_faults import CLI, _procs, write_config

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")


@pytest.fixture(autouse=True)
def time_bound():
    """No test here may hang the suite: 240 s each at most (SIGALRM)."""
    with alarm(240, "test_hostile"):
        yield


# --- orphans: the client killed while its pool starts -----------------------------------------

# Run by every Python process of a sweep (PYTHONPATH): a loky worker whose --process-name is in
# CLIO_REACH_TEST_SLOW_START ("LokyProcess-2=4") sleeps that long [s] before anything else, so
# that a kill lands, for certain, before that worker could watch its client.  Nothing else changes.
SLOW_START = """
import os, time
_spec = dict(kv.split("=") for kv in os.environ.get("CLIO_REACH_TEST_SLOW_START", "").split(",") if kv)
_argv = open("/proc/self/cmdline", "rb").read().split(b"\\0")
for _name, _s in _spec.items():
    if _name.encode() in _argv:
        time.sleep(float(_s))
"""


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _threads(pid: int) -> int:
    try:
        return len(os.listdir(f"/proc/{pid}/task"))
    except OSError:
        return 0


def _descendants(pgid: int, client: int) -> list[int]:
    """The live processes of the sweep's process group (its session), the client excluded."""
    return [p for p, state, _, group in _procs() if group == pgid and p != client and state != "Z"]


def _workers(pgid, client):
    return {p: _cmdline(p) for p in _descendants(pgid, client) if "LokyProcess" in _cmdline(p)}


MOMENTS = {
    # the client's first child (a resource tracker, or a worker just forked): no task yet
    "first child": ("", lambda g, c: bool(_descendants(g, c))),
    # both workers started, neither has run its initializer (each sleeps 4 s first)
    "workers starting": ("LokyProcess-1=4,LokyProcess-2=4", lambda g, c: len(_workers(g, c)) >= 2),
    # one worker up and watching (a 2nd thread: its watch), the other one still starting
    "one worker up": ("LokyProcess-2=6", lambda g, c: any(
        "LokyProcess-1 " in cmd and _threads(p) >= 2 for p, cmd in _workers(g, c).items())),
}


@pytest.mark.parametrize("moment", list(MOMENTS))
def test_a_sweep_killed_while_its_pool_starts_leaves_no_process_behind(tmp_path, moment):
    """SIGKILL of the sweep at a moment of its pool's start-up, the dead client left unreaped (a
    zombie, as behind a caller that reads its pipes before it waits: seen leaving a worker and
    two resource trackers asleep for minutes): every worker and tracker ends.  Polled for up to
    60 s, a bound a slow machine cannot miss (within ~1 s here, the delayed start-up included);
    the time taken is printed (-s)."""
    slow, ready = MOMENTS[moment]
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(SLOW_START)
    cfg = write_config(tmp_path / "orphans.toml", x="[0.754]", y="[0.0, 0.5]", z="[-14.0]")
    env = dict(os.environ, PYTHONPATH=str(site), CLIO_REACH_TEST_SLOW_START=slow)
    with open(tmp_path / "stderr", "w") as err:
        proc = subprocess.Popen(CLI + ["sweep", "--config", str(cfg), "--out", str(tmp_path / "out"),
                                       "--jobs", "2", "--no-progress"],
                                stdout=err, stderr=err, env=env, start_new_session=True)
    pgid = proc.pid
    try:
        deadline = time.monotonic() + 120
        while not ready(pgid, proc.pid):
            assert proc.poll() is None, (tmp_path / "stderr").read_text()
            assert time.monotonic() < deadline, f"the moment '{moment}' never came"
            time.sleep(0.01)
        seen = _descendants(pgid, proc.pid)
        os.kill(proc.pid, signal.SIGKILL)  # not reaped before its descendants are gone
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60 and _descendants(pgid, proc.pid):
            time.sleep(0.05)
        took = time.monotonic() - t0
        left = {p: _cmdline(p)[:120] for p in _descendants(pgid, proc.pid)}
        print(f"orphans, killed at '{moment}': {len(seen)} descendants gone after {took:.2f} s")
        assert not left, f"alive {took:.0f} s after the sweep's SIGKILL: {left}"
    finally:
        try:
            os.killpg(pgid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(30)


# --- warnings: one line each ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    """A 2 x 2 x 1 sweep (one mu), run once with the installed command."""
    d = tmp_path_factory.mktemp("tiny")
    cfg = write_config(d / "tiny.toml", x="[0.754, 1.508]", y="[0.0, 0.5]", z="[-14.0]")
    p = subprocess.run(CLI + ["sweep", "--config", str(cfg), "--out", str(d / "out"), "--jobs", "2",
                              "--no-progress"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return d / "out"


def _foreign_and_truncated_parts(src: Path, dst: Path) -> list[str]:
    """A copy of the dataset ``src`` with two more part files: a truncated one (a full disk) and
    one stamped with another config's hash (copied from another sweep).  Returns their names."""
    import json
    import shutil

    import pyarrow.parquet as pq

    from clio_reach.sweeps.dataset import SCHEMA_METADATA_KEY

    shutil.copytree(src, dst)
    (first,) = dst.glob("mu_*/part-*.parquet")
    table = pq.read_table(first)
    meta = json.loads(table.schema.metadata[SCHEMA_METADATA_KEY])
    meta["config_hash"] = "0" * len(meta["config_hash"])
    foreign = first.with_name("part-99999998-1-abcdef.parquet")
    pq.write_table(table.replace_schema_metadata({SCHEMA_METADATA_KEY: json.dumps(meta)}), foreign)
    truncated = first.with_name("part-99999999-1-abcdef.parquet")
    data = first.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    return [foreign.name, truncated.name]


@pytest.mark.parametrize("command", [["summary", "{out}"], ["plot", "map", "{out}", "--output", "{tmp}/map.png"],
                                     ["validate", "{out}", "--sample", "1"]])
def test_a_skipped_part_file_is_one_warning_line(tiny_sweep, tmp_path, command):
    """A truncated part file and a part of another config hash, read by summary, plot map or
    validate: one ``clio-reach: warning:`` line each, not also Python's StoreWarning with its
    source line."""
    out = tmp_path / "out"
    bad = _foreign_and_truncated_parts(tiny_sweep, out)
    args = [a.format(tmp=tmp_path, out=out) for a in command]
    p = subprocess.run(CLI + args, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert "StoreWarning" not in p.stderr and "Traceback" not in p.stderr
    for name in bad:
        (line,) = [ln for ln in lines if name in ln]
        assert line.startswith("clio-reach: warning: ")
    assert any("another config" in ln for ln in lines) and any("truncated" in ln for ln in lines)


# --- the jump length of a robot with several ropes ----------------------------------------------

def test_the_jump_length_of_a_two_rope_jump_is_its_lift_off_to_landing_distance(tmp_path):
    """configs/two-ropes.toml's example, (0.24, 2.5, -6) -> (0.24, 4, -4): a 2.5 m jump (it was
    reported as the first rope's length change, 0.842 m), in `solve`'s final_error_pct and in
    `validate`."""
    import json

    cfg = str(Path(__file__).resolve().parents[1] / "configs" / "two-ropes.toml")
    p = subprocess.run(CLI + ["solve", "--config", cfg, "--experiment", "authors_example", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    plan = json.loads(p.stdout)
    assert plan["final_error_pct"] == pytest.approx(100.0 * plan["final_error_m"] / 2.5, rel=1e-9)
    (tmp_path / "plan.json").write_text(p.stdout)
    v = subprocess.run(CLI + ["validate", str(tmp_path / "plan.json"), "--config", cfg],
                       capture_output=True, text=True, timeout=300)
    assert v.returncode == 0, v.stderr
    (line,) = [ln for ln in v.stdout.splitlines() if ln.startswith("jump length")]
    assert line.split()[-1] == "2.500"


# --- signals during grow, refine and study runs ----------------------------------------------------

RUNS = """
name = "{name}"
[ocp]
n_intervals = 12
{ocp}
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
screen_intervals = 8
store_every_s = 0
{sweep}
{extra}
[sweep.grid]
x_m = {x}
y_m = {y}
z_m = [-14.0]
"""
# (extra config, x, y, extra command-line options, a target held for ever by the fault while the
# signal comes, where the run's rows go, the rows a complete run has)
PHASES = {
    # the grid (6 rows with the mirrored ones) grown by one layer in X and Y: 15 rows
    "grow": ("[sweep.grow]\nmax_layers = 1", "[0.754, 1.508]", "[0.0, 0.5]", ["--grow"],
             "2.262,0.5,-14", "", 15),
    # 4 grid targets (8 rows) and the midpoints (0.754, 1.25) and (1.131, 1.5) (4 rows)
    "refine": ("", "[0.754, 1.508]", "[1.0, 1.5]", ["--refine", "1"], "0.754,1.25,-14", "", 12),
    # two values of the lift-off height, 3 rows each (Y = 0 and +-0.5)
    "study": ('[sweep.study]\nparameter = "jump.p0_m[2]"\nvalues = [-8.0, -8.5]', "[0.754]", "[0.0, 0.5]", [],
              "0.754,0.5,-14", "p0_m_2_-8.0", 3),
}


def _rows(out: Path):
    import warnings

    from clio_reach.sweeps.store import StoreWarning, load_results

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StoreWarning)
        return load_results(out, columns=["refine_level"])


def _has_rows(out: Path, phase: str) -> bool:
    """The held run is in its phase: a grown target, a midpoint or a row of the study's first
    value is stored."""
    try:
        df = _rows(out)
    except Exception:  # noqa: BLE001 - no dataset yet
        return False
    if phase == "grow":
        return bool((df["x_m"] > 2.0).any())
    if phase == "refine":
        return bool((df["refine_level"].fillna(0) > 0).any())
    return len(df) > 0


def _marked_run(tmp_path, phase, kind="any", sweep="", ocp=""):
    """The run of PHASES[phase] with the `hang-once@KIND` fault on its held target (``sweep`` and
    ``ocp``: more lines of those tables), held until a worker holds that target (the fault's
    marker names it: a grown target, a midpoint, a target of the study's first value):
    (process, command, out folder, the holding worker's pid).  No clock: the state is waited for
    (up to 180 s, a bound a busy machine does not reach: 1.4-3.3 s in the runs seen here)."""
    from clio_reach.sweeps.workers import FAULT_DIR_ENV

    from .test_faults import FAULT_ENV, start

    more, x, y, opts, held, _, _ = PHASES[phase]
    cfg = tmp_path / f"{phase}.toml"
    cfg.write_text(RUNS.format(name=phase, extra=more, x=x, y=y, ocp=ocp, sweep=sweep))
    out, marks = tmp_path / "out", tmp_path / "marks"
    cmd = CLI + ["sweep", "--config", str(cfg), "--out", str(out), "--jobs", "2", "--no-progress", *opts]
    proc = start(cmd, env={FAULT_ENV: f"hang-once@{kind}:{held}", FAULT_DIR_ENV: str(marks)})
    deadline = time.monotonic() + 180
    while True:
        found = [m.read_text() for m in marks.glob("hang-once_*")] if marks.is_dir() else []
        if found and found[0].endswith("\n"):
            return proc, cmd, out, int(found[0])
        if proc.poll() is not None:
            pytest.fail(f"the run ended before a worker held {held}: {proc.communicate()[1]}")
        assert time.monotonic() < deadline, f"no worker held {held} within 180 s"
        time.sleep(0.1)


def _folders(out: Path, phase: str) -> list[Path]:
    return [out / f for f in (["p0_m_2_-8.0", "p0_m_2_-8.5"] if phase == "study" else [""])]


def _complete(out: Path, phase: str) -> dict:
    """Every dataset of the run complete: all its rows, each once, no file skipped, none lost
    (``timeout`` / ``error``).  Returns {(folder, mu, x, y, z): status}."""
    import warnings

    from clio_reach.sweeps.store import StoreWarning, load_results

    got = {}
    for f in _folders(out, phase):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", StoreWarning)
            df = load_results(f, columns=["status", "reason"])
        assert df.attrs["skipped_files"] == []
        assert len(df) == PHASES[phase][-1] and not df.duplicated(["mu", "x_m", "y_m", "z_m"]).any()
        lost = df[df["status"].isin(["timeout", "error"])]
        assert lost.empty, lost[["x_m", "y_m", "z_m", "status", "reason"]].to_string()
        got.update({(f.name, *k): st for *k, st in zip(df.mu, df.x_m, df.y_m, df.z_m, df.status)})
    return got


def _end(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(30)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("phase", list(PHASES))
def test_a_signal_during_grow_refine_or_study_stops_cleanly_and_the_same_command_resumes(tmp_path, phase, sig):
    """SIGTERM of the sweep's process, or SIGINT of its process group (Ctrl-C), while a worker
    holds a target of the grow round, of the frontier's refinement or of the study's first value
    (the `hang-once` fault, so that the signal comes mid-phase): exit 128 + signal, the
    documented last line, no traceback, the lock released, the stored rows readable; the same
    command, without the fault, completes the run: every row once, no file skipped, none lost."""
    from clio_reach.sweeps.store import LOCK_FILE

    proc, cmd, out, _ = _marked_run(tmp_path, phase)
    try:
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)
        else:
            os.kill(proc.pid, sig)
        _, err = proc.communicate(timeout=180)
        assert proc.returncode == 128 + sig, err
        assert "Traceback" not in err
        last = err.strip().splitlines()[-1]
        assert last.startswith("clio-reach: interrupted") and "run the same command again to resume" in last
        assert not list(out.rglob(LOCK_FILE))
        kept = _rows(out / PHASES[phase][5])
        assert len(kept) >= 1 and not kept.duplicated(["mu", "x_m", "y_m", "z_m"]).any()
    finally:
        _end(proc)
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert "Traceback" not in again.stderr
    _complete(out, phase)


# --- a disk filling up during compaction ----------------------------------------------------------

def _tmpfs(path: Path, size: str) -> bool:
    """Mount a tmpfs of ``size`` at ``path`` (root only); False when this machine does not allow it."""
    path.mkdir()
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                           capture_output=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


def _fill(folder: Path) -> Path:
    """Fill the file system of ``folder`` to the last byte; returns the filler file."""
    import errno

    filler = folder / "filler"
    with open(filler, "wb", buffering=0) as f:
        for size in (1 << 16, 1 << 10, 1):
            try:
                while True:
                    f.write(b"\0" * size)
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
    return filler


@pytest.mark.parametrize("disk", ["tmpfs", "injected"])
def test_a_disk_filling_up_during_compaction_is_one_line_and_the_dataset_stays_readable(tmp_path, monkeypatch, disk):
    """The disk is full when a finished mu's part files are merged into one: on a real 16 MB tmpfs
    filled to its last byte (where this machine lets a test mount one), or with OSError(ENOSPC)
    raised half-way through writing the merged file.  Exit 1, the one-line error, no traceback,
    no lock and no temporary file left; every part file is still there and the dataset reads
    (all the rows planned, none twice); once there is room again, the same command compacts and
    ends well with the same rows."""
    import errno

    from click.testing import CliRunner

    from clio_reach.cli import main
    from clio_reach.sweeps import store as store_mod
    from clio_reach.sweeps.store import LOCK_FILE, SweepStore, load_results

    root = tmp_path / "disk"
    if disk == "tmpfs" and not _tmpfs(root, "16m"):
        pytest.skip("cannot mount a tmpfs here (needs root)")
    root.mkdir(exist_ok=True)
    try:
        cfg = write_config(tmp_path / "full.toml", x="[0.754, 1.508]", y="[0.0, 0.5]", z="[-14.0, -18.0]")
        out = root / "out"
        real_compact, real_write = SweepStore.compact, store_mod.atomic_write
        state = {"compacting": False, "filler": None}

        def compact(self, mu):
            state["compacting"] = True
            if disk == "tmpfs":
                state["filler"] = _fill(root)
            try:
                return real_compact(self, mu)
            finally:
                state["compacting"] = False

        def half_then_full(path, write, tmp=None):
            if not state["compacting"]:
                return real_write(path, write, tmp)

            def half(f):
                import io

                buf = io.BytesIO()
                write(buf)
                f.write(buf.getvalue()[: len(buf.getvalue()) // 2])
                raise OSError(errno.ENOSPC, "No space left on device")

            return real_write(path, half, tmp)

        monkeypatch.setattr(SweepStore, "compact", compact)
        if disk == "injected":
            monkeypatch.setattr(store_mod, "atomic_write", half_then_full)
        cmd = ["sweep", "--config", str(cfg), "--out", str(out), "--jobs", "2", "--no-progress"]
        res = CliRunner().invoke(main, cmd)
        assert res.exit_code == 1, (res.output, res.exception)
        assert "Traceback" not in res.output
        last = res.stderr.strip().splitlines()[-1]
        assert last.startswith(f"clio-reach: error: writing the results in {out} failed: [Errno 28] No space left")
        assert "run the same command again to resume" in last
        assert not (out / LOCK_FILE).exists()
        assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
        parts = sorted(out.glob("mu_*/part-*.parquet"))
        assert len(parts) >= 2  # the merge never replaced them
        kept = load_results(out)  # while the disk is still full
        assert kept.attrs["skipped_files"] == [] and len(kept) == 12  # 2 X x 3 Y x 2 Z
        assert not kept.duplicated(["mu", "x_m", "y_m", "z_m"]).any()
        if state["filler"] is not None:
            state["filler"].unlink()
        monkeypatch.undo()
        res = CliRunner().invoke(main, cmd)
        assert res.exit_code == 0, res.output
        again = load_results(out)
        assert len(list(out.glob("mu_*/part-*.parquet"))) == 1
        cols = ["mu", "x_m", "y_m", "z_m", "status"]
        assert again[cols].reset_index(drop=True).equals(kept[cols].reset_index(drop=True))
    finally:
        if disk == "tmpfs":
            subprocess.run(["umount", "-l", str(root)], capture_output=True, timeout=30)


def test_a_full_disk_during_a_grow_round_is_one_line_and_keeps_what_was_written(tmp_path, monkeypatch):
    """ENOSPC when the first grown target's row is written (sweep --grow): exit 1 and the
    one-line error (it was a traceback: the grow rounds did not catch it), the lock released,
    the grid's rows kept; the same command, with room again, completes the grown grid."""
    import errno

    from click.testing import CliRunner

    from clio_reach.cli import main
    from clio_reach.sweeps.store import LOCK_FILE, SweepStore, load_results

    more, x, y, opts, _, _, n_rows = PHASES["grow"]
    cfg = tmp_path / "grow.toml"
    cfg.write_text(RUNS.format(name="grow", extra=more, x=x, y=y, ocp="", sweep=""))
    out = tmp_path / "out"
    real = SweepStore._write_part

    def write_part(self, folder, table):
        if max(table["x_m"].to_pylist(), default=0.0) > 2.0:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, folder, table)

    monkeypatch.setattr(SweepStore, "_write_part", write_part)
    cmd = ["sweep", "--config", str(cfg), "--out", str(out), "--jobs", "2", "--no-progress", *opts]
    res = CliRunner().invoke(main, cmd)
    assert res.exit_code == 1, (res.output, res.exception)
    assert "Traceback" not in res.output
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith(f"clio-reach: error: writing the results in {out} failed: [Errno 28] No space left")
    assert not (out / LOCK_FILE).exists()
    kept = load_results(out)
    assert len(kept) == 6 and kept.attrs["skipped_files"] == []  # the grid's rows
    monkeypatch.undo()
    res = CliRunner().invoke(main, cmd)
    assert res.exit_code == 0, res.output
    assert len(load_results(out)) == n_rows


def test_a_full_disk_while_a_grow_round_compacts_is_one_line_and_loses_nothing(tmp_path, monkeypatch):
    """ENOSPC half-way through writing the merged file of the grow round's compaction (the
    second compaction of `sweep --grow`: the first merges the grid sweep's files): exit 1 and
    the one-line error, no lock and no temporary file left, every part file kept and every row
    stored (the grid's and the grown ones, each once); with room again, the same command
    compacts and ends well with the same rows."""
    import errno
    import io

    from click.testing import CliRunner

    from clio_reach.cli import main
    from clio_reach.sweeps import store as store_mod
    from clio_reach.sweeps.store import LOCK_FILE, SweepStore, load_results

    more, x, y, opts, _, _, n_rows = PHASES["grow"]
    cfg = tmp_path / "grow.toml"
    cfg.write_text(RUNS.format(name="grow", extra=more, x=x, y=y, ocp="", sweep=""))
    out = tmp_path / "out"
    real_compact, real_write = SweepStore.compact, store_mod.atomic_write
    state = {"compactions": 0, "failing": False}

    def compact(self, mu):
        state["compactions"] += 1
        state["failing"] = state["compactions"] == 2
        try:
            return real_compact(self, mu)
        finally:
            state["failing"] = False

    def half_then_full(path, write, tmp=None):
        if not state["failing"]:
            return real_write(path, write, tmp)

        def half(f):
            buf = io.BytesIO()
            write(buf)
            f.write(buf.getvalue()[: len(buf.getvalue()) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")

        return real_write(path, half, tmp)

    monkeypatch.setattr(SweepStore, "compact", compact)
    monkeypatch.setattr(store_mod, "atomic_write", half_then_full)
    cmd = ["sweep", "--config", str(cfg), "--out", str(out), "--jobs", "2", "--no-progress", *opts]
    res = CliRunner().invoke(main, cmd)
    assert res.exit_code == 1, (res.output, res.exception)
    assert state["compactions"] == 2 and "Traceback" not in res.output
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith(f"clio-reach: error: writing the results in {out} failed: [Errno 28] No space left")
    assert not (out / LOCK_FILE).exists()
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    assert len(list(out.glob("mu_*/part-*.parquet"))) >= 2
    kept = load_results(out)
    assert kept.attrs["skipped_files"] == [] and len(kept) == n_rows
    assert not kept.duplicated(["mu", "x_m", "y_m", "z_m"]).any()
    monkeypatch.undo()
    res = CliRunner().invoke(main, cmd)
    assert res.exit_code == 0, res.output
    again = load_results(out)
    assert len(list(out.glob("mu_*/part-*.parquet"))) == 1
    cols = ["mu", "x_m", "y_m", "z_m", "status"]
    a, b = (d[cols].sort_values(cols[:4]).reset_index(drop=True) for d in (kept, again))
    assert a.equals(b)


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_stop_signal_lost_in_a_finalizer_is_raised_again_by_the_pools_wait():
    """A SIGTERM whose handler runs inside a finalizer (as loky's semaphore cleanup at garbage
    collection: seen letting a grow round run to its end with exit 0) has its exception printed
    as "Exception ignored" and dropped; the client's next wait on its pool raises it again, with
    the signal's exit code."""
    from clio_reach.cli import _stop_on_sigterm
    from clio_reach.sweeps.workers import StopRequested, _LokyPool

    class Finalized:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)  # the handler runs here, in the finalizer
            for _ in range(1000):
                pass

    with pytest.raises(StopRequested) as exc:
        with _stop_on_sigterm():
            Finalized()  # dropped at once: __del__ runs, the Interrupted it raises is ignored
            _LokyPool(1).wait([], 0.01)
    assert exc.value.code == 128 + signal.SIGTERM


# --- two processes compiling the same NLP at once ----------------------------------------------------

def test_two_compiles_of_the_same_nlp_at_once_end_well_with_one_verified_library(tmp_path, monkeypatch):
    """`clio-reach compile` twice at once with the same CLIO_REACH_CACHE.  Made certain, not left
    to timing: the test holds the libraries' locks until both processes have generated their C
    (each waits for the lock then), and releases them together.  Both end with exit 0 and no
    traceback, one of them compiled the library and says so, the other found it compiled
    ("0 NLP(s) compiled"); the cache holds one library, verified (its size and SHA-256 as
    recorded), and no build folder; `clio-reach solve` loads it (nothing compiled again)."""
    import fcntl
    import json

    from clio_reach.config import load_config_text, make_planner
    from clio_reach.jump.compiled import derivatives_library, library_ok

    from .test_compiled import TARGET, _tiny_text

    cache = tmp_path / "cache"
    cache.mkdir()
    monkeypatch.setenv("CLIO_REACH_CACHE", str(cache))
    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(_tiny_text())
    js = make_planner(load_config_text(_tiny_text(), "tiny")).solver
    locks = []
    for nlp in (js.tr.nlp, js.far_transcription().nlp):   # whichever variant the target's solve uses
        f = open(f"{derivatives_library(nlp)}.lock", "w")  # noqa: SIM115 - held, then released
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        locks.append(f)
    env = dict(os.environ, CLIO_REACH_CACHE=str(cache))
    env.pop("CLIO_REACH_NO_COMPILE", None)
    cmd = CLI + ["compile", "--config", str(cfg_file), "--target", *(str(v) for v in TARGET)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for _ in range(2)]
    try:
        deadline = time.monotonic() + 200
        while len([b for b in cache.glob(".build-*") if (b / "clio_nlp.c").is_file()]) < 2:
            assert all(p.poll() is None for p in procs), [p.communicate() for p in procs]
            assert time.monotonic() < deadline, "the two compiles never both waited for the lock"
            time.sleep(0.1)
    finally:
        for f in locks:
            f.close()
    results = [p.communicate(timeout=200) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], results
    assert not any("Traceback" in err for _, err in results)
    assert sorted(out.split(" NLP(s)")[0] for out, _ in results) == ["0", "1"], results
    (so,) = cache.glob("*.so")
    assert library_ok(so) and so.with_name(so.name + ".sum").is_file()
    assert not list(cache.glob(".build-*"))
    solve = subprocess.run(CLI + ["solve", "--config", str(cfg_file), "--target", *(str(v) for v in TARGET), "--json"],
                           capture_output=True, text=True, timeout=300, env=dict(env, CLIO_REACH_NO_COMPILE="1"))
    assert solve.returncode == 0, solve.stderr
    assert json.loads(solve.stdout)["status"] == "verified" and "compiling" not in solve.stderr
    assert list(cache.glob("*.so")) == [so]
