"""A loky worker ends itself when its client dies, however the client dies (SIGKILL included).

This module is the workers' initializer and imports nothing but the standard library: a worker
unpickles (imports) its initializer before it runs it, so a heavy module here (casadi, numpy)
would leave a window of seconds, longer on a busy machine, in which an orphaned worker keeps
importing instead of ending.  The planning code is imported later, with the first task
(:mod:`clio_reach.sweeps.workers`), while the watch already runs.

Why not ``prctl(PR_SET_PDEATHSIG)``: its signal comes when the *thread* that forked the worker
ends, and loky forks replacement workers from its manager thread, whose end would then kill
healthy workers; and it is not sent at all when the client died before the call.  Loky's own
resource trackers end when the last process holding their pipe (the client, the workers) is
gone, so they follow the workers.
"""

from __future__ import annotations

import os
import signal
import threading
import time

PARENT_POLL_S = 0.5  # how often a worker checks that its client is alive [s]


def worker_init(client_pid: int | None = None) -> None:
    """loky worker initializer: Ctrl-C in a terminal reaches the whole process group; the
    workers ignore it and the client stops them.  A worker ends itself within about a second
    when the client ``client_pid`` dies, even of SIGKILL (:func:`exit_with_parent`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_with_parent(client_pid)


def exit_with_parent(parent_pid: int | None = None, poll_s: float = PARENT_POLL_S) -> None:
    """End this process (``os._exit(0)``) as soon as it is no longer a child of ``parent_pid``
    (default: its parent now).

    The test is ``os.getppid() == parent_pid``: a dead parent's children are re-parented (to
    init or a subreaper) the moment it dies, even while it stays a zombie that nobody has reaped
    -- a test with ``kill(pid, 0)`` would take such a zombie for alive (seen: orphans asleep for
    minutes behind a caller that read the dead client's pipes before reaping it), and a re-used
    pid for its owner.  Checked once now (the client may have died while this worker was
    starting: then it ends at once) and every ``poll_s`` seconds by a daemon thread, which runs
    whenever the worker waits, sleeps or is between solves; a solve hung in native code is ended
    by the task's hard deadline anyway.  A dead client writes no results, so nothing is lost.
    """
    parent_pid = parent_pid or os.getppid()

    def alive() -> bool:
        return os.getppid() == parent_pid

    if not alive():
        os._exit(0)

    def watch():
        while alive():
            time.sleep(poll_s)
        os._exit(0)

    threading.Thread(target=watch, name="clio-reach-parent-watch", daemon=True).start()
