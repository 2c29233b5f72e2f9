"""Growing one lift-off node's region of a jump graph (:mod:`clio_reach.sweeps.graph`), round by
round, with no worker idle at a round's end.

Notation: R_0 is the first round (the seed regions' targets and the node's lattice neighbours);
R_{r+1} is every lattice neighbour, not planned yet, of a target R_r found reachable; a target of
R_{r+1} starts from its reachable lattice neighbours' plans (:func:`~clio_reach.sweeps.grow.
_neighbour_state`) as they are when R_r has ended: the plans of R_0 ... R_r, never of R_{r+1}.
So its start does not depend on the order the tasks end in, and the rows do not depend on the
machine's speed (tested: a growing without rounds, each verified target's neighbours queued at
once, stored other rows in two runs of the 143-node plane graph, 13 256 and 13 257 edges).

Waiting for the whole of R_r before starting R_{r+1} left workers idle while a round's last
targets (near misses: their fine and hard solves, ~0.5 s) ran.  :class:`Rounds` starts a target
of R_{r+1} as soon as its start is what it would be at R_r's end: every target of R_{r-1} has
ended (so R_r, and whether the target is in R_{r+1} at all, is known) and the targets of R_r its
start reads (:func:`~clio_reach.sweeps.grow.neighbour_state_cells`) have ended; its start is
read from the plans of rounds up to r alone (:class:`_Upto`).  The tasks and their starts are
those of the rounds one after the other, so are the rows.
"""

from __future__ import annotations

import numpy as np

from .dataset import point_key

FLUSH_ROWS = 64  # rows are stored at least this often


class _Upto:
    """The plans ``sols`` (target -> plan) seen as at the end of round ``r``: a target planned in
    a later round of this growing (``level``: target -> its round) is not there."""

    def __init__(self, sols, level, r):
        self.sols, self.level, self.r = sols, level, r

    def __contains__(self, t):
        return t in self.sols and self.level.get(t, -1) <= self.r

    def __getitem__(self, t):
        if t not in self:
            raise KeyError(t)
        return self.sols[t]


class Rounds:
    """The rounds of one node's growing (module docstring): which target is in which round, which
    have not ended, and the next round's targets not started yet.  ``start`` makes the tasks of a
    round's targets; ``ended`` records a target's end and returns the tasks it lets start."""

    def __init__(self, ncfg, key, at, admissible, status, sols, seeds, steps, tried_now):
        self.ncfg, self.admissible, self.status, self.sols = ncfg, admissible, status, sols
        self.seeds, self.steps, self.tried_now = seeds, steps, tried_now
        self.at, self.index = at, {v: k for k, v in at.items()}
        self.ny, self.nz = len(ncfg.sweep.grid.y_m), len(ncfg.sweep.grid.z_m)
        self.level: dict = {}     # target -> its round
        self.pending: dict = {}   # round -> its targets not ended
        self.cur = 0              # the lowest round with targets not ended: every earlier one has ended
        self.next: list = []      # R_{cur+1}'s targets not started yet
        self.later: list = []     # R_{cur+1}'s targets ended reachable: R_{cur+2}'s sources

    @property
    def count(self) -> int:
        """The rounds started."""
        return len(self.pending)

    def fresh(self, t) -> bool:
        """Whether target ``t`` is one to plan (not tried in this run, not stored, or stored with a
        verdict planned again: ``timeout``, ``error``), marked tried if so."""
        from ..status import RETRIED_ON_RESUME

        ok = (t is not None and t in self.admissible and t not in self.tried_now
              and (t not in self.status or self.status[t] in RETRIED_ON_RESUME))
        if ok:
            self.tried_now.add(t)
        return ok

    def first(self, key, firsts) -> list:
        """R_0's targets: ``firsts`` (the seed regions', the probe's), then the lattice neighbours of
        lift-off node ``key`` and of every stored reachable target, each one to plan."""
        from ..status import REACHABLE

        new = [t for t in sorted(firsts) if self.fresh(t)]
        sources = [key] + [self.index[k] for k, s in self.status.items() if s == REACHABLE and k in self.index]
        new += [self.at.get(n) for src in sources for n in self._lattice(src) if self.fresh(self.at.get(n))]
        return new

    def start(self, targets, r) -> list:
        """The tasks of ``targets`` in round ``r``, each from the plans of the rounds before it."""
        from .dispatch import Task
        from .grow import _neighbour_state

        view = _Upto(self.sols, self.level, r - 1)
        self.pending.setdefault(r, set()).update(targets)
        self.level.update((t, r) for t in targets)
        return [Task("chain", [np.array(t)], [None], state=_neighbour_state(t, view, self.steps, self.ncfg)
                     or _moved(self.seeds, t)) for t in sorted(targets)]

    def ended(self, t, reachable: bool) -> list:
        """Target ``t`` has ended (``reachable``: verified): the tasks that may start now."""
        from .grow import neighbour_state_cells

        r = self.level[t]
        self.pending[r].discard(t)
        if reachable:
            if r == self.cur:
                self._found(t)
            else:
                self.later.append(t)
        tasks = []
        while True:
            busy = self.pending[self.cur]
            ready = [c for c in self.next
                     if busy.isdisjoint(neighbour_state_cells(c, self.steps, self.ncfg))]
            if ready:
                started = set(ready)
                self.next = [c for c in self.next if c not in started]
                tasks += self.start(ready, self.cur + 1)
            if busy:
                return tasks
            # round cur has ended and every target of the next one has started: it is current
            self.cur += 1
            if self.cur not in self.pending:
                return tasks
            found, self.later = self.later, []
            for f in found:
                self._found(f)

    def _found(self, t) -> None:
        """``t`` (of the current round) is reachable: its lattice neighbours to plan are the next
        round's."""
        if t in self.index:
            self.next += [self.at.get(n) for n in self._lattice(self.index[t]) if self.fresh(self.at.get(n))]

    def _lattice(self, node):
        iy, iz = node
        return [(iy + dy, iz + dz) for dy, dz in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if 0 <= iy + dy < self.ny and 0 <= iz + dz < self.nz]


def _moved(seeds, t):
    """The chain state of target ``t`` from the neighbouring lift-off node's moved plan (its start
    with a chain's iteration cap, :data:`clio_reach.jump.pipeline.CHAIN_MAX_ITER`: a moved plan
    needs more than a plan at another mu), or None."""
    from ..jump.warm_start import ChainState

    return ChainState(sol=seeds[t], reached=True, sol_at=t) if t in seeds else None


def grow_rounds(ncfg, store, workers, key, at, admissible, status, sols, seeds, steps, mu, rep, tried_now,
                firsts=()) -> bool:
    """Rounds of growing outward from lift-off node ``key`` until no new target is reachable
    (module docstring), the first one with the targets ``firsts`` too (the neighbouring lift-off
    nodes' regions, or the probe's); updates ``status``, ``sols`` and ``tried_now`` (the targets
    planned in this run: none twice) in place, and ``rep``'s counts.  True when anything was
    planned.  The rows are stored every :data:`FLUSH_ROWS` and when growing ends (Ctrl-C
    included): growing reads nothing from the store."""
    from ..status import REACHABLE
    from .dispatch import RowBuffer, plan_tasks
    from .runner import MuReport, _lost_row

    rounds = Rounds(ncfg, key, at, admissible, status, sols, seeds, steps, tried_now)
    first = rounds.first(key, firsts)
    if not first:
        return False
    rows = RowBuffer(store, False, every=FLUSH_ROWS, on_existing="replace")

    def keep(row, sol):
        rep.solves += int(row.get("attempts") or 0)
        t = point_key(row["x_m"], row["y_m"], row["z_m"])
        status[t] = row["status"]
        if sol is not None:
            sols[t] = sol
        rows.add(row)
        return t

    def on_done(task, result):
        more = [rounds.ended(keep(row, sol), row["status"] == REACHABLE) for row, sol in result[0]]
        return [m for ms in more for m in ms]

    def on_lost(task, st, reason):
        more = [rounds.ended(keep(_lost_row(ncfg, q, mu, st, reason), None), False) for q in task.payload]
        return [m for ms in more for m in ms]

    try:
        plan_tasks(workers, rounds.start(first, 0), mu, on_done, on_lost, MuReport(mu=mu),
                   desc=f"mu={mu:g} lift-off {key}", follow_ups="new")
    finally:
        rows.flush()
        rep.rounds += rounds.count
        rep.planned += len(rounds.level)
    return True
