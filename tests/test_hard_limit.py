"""Hard limits that end the process (clio_reach.jump.hard_limit): a task deadline (wall time),
and a limit on the CPU time of one native solve that cannot be interrupted otherwise.

Each case runs in a child process, since a limit that fires ends the process; SPIN uses CPU as
libfatrop's endless loop does.  No race with the wall clock: a limit that must fire is 0.5-3 s
against the 90-120 s a child may take, and one that must not fire is not armed, cancelled, or
gone with its solve (a CPU limit of 0.5 s after 2 s of CPU: it would have fired), so a slow
machine cannot change a result."""

from __future__ import annotations

import subprocess
import sys

import pytest

SPIN = "t = time.thread_time()\nwhile time.thread_time() - t < {s}:\n    pass"

CASES = {
    # (code, ends by a limit?)
    "a solve past its CPU limit ends the armed task": (
        "hard_limit.arm(120.0)\nwith hard_limit.native_solve(0.5):\n    " + SPIN.format(s=100).replace("\n", "\n    "), True),
    "a solve that waits uses no CPU and is left to the task deadline": (
        "hard_limit.arm(3.0)\nwith hard_limit.native_solve(0.5):\n    time.sleep(100.0)", True),
    "a solve's longer limit does not extend the task deadline": (
        "hard_limit.arm(3.0)\nwith hard_limit.native_solve(1000.0):\n    pass\ntime.sleep(100.0)", True),
    "after a solve its limit is gone": (
        "hard_limit.arm(120.0)\nwith hard_limit.native_solve(0.5):\n    pass\n" + SPIN.format(s=2), False),
    "a solve within its limit goes on": (
        "hard_limit.arm(120.0)\nwith hard_limit.native_solve(60.0):\n    " + SPIN.format(s=1).replace("\n", "\n    "), False),
    "an injected hang is ended by the solve's limit": (
        "hard_limit.arm(120.0)\nhard_limit.inject_hang()\nwith hard_limit.native_solve(0.5):\n    pass", True),
    "not armed, a solve has no limit": (
        "with hard_limit.native_solve(0.01):\n    time.sleep(1.0)", False),
    "not armed, an injected hang does nothing": (
        "hard_limit.inject_hang()\nhard_limit.cancel()\nwith hard_limit.native_solve(0.01):\n    pass", False),
    "a cancelled deadline does not fire": (
        "hard_limit.arm(0.5)\nhard_limit.cancel()\ntime.sleep(2.0)", False),
    "a cancel inside a solve leaves nothing armed": (
        "hard_limit.arm(0.5)\nwith hard_limit.native_solve(0.5):\n    hard_limit.cancel()\n    " + SPIN.format(s=2).replace("\n", "\n    ") + "\ntime.sleep(2.0)", False),
    "a SIGVTALRM handler (a profiler) turns the solve limit off": (
        "import signal\nsignal.signal(signal.SIGVTALRM, lambda *a: None)\nhard_limit.arm(120.0)\n"
        "with hard_limit.native_solve(0.2):\n    " + SPIN.format(s=1).replace("\n", "\n    "), False),
}


@pytest.mark.parametrize("name", list(CASES))
def test_hard_limits(name):
    code, ends = CASES[name]
    prog = "import time\nfrom clio_reach.jump import hard_limit\n" + code + "\nprint('finished')\n"
    run = subprocess.run([sys.executable, "-c", prog], capture_output=True, text=True, timeout=90)
    if ends:
        assert run.returncode != 0 and "finished" not in run.stdout, run.stderr
    else:
        assert run.returncode == 0 and run.stdout.strip() == "finished", run.stderr
