"""What a long sweep prints while it runs, for a log as for a terminal.

:class:`SweepProgress` prints one opening line when a sweep starts (targets to plan, mu values,
jobs, solver and a rough estimate of the time) and, when no progress bar is drawn (stderr is not
a terminal: ``make``, a batch job, output to a file), one plain line every
:data:`EVERY_S` seconds while results arrive::

    sweep: 4428 targets to plan (mu = 0.5, 0.7), 2 jobs, solver ipopt; about 1 min (rough: 0.02 s a target per job)
    sweep: 1200/4428 targets (27 %), 350 reachable, 41 targets/s, about 1 min 19 s left

No carriage returns, no escape codes: every line stands alone in a log.  The clock is injected
(``clock``), so the timing of the lines is tested without waiting.
"""

from __future__ import annotations

import sys
import time

#: seconds between two progress lines in a log
EVERY_S = 30.0
#: rough solve time of one sweep target on one worker [s] (warm-started chains), for the opening
#: line's estimate before any result has arrived
TARGET_S = 0.02


def duration_text(seconds: float) -> str:
    """``42 s``, ``3 min 5 s``, ``1 h 20 min``: a duration [s] for people."""
    s = max(0, int(round(seconds)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min" + (f" {s % 60} s" if s % 60 else "")
    return f"{s // 3600} h" + (f" {s % 3600 // 60} min" if s % 3600 // 60 else "")


class SweepProgress:
    """The opening line and the periodic progress lines of one sweep (module docstring).

    ``total``: targets to plan in this run; ``mus``: the friction coefficients; ``jobs``: worker
    processes; ``solver``: the NLP solver's name.  ``lines``: print the periodic lines (the
    opening line is printed whenever ``enabled``); ``write(text)`` prints one line (default: to
    stderr); ``clock()`` the time [s] (default :func:`time.monotonic`)."""

    def __init__(self, total: int, mus, jobs: int, solver: str, lines: bool = True, enabled: bool = True,
                 write=None, clock=time.monotonic, every_s: float = EVERY_S):
        self.total, self.mus, self.jobs, self.solver = int(total), tuple(mus), max(int(jobs), 1), str(solver)
        self.lines, self.enabled = bool(lines) and enabled, bool(enabled)
        self.write = write or (lambda text: print(text, file=sys.stderr, flush=True))
        self.clock, self.every_s = clock, float(every_s)
        self.done = self.reachable = 0
        self.t0 = self.last = None

    @classmethod
    def for_sweep(cls, cfg, chains, done: set, jobs: int, progress, **kw) -> "SweepProgress":
        """The progress of :func:`clio_reach.sweeps.runner.run_sweep`: the targets of ``chains``
        at every mu of ``cfg`` not in ``done`` (store keys), and what ``progress`` asks for:
        True (progress bars: the opening line only), False (no bars: plain lines as well), None
        (quiet: nothing)."""
        from .store import target_key

        total = sum(1 for mu in cfg.sweep.mu for c in chains for p in c.targets if target_key(mu, *p) not in done)
        return cls(total, cfg.sweep.mu, jobs, cfg.ocp.solver, lines=progress is False, enabled=progress is not None,
                   **kw).start()

    def opening(self) -> str:
        mus = ", ".join(f"{m:g}" for m in self.mus)
        est = duration_text(self.total * TARGET_S / self.jobs)
        return (f"sweep: {self.total} targets to plan (μ = {mus}), {self.jobs} job{'s' * (self.jobs != 1)}, "
                f"solver {self.solver}; about {est} (rough: {TARGET_S:g} s a target per job)")

    def start(self) -> "SweepProgress":
        """Print the opening line (nothing to plan: nothing printed) and start the clock."""
        self.t0 = self.last = self.clock()
        if self.enabled and self.total:
            self.write(self.opening())
        return self

    def line(self) -> str:
        """The progress line now: done/total, reachable so far, rate and the time left."""
        elapsed = max(self.clock() - self.t0, 1e-9)
        rate = self.done / elapsed
        pct = 100.0 * self.done / self.total if self.total else 100.0
        left = f"about {duration_text((self.total - self.done) / rate)} left" if rate > 0 else "time left unknown"
        return (f"sweep: {self.done}/{self.total} targets ({pct:.0f} %), {self.reachable} reachable, "
                f"{rate:.3g} targets/s, {left}")

    def advance(self, n: int, reachable: int = 0) -> None:
        """``n`` more targets have a result, ``reachable`` of them reachable; a line when
        :attr:`every_s` has passed since the last one."""
        if self.t0 is None:
            self.start()
        self.done += int(n)
        self.reachable += int(reachable)
        now = self.clock()
        if self.lines and now - self.last >= self.every_s:
            self.last = now
            self.write(self.line())
