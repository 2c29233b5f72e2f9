"""Workers killed or stopped during grow, refine and study runs (issue 33; split from
tests/test_hostile.py, whose runs and phases they use): SIGKILL of one worker, the worker
holding the target or the other one; a worker killed while it sends its result (it hung a grow
run for good, loky's manager thread waiting for the rest of the message); a worker stopped
(SIGSTOP) while it holds a target, or past its time limit.  Each run ends with its documented
exit code and nothing is lost.  The moments are waited for, never timed: the `hang-once`
fault's marker says when a worker holds a target of the phase, and which one.  Most of this
file's time is spent waiting out a stopped worker's time limit or a dead sender's grace (the CPU
idle then): those runs start together (:func:`waiting_runs`), so that their waits overlap."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from .conftest import alarm
from .test_hostile import CLI, PHASES, RUNS, _cmdline, _complete, _end, _has_rows, _marked_run, _procs

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")


@pytest.fixture(autouse=True)
def time_bound():
    """No test here may hang the suite: 240 s each at most (SIGALRM)."""
    with alarm(240, "test_hostile_workers"):
        yield


# --- one worker killed, one stopped past its time limit -------------------------------------------

def _loky_workers(pgid: int) -> list[int]:
    return [p for p, state, _, group in _procs() if group == pgid and state not in "ZT"
            and "LokyProcess" in _cmdline(p)]


def _held_run(tmp_path, phase, fault="", sweep="", ocp=""):
    """The run of PHASES[phase] started with the fault ``fault`` (``sweep`` and ``ocp``: more
    lines of those tables), held until it stores its first row of that phase: (process,
    command, out folder)."""
    from .test_faults import FAULT_ENV, start

    more, x, y, opts, _, folder, _ = PHASES[phase]
    cfg = tmp_path / f"{phase}.toml"
    cfg.write_text(RUNS.format(name=phase, extra=more, x=x, y=y, ocp=ocp, sweep=sweep))
    out = tmp_path / "out"
    cmd = CLI + ["sweep", "--config", str(cfg), "--out", str(out), "--jobs", "2", "--no-progress", *opts]
    proc = start(cmd, env={FAULT_ENV: fault} if fault else {})
    deadline = time.monotonic() + 180
    while not _has_rows(out / folder, phase):
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, f"no {phase} row stored"
        time.sleep(0.2)
    return proc, cmd, out


# The runs whose tests wait out a time limit or a grace (a stopped worker's task budget, a dead
# sender's grace), started by :func:`waiting_runs` one after the other, each once its moment has
# come (its worker stopped, its sender dead), so that their waits overlap instead of following
# each other; each test then checks its run's end.  The limits, budgets and graces are those the
# tests had one by one; nothing asserts how long anything took.
LIMITS = {"sweep": "target_time_limit_s = 4.0", "ocp": "max_cpu_time_s = 2.0"}
WAITING = "waits"  # their xdist group (make test: --dist loadgroup): one worker starts them all


@dataclass
class Started:
    """A run started by :func:`waiting_runs`: its process, command, out folder and tmp folder,
    the worker holding its target (or None) and the workers stopped."""

    proc: subprocess.Popen
    cmd: list
    out: Path
    tmp: Path
    holder: int | None = None
    stopped: list = field(default_factory=list)


def _start_stopped_holder(tmp, phase) -> Started:
    """The run of PHASES[phase] with its held target's holder stopped (SIGSTOP)."""
    proc, cmd, out, holder = _marked_run(tmp, phase, **LIMITS)
    os.kill(holder, signal.SIGSTOP)
    return Started(proc, cmd, out, tmp, holder, [holder])


def _start_stopped_refinement(tmp) -> Started:
    """The refinement run with its workers stopped once a midpoint is stored, one of them
    holding a midpoint for ever (the `hang` fault)."""
    held = PHASES["refine"][4]
    proc, cmd, out = _held_run(tmp, "refine", fault=f"hang@any:{held}", **LIMITS)
    stopped = _loky_workers(proc.pid)
    for w in stopped:
        os.kill(w, signal.SIGSTOP)
    return Started(proc, cmd, out, tmp, None, stopped)


def _start_dying_sender(tmp, phase) -> Started:
    """The run of PHASES[phase] whose first task holding its target dies while it sends its
    result (`die-sending-once`), returned once that worker has died (its marker is written)."""
    from clio_reach.sweeps.workers import FAULT_DIR_ENV

    from .test_faults import FAULT_ENV, start

    more, x, y, opts, held, _, _ = PHASES[phase]
    cfg = tmp / f"{phase}.toml"
    cfg.write_text(RUNS.format(name=phase, extra=more, x=x, y=y, ocp="", sweep=""))
    out, marks = tmp / "out", tmp / "marks"
    cmd = CLI + ["sweep", "--config", str(cfg), "--out", str(out), "--jobs", "2", "--no-progress", *opts]
    proc = start(cmd, env={FAULT_ENV: f"die-sending-once@any:{held}", FAULT_DIR_ENV: str(marks)})
    deadline = time.monotonic() + 180
    while not (marks.is_dir() and list(marks.glob("die-sending-once_*"))) and proc.poll() is None:
        assert time.monotonic() < deadline, f"no worker died sending {held} within 180 s"
        time.sleep(0.1)
    return Started(proc, cmd, out, tmp)


# the run each test of :func:`waiting_runs` checks, by test function ({phase}: its parameter)
RUN_OF = {"test_a_worker_stopped_past_its_time_limit_during_a_refinement_is_ended_by_the_client": "stopped-refinement",
          "test_a_worker_killed_while_it_sends_its_result_is_noticed_and_the_run_ends": "sending-{phase}",
          "test_a_worker_stopped_while_it_holds_a_target_is_ended_and_the_target_stored_as_timeout": "stopped-{phase}"}


@pytest.fixture(scope="module")
def waiting_runs(request, tmp_path_factory):
    """{name: Started} of the runs the tests below wait for (those of the tests selected: ``-k``
    one of them starts its run alone), started in turn, the longest waits first (a stopped
    holder's: two budgets plus graces, 11.5 s each), each as soon as the one before reached its
    moment.  Every run still going at the end is killed with its process group."""
    wanted = {RUN_OF[it.originalname].format(**getattr(getattr(it, "callspec", None), "params", {}))
              for it in request.session.items if it.originalname in RUN_OF}
    starts = [*((f"stopped-{ph}", lambda t, ph=ph: _start_stopped_holder(t, ph)) for ph in PHASES),
              ("stopped-refinement", _start_stopped_refinement),
              *((f"sending-{ph}", lambda t, ph=ph: _start_dying_sender(t, ph)) for ph in PHASES)]
    runs: dict = {}
    try:
        for name, begin in starts:
            if name in wanted:
                runs[name] = begin(tmp_path_factory.mktemp(name))
        yield runs
    finally:
        for run in runs.values():
            _end(run.proc)


@pytest.mark.xdist_group(WAITING)
def test_a_worker_stopped_past_its_time_limit_during_a_refinement_is_ended_by_the_client(waiting_runs):
    """SIGSTOP of the workers while one holds a midpoint for ever (the `hang` fault: its own hard
    deadline cannot fire in a stopped process): the client's watchdog kills them at the task's
    budget plus its grace, the midpoint planned again hangs again and ends at its own deadline,
    stored as 'timeout' (time limit); the run ends with exit 0 and the other rows planned; the
    same command without the fault plans that midpoint and leaves no timeout.  Limits 4 s per
    target and 2 s per solve, >10x a healthy solve of this config (~0.1-0.3 s)."""
    from clio_reach.sweeps.store import load_results

    run = waiting_runs["stopped-refinement"]
    proc, cmd, out, stopped = run.proc, run.cmd, run.out, run.stopped
    held = PHASES["refine"][4]
    try:
        assert stopped
        _, err = proc.communicate(timeout=220)
        assert proc.returncode == 0, err
        assert "Traceback" not in err
        assert not any(_alive_pid(w) for w in stopped)
    finally:
        _end(proc)
    df = load_results(out, columns=["status", "reason", "refine_level"])
    x, y, z = (float(c) for c in held.split(","))
    row = df[(df.x_m == x) & (df.y_m == y) & (df.z_m == z)]
    assert list(row["status"]) == ["timeout"] and row["reason"].iloc[0].startswith("time limit")
    assert len(df) == PHASES["refine"][-1]
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    df = load_results(out, columns=["status"])
    assert len(df) == PHASES["refine"][-1] and not (df["status"] == "timeout").any()


def _run_again(cmd, out, phase) -> dict:
    """The same command run again after the fault: exit 0, and every dataset of the phase
    complete (:func:`_complete`'s rows, returned)."""
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    return _complete(out, phase)


def _alive_pid(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2:].split()[0] != "Z"


@pytest.mark.parametrize("victim", ["holder", "other"])
@pytest.mark.parametrize("phase", list(PHASES))
def test_sigkill_of_one_worker_during_grow_refine_or_study_replans_its_targets(tmp_path, phase, victim):
    """SIGKILL of one worker (from outside: the OOM killer, an operator) while a worker holds a
    target of the grow round, of the frontier's refinement or of the study's first value (the
    `hang-once` fault: only that first task hangs): the worker holding it, or the other one.
    The client sees the death (one warning line), re-runs the tasks in flight alone, and the run
    ends with exit 0 and every target planned, none lost (``timeout`` / ``error``), the held
    one included; the same command again plans nothing and changes no row.  (A kill that lands
    while the worker sends its result: the next test.)"""
    proc, cmd, out, holder = _marked_run(tmp_path, phase)
    try:
        if victim == "holder":
            os.kill(holder, signal.SIGKILL)
        else:
            others = [w for w in _loky_workers(proc.pid) if w != holder]
            assert others, "the pool has one worker"
            os.kill(others[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=180)
        assert proc.returncode == 0, err
        assert "Traceback" not in err
        assert "a worker process died" in err
    finally:
        _end(proc)
    first = _complete(out, phase)
    more, x, y, opts, held, folder, _ = PHASES[phase]
    key = ((out / folder).name, 0.7, *(float(c) for c in held.split(",")))
    assert key in first
    assert _run_again(cmd, out, phase) == first


@pytest.mark.xdist_group(WAITING)
@pytest.mark.parametrize("phase", list(PHASES))
def test_a_worker_killed_while_it_sends_its_result_is_noticed_and_the_run_ends(waiting_runs, phase):
    """The cause of a grow run with one worker SIGKILLed that hung for good (seen once): a worker
    killed while it writes its result leaves half a message in loky's result pipe and its write
    lock taken; loky's manager thread then waits for the rest for ever, so no task in flight ever
    ended (only the client's watchdog, at the task's budget, stored them as 'timeout'), and the
    process hung at exit, where loky joins that thread.  `die-sending-once` makes that moment
    certain (the first task holding the target dies so): the client sees the dead worker that the
    pool did not notice, unblocks it, re-runs the tasks in flight, and the run ends with exit 0,
    every target planned, none lost; the same command again changes no row."""
    run = waiting_runs[f"sending-{phase}"]
    proc, cmd, out = run.proc, run.cmd, run.out
    try:
        _, err = proc.communicate(timeout=200)
        assert proc.returncode == 0, err
        assert "Traceback" not in err
        assert "died while sending its result" in err
    finally:
        _end(proc)
    assert list((run.tmp / "marks").glob("die-sending-once_*"))
    first = _complete(out, phase)
    assert _run_again(cmd, out, phase) == first


@pytest.mark.xdist_group(WAITING)
@pytest.mark.parametrize("phase", list(PHASES))
def test_a_worker_stopped_while_it_holds_a_target_is_ended_and_the_target_stored_as_timeout(waiting_runs, phase):
    """SIGSTOP of the worker holding a target of the grow round, of the refinement or of the
    study's first value (`hang-once@any`: its chain task, then its hole-filling task each hang
    once): a stopped process cannot fire its own hard deadline, so the client's watchdog kills
    it at the task's budget plus its grace and stores the target as 'timeout' (time limit); the
    hole-filling task that retries it hangs too and ends at its own deadline, 'timeout' again;
    the run goes on and ends with exit 0, every other target planned.  The same command without
    the fault plans that target (for a grown target: a round on the grid grown so far) and
    leaves nothing lost.  Limits 4 s per target and 2 s per solve (as the refinement's test
    above), more than 10x a healthy target of this config (~0.1-0.3 s on a quiet machine); the
    client's watchdog adds its 5 s grace, so each hang is waited out in 11.5 s; nothing asserts
    how long anything took."""
    from clio_reach.sweeps.store import load_results

    run = waiting_runs[f"stopped-{phase}"]
    proc, cmd, out, holder = run.proc, run.cmd, run.out, run.holder
    try:
        _, err = proc.communicate(timeout=220)
        assert proc.returncode == 0, err
        assert "Traceback" not in err
        assert not _alive_pid(holder)
    finally:
        _end(proc)
    more, x, y, opts, held, folder, n_rows = PHASES[phase]
    df = load_results(out / folder, columns=["status", "reason"])
    x, y, z = (float(c) for c in held.split(","))
    row = df[(df.x_m == x) & (df.y_m == y) & (df.z_m == z)]
    assert list(row["status"]) == ["timeout"] and row["reason"].iloc[0].startswith("time limit")
    lost = df[df["status"] == "timeout"]
    assert len(df) == n_rows and sorted(zip(lost.x_m, lost.y_m, lost.z_m)) == [(x, -y, z), (x, y, z)]  # its mirror
    _run_again(cmd, out, phase)
