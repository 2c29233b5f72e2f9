"""The lines a sweep prints while it runs (clio_reach.sweeps.progress), on an injected clock."""

from __future__ import annotations

from clio_reach.sweeps.progress import SweepProgress, duration_text


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def test_opening_line_then_one_plain_line_every_30_s():
    clock, out = Clock(), []
    prog = SweepProgress(600, (0.5, 0.7), 2, "ipopt", write=out.append, clock=clock).start()
    assert out == ["sweep: 600 targets to plan (μ = 0.5, 0.7), 2 jobs, solver ipopt; "
                   "about 6 s (rough: 0.02 s a target per job)"]
    for _ in range(29):  # 10 targets a second, 3 reachable each: no line before 30 s
        clock.t += 1.0
        prog.advance(10, 3)
    assert len(out) == 1
    clock.t += 1.0
    prog.advance(10, 3)
    assert out[1] == "sweep: 300/600 targets (50 %), 90 reachable, 10 targets/s, about 30 s left"
    clock.t += 10.0
    prog.advance(100, 0)
    assert len(out) == 2  # the next line 30 s after the last one
    clock.t += 20.0
    prog.advance(0)
    assert len(out) == 3 and out[2].startswith("sweep: 400/600 targets (67 %), 90 reachable")
    assert all("\r" not in line and "\x1b" not in line for line in out)


def test_no_lines_with_progress_bars_nothing_when_quiet_or_nothing_to_do():
    clock, out = Clock(), []
    bars = SweepProgress(10, (0.7,), 1, "fatrop", lines=False, write=out.append, clock=clock).start()
    clock.t += 100.0
    bars.advance(5, 5)
    assert len(out) == 1 and "1 job," in out[0]   # the opening line only: the bars show the rest
    quiet = SweepProgress(10, (0.7,), 1, "ipopt", enabled=False, write=out.append, clock=clock).start()
    clock.t += 100.0
    quiet.advance(5)
    none = SweepProgress(0, (0.7,), 1, "ipopt", write=out.append, clock=clock).start()
    assert len(out) == 1 and none.total == 0


def test_durations_for_people():
    assert [duration_text(s) for s in (0.4, 42, 60, 185, 3600, 4800)] == \
        ["0 s", "42 s", "1 min", "3 min 5 s", "1 h", "1 h 20 min"]
