"""Hard limits that end the process (clio_reach.jump.hard_limit): a task budget (CPU time) with
its stall deadline (wall time), and a limit on the CPU time of one native solve that cannot be
interrupted otherwise.

Each case runs in a child process, since a limit that fires ends the process; SPIN uses CPU as
libfatrop's endless loop does.  No race with the wall clock: a limit that must fire is 0.5-3 s
against the 90-120 s a child may take, and one that must not fire is not armed, cancelled, or
gone with its solve (a CPU limit of 0.5 s after 2 s of CPU: it would have fired), so a slow
machine cannot change a result."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest


def spin(s):
    """Lines that use ``s`` seconds of CPU."""
    return ["t = time.thread_time()", f"while time.thread_time() - t < {s}:", "    pass"]


def solve(limit_s, *body):
    """A native solve of ``limit_s`` s of CPU around the lines ``body`` (each a line or a list)."""
    lines = [x for b in body for x in ([b] if isinstance(b, str) else b)]
    return [f"with hard_limit.native_solve({limit_s}):"] + ["    " + x for x in lines]


CASES = {  # name: (the child's lines, ends by a limit? (or: its exit code))
    "a solve past its CPU limit ends the armed task": (
        ["hard_limit.arm(120.0)", *solve(0.5, spin(100))], True),
    "a solve that waits uses no CPU and is left to the task deadline": (
        ["hard_limit.arm(3.0)", *solve(0.5, "time.sleep(100.0)")], True),
    "a solve's longer limit does not extend the task deadline": (
        ["hard_limit.arm(3.0)", *solve(1000.0, "pass"), "time.sleep(100.0)"], True),
    "after a solve its limit is gone": (
        ["hard_limit.arm(120.0)", *solve(0.5, "pass"), *spin(2)], False),
    "a solve within its limit goes on": (
        ["hard_limit.arm(120.0)", *solve(60.0, spin(1))], False),
    "an injected hang is ended by the solve's limit": (
        ["hard_limit.arm(120.0)", "hard_limit.inject_hang()", *solve(0.5, "pass")], True),
    "not armed, a solve has no limit": (
        solve(0.01, "time.sleep(1.0)"), False),
    "not armed, an injected hang does nothing": (
        ["hard_limit.inject_hang()", "hard_limit.cancel()", *solve(0.01, "pass")], False),
    "a cancelled deadline does not fire": (
        ["hard_limit.arm(0.5)", "hard_limit.cancel()", "time.sleep(2.0)"], False),
    "a cancel inside a solve leaves nothing armed": (
        ["hard_limit.arm(0.5)", *solve(0.5, "hard_limit.cancel()", spin(2)), "time.sleep(2.0)"], False),
    "a task past its CPU budget ends, outside any solve (SIGPROF)": (
        ["hard_limit.arm(1.0, 120.0)", *spin(100)], -signal.SIGPROF),
    "a task that waits uses no CPU and is left to its wall deadline": (
        ["hard_limit.arm(120.0, 2.0)", "time.sleep(100.0)"], True),
    "a task that waits past its CPU budget in wall time goes on (a busy machine)": (
        ["hard_limit.arm(0.5, 120.0)", "time.sleep(2.0)"], False),
    "a cancelled budget does not fire": (
        ["hard_limit.arm(0.5, 120.0)", "hard_limit.cancel()", *spin(2)], False),
    "a SIGPROF handler (a profiler) makes the budget wall time": (
        ["import signal", "signal.signal(signal.SIGPROF, lambda *a: None)", "hard_limit.arm(1.0, 120.0)",
         "time.sleep(100.0)"], True),
    "a SIGVTALRM handler (a profiler) turns the solve limit off": (
        ["import signal", "signal.signal(signal.SIGVTALRM, lambda *a: None)", "hard_limit.arm(120.0)",
         *solve(0.2, spin(1))], False),
}


@pytest.mark.parametrize("name", list(CASES))
def test_hard_limits(name):
    lines, ends = CASES[name]
    prog = "\n".join(["import time", "from clio_reach.jump import hard_limit", *lines, "print('finished')", ""])
    run = subprocess.run([sys.executable, "-c", prog], capture_output=True, text=True, timeout=90)
    if ends:
        assert run.returncode != 0 and "finished" not in run.stdout, run.stderr
        assert ends is True or run.returncode == ends, run.returncode
    else:
        assert run.returncode == 0 and run.stdout.strip() == "finished", run.stderr
