"""Faults: SIGKILL at random moments then resume, Ctrl-C / SIGTERM, dying workers, a hanging
solve, two sweeps on one folder, a corrupt file -- nothing lost, nothing duplicated, and the same
rows (statuses, and numbers within 1e-6) as an uninterrupted sweep.

Faults are injected with the workers' documented hook, the CLIO_REACH_FAULT environment variable."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from clio_reach.sweeps import dispatch
from clio_reach.cli import main
from clio_reach.config import load_config
from clio_reach.sweeps.runner import FAULT_ENV, run_sweep
from clio_reach.sweeps.store import LOCK_FILE, StoreWarning, load_results

from .conftest import alarm

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")

CLI = [str(Path(sys.executable).with_name("clio-reach"))]

# 4 chains of 4 targets (+ mirrored rows): a few seconds on 2 cores
SMALL = """
name = "faults"
[ocp]
n_intervals = 12
solver = "ipopt"   # a task re-run after a worker death is IPOPT's: the same numbers as the clean run
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
screen_intervals = 8
store_every_s = {store}   # 0: each chain's file as it finishes, so the kills land between them
{extra}
[sweep.grid]
x_m = {x}
y_m = {y}
z_m = {z}
"""
KEY = ["mu", "x_m", "y_m", "z_m"]
NUMBERS = ["tf_s", "fun_N", "fut_N", "kf_J", "winch_energy_J"]


def write_config(path: Path, x="[0.754, 1.508]", y="[0.0, 0.5, 1.0, 1.5]", z="[-14.0, -18.0]", extra="",
                 store=0):
    path.write_text(SMALL.format(x=x, y=y, z=z, extra=extra, store=store))
    return path


def keyed(df):
    return df.set_index(KEY).sort_index()


def assert_same_rows(got, ref, numbers=True):
    """Same keys (no duplicates), same statuses, and the same numbers (1e-6 relative) on
    reachable rows."""
    assert not got.duplicated(KEY).any()
    a, b = keyed(got), keyed(ref)
    assert list(a.index) == list(b.index)
    diff = a["status"] != b["status"]
    assert not diff.any(), a.loc[diff, ["status", "reason"]].join(b.loc[diff, ["status"]], rsuffix="_ref")
    if numbers:
        reach = a["status"] == "reachable"
        assert reach.sum() > 0
        for col in NUMBERS:
            np.testing.assert_allclose(a.loc[reach, col], b.loc[reach, col], rtol=1e-6, atol=1e-9, err_msg=col)


def sweep_cmd(cfg, out, *extra):
    return CLI + ["sweep", "--config", str(cfg), "--out", str(out), "--jobs", "2", *extra]


STOP_BOUND_S = 120  # how long a signalled sweep may take to stop in a test [s]


def _as_in_a_terminal():
    """The child's SIGINT as a terminal's foreground job has it: a test run started in the
    background of a non-interactive shell (``cmd &``, as CI scripts may be) ignores SIGINT, and
    a child inherits that, so its Ctrl-C would do nothing (seen: the sweep ran to its end)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT])


def start(cmd, env=None, **kw):
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=e, preexec_fn=_as_in_a_terminal, **kw)


def _procs():
    """(pid, state, parent pid, process group) of every process, from /proc/<pid>/stat."""
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        yield int(d.name), fields[0], int(fields[1]), int(fields[2])


def live_members(pgid: int) -> list[int]:
    """Processes of a process group that are alive (zombies excluded)."""
    return [pid for pid, state, _, group in _procs() if group == pgid and state != "Z"]


def live_workers() -> list:
    """The loky worker processes of this (test) process that are alive."""
    import psutil

    out = []
    for c in psutil.Process().children(recursive=True):
        try:
            if "LokyProcess" in " ".join(c.cmdline()) and c.status() != psutil.STATUS_ZOMBIE:
                out.append(c.pid)
        except psutil.Error:
            pass
    return out


def kill_group(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        proc.communicate(timeout=10)
    except (subprocess.TimeoutExpired, ValueError):
        pass


def wait_until(cond, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.05)
    pytest.fail(f"timeout waiting for {what}")


def load_quiet(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StoreWarning)
        return load_results(path)


@pytest.fixture(autouse=True)
def time_bound():
    """No test here may hang the suite: 300 s each at most (SIGALRM), more than a stop test's own
    bounds (its first chain, STOP_BOUND_S, the stacks) so that a hung stop prints its stacks."""
    with alarm(300, "test_faults"):
        yield


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    """The small sweep run once, uninterrupted, with the installed command."""
    d = tmp_path_factory.mktemp("ref")
    cfg = write_config(d / "faults.toml")
    t0 = time.monotonic()
    p = subprocess.run(sweep_cmd(cfg, d / "out", "--no-progress"), capture_output=True, text=True, timeout=300)
    wall = time.monotonic() - t0
    assert p.returncode == 0, p.stderr
    df = load_results(d / "out")
    assert (df["status"] == "reachable").any() and (df["status"] == "unreachable").any()
    return {"cfg": cfg, "df": df, "wall": wall, "dir": d}


# --- SIGKILL, Ctrl-C, SIGTERM -------------------------------------------------------------------

def test_sigkill_at_random_moments_then_resume_gives_the_uninterrupted_rows(ref, tmp_path):
    """Killed at 3 random moments -- any time in the first half of a run, and a random delay
    after the 1st or 2nd stored chain -- twice the whole process group (as in a reboot), once the
    client alone (leaving its workers behind); each run resumed with the same command: same set
    of (mu, target), no duplicates, same statuses, same numbers (an interruption changes nothing)."""
    rnd = random.Random(20260512)
    plans = [("any time", True), ("after a chain", False), ("after a chain", True)]
    partial = 0
    for i, (when, whole_group) in enumerate(plans):
        out = tmp_path / f"out{i}"
        proc = start(sweep_cmd(ref["cfg"], out, "--no-progress"))
        try:
            if when == "any time":
                time.sleep(rnd.uniform(0.0, 0.5) * ref["wall"])
            else:
                n = rnd.choice([1, 2])
                wait_until(lambda: len(list(out.glob("mu_*/part-*.parquet"))) >= n or proc.poll() is not None,
                           120, f"{n} stored chain(s)")
                time.sleep(rnd.uniform(0.0, 0.2))
            if whole_group:
                os.killpg(proc.pid, signal.SIGKILL)
            else:
                proc.send_signal(signal.SIGKILL)
            proc.wait(10)
            if (out / "_clio_reach.json").exists():
                partial += 0 < assert_killed_dataset(out, ref) < len(ref["df"])
            resume(ref["cfg"], out, when)
        finally:
            kill_group(proc)  # the orphaned workers of a client killed alone
        assert_resumed(out, ref)
    assert partial >= 1, "no kill landed in the middle of a sweep"


def assert_killed_dataset(out, ref) -> int:
    """The dataset a killed sweep left always loads: complete files only (a skipped file is a
    temporary ``.part-`` one), no duplicates, a subset of the final rows.  Returns its rows."""
    df = load_quiet(out)
    assert all(Path(p).name.startswith(".part-") for p, _ in df.attrs["skipped_files"])
    assert not df.duplicated(KEY).any()
    assert set(keyed(df).index) <= set(keyed(ref["df"]).index)
    return len(df)


def resume(cfg, out, what=""):
    """The same command again: it ends well, without a traceback."""
    again = subprocess.run(sweep_cmd(cfg, out, "--no-progress"), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, (what, again.stderr)
    assert "Traceback" not in again.stderr


def assert_resumed(out, ref):
    """The resumed dataset: no file skipped, the uninterrupted rows."""
    got = load_results(out)
    assert got.attrs["skipped_files"] == []
    assert_same_rows(got, ref["df"])


def test_sigkill_while_finished_chains_are_kept_then_resume_gives_the_uninterrupted_rows(ref, tmp_path):
    """The default storing (sweep.store_every_s = 2: the finished chains' rows kept until the
    first of them is 2 s old): one chain hangs, the others' rows still reach a file, the whole
    process group is killed; the dataset loads, a subset of the final rows, and the same command
    without the fault gives the uninterrupted rows."""
    cfg = write_config(tmp_path / "kept.toml", store=2)
    out = tmp_path / "out"
    proc = start(sweep_cmd(cfg, out, "--no-progress"), env={FAULT_ENV: "hang:1.508,0.5,-18"})
    try:
        wait_until(lambda: any(out.glob("mu_*/part-*.parquet")), 120, "the kept rows' first file")
        assert proc.poll() is None  # the hanging chain holds the sweep: the file came mid-run
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
        assert 0 < assert_killed_dataset(out, ref) < len(ref["df"])
    finally:
        kill_group(proc)
    resume(cfg, out)
    assert_resumed(out, ref)


def _stopped(proc, sig) -> str:
    """The stderr of ``proc``, signalled ``sig``, once it has ended: within STOP_BOUND_S, a bound
    a busy machine cannot miss (a stop takes ~1-5 s), else the test fails with every thread's
    stack (the process runs with PYTHONFAULTHANDLER, SIGABRT prints them)."""
    try:
        return proc.communicate(timeout=STOP_BOUND_S)[1]
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGABRT)
        err = proc.communicate(timeout=30)[1]
        pytest.fail(f"the sweep did not stop within {STOP_BOUND_S} s of {sig.name}; its stacks:\n{err}")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_and_sigterm_stop_cleanly_keeping_finished_results(ref, tmp_path, sig, code):
    out = tmp_path / "out"
    # with the progress bar, as in a terminal; one chain hangs, so that the signal comes while
    # a worker is busy and before the sweep could end
    proc = start(sweep_cmd(ref["cfg"], out), env={FAULT_ENV: "hang:1.508,0.5,-18", "PYTHONFAULTHANDLER": "1"})
    try:
        wait_until(lambda: any(out.glob("mu_*/part-*.parquet")), 120, "a first stored chain")
        os.killpg(proc.pid, sig)  # a terminal's Ctrl-C reaches the whole process group
        err = _stopped(proc, sig)
        assert proc.returncode == code, err
        assert "Traceback" not in err
        last = err.strip().splitlines()[-1]
        assert last.startswith("clio-reach: interrupted") and "run the same command again to resume" in last
        wait_until(lambda: not live_members(proc.pid), 60, "the workers to be stopped")
        assert not (out / LOCK_FILE).exists()
        kept = load_results(out)
        assert len(kept) >= 1 and not kept.duplicated(KEY).any()
    finally:
        kill_group(proc)
    if sig == signal.SIGINT:  # and the same command finishes the job
        again = subprocess.run(sweep_cmd(ref["cfg"], out, "--no-progress"), capture_output=True, text=True,
                               timeout=300)
        assert again.returncode == 0, again.stderr
        assert_same_rows(load_results(out), ref["df"])


def test_ctrl_c_while_a_worker_died_sending_its_result_stops_the_sweep(ref, tmp_path):
    """Ctrl-C right after a worker died half-way through sending its result (the moment a
    stop's own SIGKILL of the workers can also make): loky's manager thread then waits for the
    rest of the message for ever, so the stop must unblock it, not only kill the workers and
    wait for it -- else the process hangs at exit, where loky joins that thread (a Ctrl-C test
    hung so once, on a busy machine).  The fault's mark says when the worker is gone; the
    signal follows at once, long before the client's own dead-worker check (10 s) would
    unblock the thread itself."""
    from clio_reach.sweeps.workers import FAULT_DIR_ENV

    out, marks = tmp_path / "out", tmp_path / "marks"
    proc = start(sweep_cmd(ref["cfg"], out, "--no-progress"),
                 env={FAULT_ENV: "die-sending-once:1.508,0.5,-18", FAULT_DIR_ENV: str(marks),
                      "PYTHONFAULTHANDLER": "1"})
    try:
        wait_until(lambda: any(marks.glob("die-sending-once_*")) or proc.poll() is not None, 120,
                   "the worker to die while sending")
        os.killpg(proc.pid, signal.SIGINT)
        err = _stopped(proc, signal.SIGINT)
        assert list(marks.glob("die-sending-once_*")), err
        assert proc.returncode == 130, err
        assert "Traceback" not in err
        wait_until(lambda: not live_members(proc.pid), 60, "the workers to be stopped")
        assert not (out / LOCK_FILE).exists()
    finally:
        kill_group(proc)


def test_the_resource_trackers_cleanup_warning_cannot_follow_the_last_line():
    """After a Ctrl-C the workers are killed, and loky's resource tracker (which outlives the
    client by a moment) unlinks what they left with a UserWarning on the shared stderr -- once
    seen in CI after "clio-reach: interrupted".  The runner starts it with that warning off."""
    code = ("import sys\n"
            "from clio_reach.sweeps import workers\n"
            "if sys.argv[1] == '1': workers._quiet_resource_tracker()\n"
            "from joblib.externals.loky.backend import resource_tracker as rt\n"
            "rt.register('/clio-reach-test-no-such-semaphore', 'semlock')\n")
    runs = {q: subprocess.run([sys.executable, "-c", code, q], capture_output=True, text=True, timeout=60)
            for q in ("0", "1")}
    assert "resource_tracker: /clio-reach-test-no-such-semaphore" in runs["0"].stderr  # the warning exists
    assert runs["1"].returncode == 0 and runs["1"].stderr == ""


# --- dying workers -----------------------------------------------------------------------------

def run_faulty(monkeypatch, cfg_path, out, fault, **kw):
    monkeypatch.setenv(FAULT_ENV, fault)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StoreWarning)
        rep = run_sweep(load_config(cfg_path), out, jobs=2, progress=False, **kw)
    monkeypatch.delenv(FAULT_ENV)
    return rep, load_results(out)


def test_a_segfaulting_worker_costs_only_the_target_it_held(ref, tmp_path, monkeypatch):
    """The worker dies (SIGSEGV) whenever it starts a task holding (0.754, 0.5, -14): that target
    is retried alone, then stored as 'error' and its chain goes on from the state before it; the
    hole-filling task of that target is given up the same way; every other chain's rows are as in
    the uninterrupted sweep."""
    rep, got = run_faulty(monkeypatch, ref["cfg"], tmp_path / "out", "segv@any:0.754,0.5,-14")
    r = rep.per_mu[0]
    assert r.worker_deaths >= 2 and r.given_up >= 1 and r.targets_lost == 1
    a, b = keyed(got), keyed(ref["df"])
    assert list(a.index) == list(b.index) and not got.duplicated(KEY).any()
    bad = a.loc[(0.7, 0.754, 0.5, -14.0)]
    assert bad["status"] == "error" and "worker process died 2 times while holding this target" in bad["reason"]
    assert "SIGSEGV" in bad["reason"]
    assert a.loc[(0.7, 0.754, -0.5, -14.0), "status"] == "error"  # its mirrored row
    # the rest of that chain was planned (warm-started across the lost target)
    held = (got["x_m"] == 0.754) & (got["z_m"] == -14.0)
    rest = got[held & (got["y_m"].abs() != 0.5)]
    assert len(rest) == 5 and (rest["status"] != "error").all()
    ref_held = (ref["df"]["x_m"] == 0.754) & (ref["df"]["z_m"] == -14.0)
    assert (rest["status"] == "reachable").sum() >= 1
    assert_same_rows(got[~held], ref["df"][~ref_held])


def test_a_transient_crash_is_retried_and_an_exception_is_stored_as_error(ref, tmp_path, monkeypatch):
    """crash-once: the worker dies the first time it holds (1.508, 0.5, -18); the chain is re-run
    and gives the uninterrupted rows.  raise: a Python exception in every task holding
    (0.754, 1, -18) stores that target as 'error' with the exception."""
    rep, got = run_faulty(monkeypatch, ref["cfg"], tmp_path / "out",
                          "crash-once:1.508,0.5,-18; raise@any:0.754,1.0,-18")
    r = rep.per_mu[0]
    assert r.worker_deaths == 1 and r.tasks_rerun >= 1
    a = keyed(got)
    bad = a.loc[(0.7, 0.754, 1.0, -18.0)]
    assert bad["status"] == "error" and "RuntimeError: injected fault" in bad["reason"]
    chain = (got["x_m"] == 0.754) & (got["z_m"] == -18.0)
    ref_chain = (ref["df"]["x_m"] == 0.754) & (ref["df"]["z_m"] == -18.0)
    assert_same_rows(got[~chain], ref["df"][~ref_chain])  # the crashed chain included


# --- a hanging solve --------------------------------------------------------------------------------

# limits 20-30x a healthy solve of this config (~0.1-0.3 s CPU): a busy machine cannot make a
# healthy target of the clean or the faulty run hit them, so both runs store the same rows
HANG = dict(x="[0.754]", y="[0.0, 0.5]", z="[-14.0, -18.0]",
            extra="target_time_limit_s = 6.0")


@pytest.fixture
def short_budgets(monkeypatch):
    monkeypatch.setattr(dispatch, "TASK_MARGIN_S", 1.0)
    monkeypatch.setattr(dispatch, "TARGET_ALLOWANCE_S", 0.25)
    monkeypatch.setattr(dispatch, "WATCHDOG_GRACE_S", 1.0)


def _hang_config(path):
    cfg = write_config(path, **HANG)
    cfg.write_text(cfg.read_text().replace("[ocp]\n", "[ocp]\nmax_cpu_time_s = 3.0\n"))
    return cfg


def test_a_hanging_solve_is_stopped_at_the_time_limit_and_stored_as_timeout(tmp_path, monkeypatch):
    """hang: the worker sleeps for ever in any task holding (0.754, 0.5, -14) (as a solve hung
    in native code would); its own wall-time deadline ends it (here one budget after the task
    started: STALL_FACTOR = 1, so that the test does not wait three); that target alone is stored
    as 'timeout' with the time limit as reason, the target before it in its chain keeps its row,
    and the sweep goes on.

    No race with the wall clock: the budgets are the shipped ones (14.5 s per target with these
    limits), which a healthy target of this config (< 1 s, workers' start-up included) cannot
    reach however busy the machine, and nothing asserts how long the sweep took.  The client's
    watchdog (counted from submission, a slow worker start-up included) waits 60 s more, so the
    worker always ends itself first."""
    monkeypatch.setattr(dispatch, "WATCHDOG_GRACE_S", 60.0)
    monkeypatch.setattr(dispatch, "STALL_FACTOR", 1.0)
    cfg = _hang_config(tmp_path / "hang.toml")
    clean = load_config(cfg)
    run_sweep(clean, tmp_path / "clean", jobs=2, progress=False)
    rep, got = run_faulty(monkeypatch, cfg, tmp_path / "out", "hang@any:0.754,0.5,-14")
    r = rep.per_mu[0]
    assert r.timeouts == 2  # its chain's task, then its hole-filling task
    assert r.worker_deaths == 2  # each time the worker ended itself at its hard deadline
    assert r.targets_lost == 1
    budget = dispatch.budget(clean, 1)
    assert budget == pytest.approx(6.0 + 3.0 + dispatch.TARGET_ALLOWANCE_S + dispatch.TASK_MARGIN_S)
    a = keyed(got)
    bad = a.loc[(0.7, 0.754, 0.5, -14.0)]
    assert bad["status"] == "timeout" and bad["reason"].startswith("time limit")
    assert "sweep.target_time_limit_s = 6 s" in bad["reason"]
    assert f"this target within {budget:.3g} s of wall time (1 times its budget of {budget:.3g} s of CPU time)" \
        in bad["reason"]
    ref = load_results(tmp_path / "clean")
    other = (got["z_m"] == -18.0) | (got["y_m"] == 0.0)
    assert_same_rows(got[other], ref[(ref["z_m"] == -18.0) | (ref["y_m"] == 0.0)])
    assert list(a.index) == list(keyed(ref).index)


def test_a_task_spinning_outside_any_solve_is_stopped_at_its_cpu_budget_and_stored_as_timeout(tmp_path, monkeypatch):
    """spin: the worker loops for ever at full CPU in any task holding (0.754, 0.5, -14), outside
    any solve (so no solve limit sees it); the task's budget of CPU time (14.5 s a target with
    these limits) ends it by SIGPROF, and that target alone is stored as 'timeout' with the
    budget in CPU time as the reason; every other target keeps the row of the sweep without the
    fault.

    No race with the wall clock: the budget is CPU time, which a busy machine does not bring
    nearer (a healthy target of this config takes < 1 s of it); the wall-time deadline and the
    client's watchdog are 20 budgets away, which the spinning task reaches only on a machine
    20 times slower than this one."""
    monkeypatch.setattr(dispatch, "STALL_FACTOR", 20.0)
    cfg = _hang_config(tmp_path / "spin.toml")
    run_sweep(load_config(cfg), tmp_path / "clean", jobs=2, progress=False)
    rep, got = run_faulty(monkeypatch, cfg, tmp_path / "out", "spin@any:0.754,0.5,-14")
    r = rep.per_mu[0]
    assert r.timeouts == 2 and r.targets_lost == 1  # its chain's task, then its hole-filling task
    budget = dispatch.budget(load_config(cfg), 1)
    bad = keyed(got).loc[(0.7, 0.754, 0.5, -14.0)]
    assert bad["status"] == "timeout"
    assert bad["reason"].startswith(f"time limit: the worker did not finish this target within {budget:.3g} s "
                                    "of CPU time (")
    ref = load_results(tmp_path / "clean")
    other = (got["z_m"] == -18.0) | (got["y_m"] == 0.0)
    assert_same_rows(got[other], ref[(ref["z_m"] == -18.0) | (ref["y_m"] == 0.0)])


def test_a_task_slower_in_wall_time_than_its_cpu_budget_keeps_its_verdict(tmp_path, monkeypatch):
    """slow: the task holding (0.754, 0.5, -14) first sleeps 1.5 times its budget (as it would
    take on a machine that much busier: wall time passes, CPU time does not), then plans its
    targets: every row equals the sweep's without the fault, no timeout.  Before the budget
    was CPU time, the worker's deadline (wall time) ended it and its target was a 'timeout'.

    No race with the wall clock: the task's wall-time deadline is 3 budgets (43.5 s for a task of
    one target), the sleep 1.5 budgets: the planning after it (< 1 s of a healthy target) has 1.5
    budgets, at least 21.75 s."""
    cfg = _hang_config(tmp_path / "slow.toml")
    run_sweep(load_config(cfg), tmp_path / "clean", jobs=2, progress=False)
    rep, got = run_faulty(monkeypatch, cfg, tmp_path / "out", "slow:0.754,0.5,-14")
    r = rep.per_mu[0]
    assert r.timeouts == 0 and r.worker_deaths == 0 and r.targets_lost == 0
    assert_same_rows(got, load_results(tmp_path / "clean"))


def test_a_hanging_fatrop_solve_ends_its_worker_and_the_target_is_planned_again_with_ipopt(tmp_path, monkeypatch):
    """hang-fatrop: the first fatrop solve of the task holding (0.754, 0.5, -14) never returns (as
    libfatrop's search direction can, clio_reach.jump.hard_limit).  Its solve limit
    (ocp.max_cpu_time_s = 3 s of CPU) ends the worker long before the target's budget (38.5 s
    of wall time), the task is re-run with IPOPT alone, and every target, that one included,
    gets the verdict of the sweep without the fault: no timeout, nothing lost.

    No race with the wall clock: a healthy fatrop solve of this config takes ~10 ms of CPU, 300
    times less than its limit (CPU time: a busy machine does not bring a solve nearer to it); the
    hanging one reaches it before the budget on a machine 10 times slower; the client's watchdog
    waits 60 s beyond the budget."""
    monkeypatch.setattr(dispatch, "WATCHDOG_GRACE_S", 60.0)
    cfg = _hang_config(tmp_path / "fatrop.toml")
    cfg.write_text(cfg.read_text().replace('solver = "ipopt"', 'solver = "fatrop"')
                   .replace("target_time_limit_s = 6.0", "target_time_limit_s = 30.0"))
    run_sweep(load_config(cfg), tmp_path / "clean", jobs=2, progress=False)
    rep, got = run_faulty(monkeypatch, cfg, tmp_path / "out", "hang-fatrop:0.754,0.5,-14")
    r = rep.per_mu[0]
    assert r.worker_deaths == 1 and r.tasks_rerun >= 1
    assert r.timeouts == 0 and r.given_up == 0 and r.targets_lost == 0
    ref = load_results(tmp_path / "clean")
    assert_same_rows(got, ref)
    assert (got["status"] != "timeout").all() and (got["status"] != "error").all()


def test_a_worker_that_ignores_its_deadline_is_stopped_by_the_client(tmp_path, monkeypatch, short_budgets):
    """stall: the worker disarms its hard deadline and sleeps for ever; the client's watchdog
    stops it (budget + grace) and stores the chain as 'timeout' (time limit)."""
    cfg = write_config(tmp_path / "stall.toml", x="[0.754]", y="[0.0]", z="[-14.0]",
                       extra="target_time_limit_s = 1.0")
    cfg.write_text(cfg.read_text().replace("[ocp]\n", "[ocp]\nmax_cpu_time_s = 0.5\n"))
    rep, got = run_faulty(monkeypatch, cfg, tmp_path / "out", "stall:0.754,0,-14")
    r = rep.per_mu[0]
    assert r.timeouts == 1 and r.worker_deaths == 0
    (row,) = got.itertuples()
    assert row.status == "timeout" and row.reason.startswith("time limit")
    # the stalled worker was killed (no worker is left: the sweep had nothing else to run)
    wait_until(lambda: not live_workers(), 60, "the stalled worker to be killed")
    # the pool was stopped: the next sweep gets fresh workers (with the shipped budgets, which
    # a healthy target cannot reach on a busy machine)
    monkeypatch.undo()
    run_sweep(load_config(cfg), tmp_path / "again", jobs=2, progress=False)
    (row,) = load_results(tmp_path / "again").itertuples()
    assert row.status in ("reachable", "unreachable", "solver_failed", "timeout") and "it was stopped" not in row.reason


# --- orphans ---------------------------------------------------------------------------------------------

def _children(pid: int) -> list[int]:
    """The pids of the live (not zombie) direct children of ``pid``."""
    return [p for p, state, parent, _ in _procs() if parent == pid and state != "Z"]


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2:].split()[0] != "Z"


def test_workers_and_the_resource_tracker_exit_when_the_sweep_is_killed(tmp_path):
    """SIGKILL of the sweep's process (its workers busy: one stalls for ever, its hard deadline
    disarmed) leaves no orphans: each worker notices its parent's death within about a second
    (parent_watch.exit_with_parent), and loky's resource tracker follows.  Polled for up to 60 s, a
    bound a slow machine cannot miss; the time taken is printed (-s)."""
    cfg = write_config(tmp_path / "orphans.toml", x="[0.754]", y="[0.0, 0.5]", z="[-14.0]")
    env = {FAULT_ENV: "stall@any:0.754,0,-14;stall@any:0.754,0.5,-14"}
    proc = start(sweep_cmd(cfg, tmp_path / "out", "--no-progress"), env=env)
    try:
        wait_until(lambda: len(_children(proc.pid)) >= 2, 120, "the sweep's workers to start")
        time.sleep(1.0)
        kids = _children(proc.pid)
        assert kids
        os.kill(proc.pid, signal.SIGKILL)
        t0 = time.monotonic()
        proc.wait(timeout=30)  # not communicate(): the workers hold the pipes until they end
        while time.monotonic() - t0 < 60 and any(_alive(k) for k in kids):
            time.sleep(0.05)
        took = time.monotonic() - t0
        left = [k for k in kids if _alive(k)]
        print(f"orphans: {len(kids)} children of the killed sweep gone after {took:.2f} s")
        assert not left, f"still alive {took:.0f} s after the sweep's SIGKILL: {left}"
    finally:
        kill_group(proc)


# --- two sweeps on one folder, a corrupt file ------------------------------------------------------------

def test_a_second_sweep_on_the_same_folder_is_refused_and_a_stale_lock_taken_over(tmp_path):
    cfg = write_config(tmp_path / "lock.toml", x="[0.754]", y="[0.0, 0.5]", z="[-14.0]")
    out = tmp_path / "out"
    first = start(sweep_cmd(cfg, out, "--no-progress"), env={FAULT_ENV: "hang:0.754,0,-14"})
    try:
        def held():
            try:
                return json.loads((out / LOCK_FILE).read_text()).get("pid") == first.pid
            except (OSError, ValueError):
                return False

        wait_until(lambda: held() and (out / "_clio_reach.json").exists(), 60,
                   "the first sweep to take the lock and write the dataset's metadata")
        time.sleep(0.5)  # the first sweep is now stuck in its hanging chain: it writes nothing
        before = sorted(p.name for p in out.rglob("*"))
        second = subprocess.run(sweep_cmd(cfg, out, "--no-progress"), capture_output=True, text=True, timeout=120)
        assert second.returncode == 2 and second.stdout == ""
        (line,) = second.stderr.strip().splitlines()
        assert line.startswith("clio-reach: error: --out:") and "another sweep holds its lock" in line
        assert f"pid {first.pid}" in line and "Traceback" not in second.stderr
        assert sorted(p.name for p in out.rglob("*")) == before
        os.killpg(first.pid, signal.SIGKILL)  # the first one dies holding the lock
        first.wait(10)
        third = subprocess.run(sweep_cmd(cfg, out, "--no-progress"), capture_output=True, text=True, timeout=300)
        assert third.returncode == 0, third.stderr
        assert "stale lock" in third.stderr and f"pid {first.pid}" in third.stderr
        assert len(load_results(out)) == 3
    finally:
        kill_group(first)


def test_a_corrupt_file_is_reported_by_name_skipped_and_solved_again(ref, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(ref["dir"] / "out", out)
    (first,) = out.glob("mu_*/part-*.parquet")  # a finished mu is compacted into one file
    t = pq.read_table(first)
    n = t.num_rows // 2
    part = first.with_name("part-99999999-1-abcdef.parquet")  # as if written later, by another chain
    pq.write_table(t.slice(n), part)
    pq.write_table(t.slice(0, n), first)
    data = part.read_bytes()
    part.write_bytes(data[: len(data) // 2])  # truncated by a full disk
    left = len(load_quiet(out))
    assert left < len(ref["df"])
    res = CliRunner().invoke(main, ["summary", str(out), "--format", "csv", "--no-provenance"])
    assert res.exit_code == 0, res.output
    (warning,) = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert warning.startswith("clio-reach: warning: ") and part.name in warning and "corrupt" in warning
    assert "Traceback" not in res.output
    assert int(res.stdout.splitlines()[1].split(",")[1]) == left  # the targets column
    # a resumed sweep solves that file's targets again; the corrupt file stays skipped
    again = subprocess.run(sweep_cmd(ref["cfg"], out, "--no-progress"), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert part.name in again.stderr and "Traceback" not in again.stderr
    got = load_quiet(out)
    assert [Path(p).name for p, _ in got.attrs["skipped_files"]] == [part.name]
    assert_same_rows(got, ref["df"])


def test_a_full_disk_stops_the_sweep_with_one_line_and_keeps_what_was_written(ref, tmp_path, monkeypatch):
    import errno

    from clio_reach.sweeps.store import SweepStore

    real = SweepStore._write_part
    calls = []

    def write_part(self, folder, table):
        calls.append(folder)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, folder, table)

    monkeypatch.setattr(SweepStore, "_write_part", write_part)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["sweep", "--config", str(ref["cfg"]), "--out", str(out), "--jobs", "2",
                                    "--no-progress"])
    assert res.exit_code == 1, (res.output, res.exception)
    assert "Traceback" not in res.output
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith(f"clio-reach: error: writing the results in {out} failed: [Errno 28] No space left")
    assert "run the same command again to resume" in last
    assert not (out / LOCK_FILE).exists()
    kept = load_results(out)
    assert 0 < len(kept) < len(ref["df"])
    monkeypatch.setattr(SweepStore, "_write_part", real)
    res = CliRunner().invoke(main, ["sweep", "--config", str(ref["cfg"]), "--out", str(out), "--jobs", "2",
                                    "--no-progress"])
    assert res.exit_code == 0, res.output
    assert_same_rows(load_results(out), ref["df"])
