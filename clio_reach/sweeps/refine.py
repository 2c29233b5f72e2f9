"""Frontier refinement (``clio-reach sweep --refine K``): after the grid sweep, bisect every edge
between a reachable grid target and an unreachable neighbour K times, so the frontier is known
2^K times finer along the grid lines at a cost that grows with the frontier's length, not the
region's area.

Which edges, the midpoints, how a verdict moves the bracket, and how the area and the outline
use the result: :mod:`clio_reach.sweeps.frontier` (numpy only; this module runs the solves).

Each midpoint is an ordinary target planned by the sweep's chain step
(:func:`clio_reach.sweeps.chains.run_chain`, through the sweep's worker task with its time
limit, crash handling and fault injection), warm-started from the reachable side of its
bracket: a :class:`~clio_reach.jump.warm_start.ChainState` holding the plan of the bracket's
reachable end (with its duals) and the plan before it on the same line (the grid target behind
the edge's reachable end, then the previous reachable midpoint), so the chain's secant
predictor extrapolates along the edge; a midpoint planned at the nearest mu refined before is
seeded with that plan too, as the sweep seeds a mu.  A midpoint that this step does not reach is re-planned
from the reachable end's plan as the sweep's hole filling re-plans a grid target from its
neighbours' (:func:`clio_reach.sweeps.chains.fill_holes`: the miss-distance OCP, then the hard
terminal constraint; unless :func:`~clio_reach.sweeps.chains.worth_filling` says its screened
miss is out of reach): measured on a rough wall, the cold screens of a midpoint found misses of
about 1 m beside a reachable neighbour.  The edges are independent: each is a chain of up to K
midpoints (one or two tasks each), all edges in flight together.

Every result is stored as it arrives, as an ordinary row with ``refine_level`` = its bisection
level (grid rows: 0), its warm start beside it; on a mirrored sweep the +Y half is refined and
its rows are mirrored.  A run killed half-way and started again walks every edge through the
stored rows and goes on where it stopped (``timeout`` / ``error`` rows are planned again);
running ``--refine 3`` after ``--refine 2`` plans only the third level.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..config import Config, check_jobs
from ..errors import InputError
from ..physics.scene import target_exclusion
from ..physics.targets import SurfaceGrid
from ..status import EXCLUDED, REACHABLE, UNREACHABLE
from ..jump.warm_start import ChainState
from .chains import worth_filling
from .grid_chains import default_jobs, sweep_axes
from .frontier import REFINE_COLUMN, edges, is_surface, map_grid, midpoint, split_refined, status_lookup, walk
from .grid_edges import wall_target
from .store import SweepStore, load_results, load_warm_starts, resolve_config_hash
from .workers import _k3

MAX_REFINE = 10  # bisection levels a sweep may ask for (2^10 = 1024 times finer)


def check_refine(levels, fieldname: str = "--refine") -> int:
    """The number of bisection levels, 0..:data:`MAX_REFINE` (InputError otherwise)."""
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or not 0 <= levels <= MAX_REFINE:
        raise InputError(fieldname, levels, f"an integer from 0 to {MAX_REFINE} (bisection levels)")
    return int(levels)


@dataclass
class RefineReport:
    """One mu's refinement: edges bisected (``edges``: all of them; ``pending``: with a level
    still to plan at the start), midpoints planned now and their verdicts, refined rows stored
    in all (this run and earlier ones)."""

    mu: float
    levels: int
    edges: int = 0
    pending: int = 0
    planned_now: int = 0
    reachable_now: int = 0
    unreachable_now: int = 0
    other_now: int = 0
    replanned_now: int = 0      # midpoints re-planned from the reachable end's plan (a fill task each)
    replanned_reached: int = 0  # ... of which that attempt reached
    refined_rows: int = 0
    wall_time_s: float = 0.0


@dataclass(eq=False)
class _EdgeRun:
    """The client's record of one edge being bisected."""

    edge: object
    lo: float
    hi: float
    level: int
    los: list = field(default_factory=list)   # the reachable ends so far (coordinates [m]), in order
    held: tuple | None = None                 # a midpoint's (row, solution) while it is re-planned


def _target(cfg: Config, g, point) -> np.ndarray:
    """The 3-D target [m] of a map point (u, v, s) (module docstring of frontier)."""
    if g.stack is None:  # a wall grid: (Y, Z) on the map (grid_edges.wall_target gives X)
        return wall_target(cfg, point[0], point[1])
    return np.array(point[:3], float)


def run_refine(cfg: Config, out, levels: int, jobs: int = 0, progress: bool = True,
               backend: str | None = None, scheduler: str | None = None, **_ignored) -> list[RefineReport]:
    """Refine the frontier of the swept dataset ``out`` of ``cfg`` by ``levels`` bisections
    (module docstring); returns one :class:`RefineReport` per mu of ``cfg.sweep.mu``."""
    from .dispatch import open_workers
    from .workers import read_fault

    levels = check_refine(levels)
    reports = []
    if levels == 0:
        return reports
    jobs = check_jobs(default_jobs(jobs or cfg.sweep.jobs), "--jobs")  # as run_sweep: before anything
    fault = read_fault()
    store = SweepStore(out, resolve_config_hash(out, cfg), cfg.source_text, cfg.name)
    with open_workers(cfg, store, jobs, backend, scheduler, fault, progress) as workers:
        for mu in cfg.sweep.mu:
            reports.append(_MuRefinement(cfg, out, store, mu, levels).run(workers))
    return reports


class _MuRefinement:
    """The refinement of one mu: its edges' bisections, as tasks on the sweep's workers."""

    def __init__(self, cfg: Config, out, store, mu: float, levels: int):
        self.cfg, self.out, self.store, self.mu, self.levels = cfg, out, store, mu, levels
        self.rep = RefineReport(mu=float(mu), levels=levels)
        self.mirror = sweep_axes(cfg)[3]
        self.clear = [cfg.checks.wall_clearance_m] + [cfg.checks.obstacle_clearance_m] * len(cfg.scene.obstacles)

    def run(self, workers) -> RefineReport:
        from .dispatch import RowBuffer, plan_tasks

        cfg, out, mu, rep = self.cfg, self.out, self.mu, self.rep
        t0 = time.perf_counter()
        rows = load_results(out, columns=["status", "mirrored", REFINE_COLUMN], mu=mu)
        rows = rows[~rows["mirrored"].fillna(False).astype(bool)]
        grid, refined = split_refined(rows)
        if not len(grid):
            return rep
        self.g = g = map_grid(grid, surface=isinstance(cfg.sweep.grid, SurfaceGrid) or is_surface(grid))  # a one-X box grid: a wall grid
        self.sols = load_warm_starts(out, mu, self.store.config_hash)
        # a midpoint's own plan at the nearest mu refined before (as the sweep seeds a mu)
        others = [m for m in cfg.sweep.mu[:cfg.sweep.mu.index(mu)]]
        seed_mu = min(others, key=lambda m: (abs(m - mu), m)) if others else None
        self.seeds = load_warm_starts(out, seed_mu, self.store.config_hash) if seed_mu is not None else {}
        status_at = status_lookup(g, refined)
        runs = []
        for e in edges(g, projection_only=True):
            b = walk(g, e, status_at, self.levels)
            rep.edges += 1
            if b.next is None:
                continue
            runs.append(_EdgeRun(e, b.lo, b.hi, b.level, list(b.los)))
        rep.pending = len(runs)
        self.stored_now = RowBuffer(self.store, self.mirror)  # every row stored as it arrives
        tasks = [t for run in runs for t in self.start(run)]
        plan_tasks(workers, tasks, mu, self.on_done, self.on_lost, desc=f"mu={mu:g} refine",
                   total=sum(self.levels - r.level + 1 for r in runs), rows=self.stored_now)
        self.store.compact(mu)
        stored = load_results(out, columns=[REFINE_COLUMN], mu=mu)
        rep.refined_rows = int((stored[REFINE_COLUMN].fillna(0) > 0).sum())
        rep.wall_time_s = time.perf_counter() - t0
        return rep

    def behind(self, run):
        """The grid node behind the edge's reachable end (for the secant), or None."""
        e, g = run.edge, self.g
        n = list(e.reach)
        n[e.axis] += e.reach[e.axis] - e.other[e.axis]
        if not 0 <= n[e.axis] < g.status.shape[e.axis] or g.status[tuple(n)] != REACHABLE:
            return None
        return float((g.u, g.v)[e.axis][n[e.axis]])

    def run_label(self, run) -> str:
        return f"{self.g.axes[run.edge.axis][0]}={run.lo:g}"  # e.g. "y=1.25": the reachable end

    def point(self, run, at) -> np.ndarray:
        return _target(self.cfg, self.g, self.g.point(run.edge.reach, run.edge.axis, at))

    def task_of(self, run):
        from .dispatch import Task

        pf = self.point(run, midpoint(run.lo, run.hi))
        lo_at = self.point(run, run.lo)
        sol = self.sols.get(_k3(lo_at))
        state = None
        if sol is not None:
            prev = run.los[-2] if len(run.los) >= 2 else self.behind(run)
            prev_at = None if prev is None else self.point(run, prev)
            prev_sol = None if prev_at is None else self.sols.get(_k3(prev_at))
            state = ChainState(sol=sol, reached=True, sol_at=tuple(lo_at),
                               prev_w=None if prev_sol is None else prev_sol[0],
                               prev_at=None if prev_sol is None else tuple(prev_at))
        return Task("chain", [pf], [self.seeds.get(_k3(pf))], state=state, chain=run)

    def store_row(self, row, run) -> None:
        row[REFINE_COLUMN] = run.level
        self.stored_now.add(row)

    def advance(self, run, status) -> list:
        """Move the bracket by the midpoint's verdict; the edge's next task or none."""
        m = midpoint(run.lo, run.hi)
        if status == REACHABLE:
            run.lo = m
            run.los.append(m)
        elif status == UNREACHABLE:
            run.hi = m
        else:  # solver_failed, excluded, timeout, error: the edge ends (for this run)
            return []
        run.level += 1
        if run.level > self.levels or midpoint(run.lo, run.hi) in (run.lo, run.hi):
            return []
        return self.start(run)

    def start(self, run) -> list:
        """The edge's next task, or (an inadmissible midpoint) its excluded row."""
        from .runner import _excluded_row

        task = self.task_of(run)
        pf = task.payload[0]
        why = ("no surface at this (Y, Z)" if not np.all(np.isfinite(pf))
               else target_exclusion(self.cfg.scene, pf, self.clear, self.cfg.checks.landing_tol_m))
        if why:
            self.store_row(_excluded_row(self.cfg, pf, self.mu, why), run)
            self.rep.other_now += 1
            return []
        return [task]

    def settle(self, run, pf, row, sol) -> list:
        """A midpoint's final row: stored, counted, and the edge moved on."""
        rep = self.rep
        if sol is not None:
            self.sols[_k3(pf)] = sol
        self.store_row(row, run)
        rep.planned_now += 1
        st = row["status"]
        rep.reachable_now += st == REACHABLE
        rep.unreachable_now += st == UNREACHABLE
        rep.other_now += st not in (REACHABLE, UNREACHABLE)
        return self.advance(run, st)

    def on_done(self, task, result) -> list:
        from .dispatch import Task

        run = task.chain
        if task.kind == "fill":  # the hole-filling attempt from the reachable end's plan
            (row, sol), = result
            held, run.held = run.held, None
            self.rep.replanned_now += 1
            self.rep.replanned_reached += sol is not None
            # reachable, or a timeout (a clock stopped it), else the chain step's verdict
            return self.settle(run, task.payload[0][0], *((row, sol) if row is not None else held))
        (row, sol), = result[0]
        lo_sol = task.state.sol if task.state is not None else None
        if row["status"] not in (REACHABLE, EXCLUDED) and lo_sol is not None and \
                worth_filling(row["status"], float(row.get("miss_distance_m") or math.nan), self.cfg):
            run.held = (row, sol)  # kept unless the attempt from the neighbour's plan verifies
            task.settles = False  # the attempt settles the midpoint
            return [Task("fill", [(task.payload[0], [("refine:" + self.run_label(run), lo_sol)])], chain=run)]
        return self.settle(run, task.payload[0], row, sol)

    def on_lost(self, task, status, reason) -> list:
        from .runner import _lost_row

        run = task.chain
        if task.kind == "fill":  # the attempt was lost: the midpoint is lost (retried on resume)
            run.held = None
            self.rep.replanned_now += 1
            return self.settle(run, task.payload[0][0], _lost_row(self.cfg, task.payload[0][0], self.mu,
                                                                  status, reason), None)
        self.store_row(_lost_row(self.cfg, task.payload[0], self.mu, status, reason), run)
        self.rep.planned_now += 1
        self.rep.other_now += 1
        return []


def format_refine(reports: list[RefineReport]) -> str:
    """The refinement's lines of the sweep report."""
    if not reports:
        return ""
    lines = [f"{'mu':>5} {'refine':>6} {'edges':>6} {'pending':>8} {'planned now':>11} {'reachable':>10} "
             f"{'unreachable':>11} {'other':>6} {'re-planned':>10} {'refined rows':>12} {'wall [s]':>9}"]
    for r in reports:
        lines.append(f"{r.mu:>5g} {r.levels:>6d} {r.edges:>6d} {r.pending:>8d} {r.planned_now:>11d} "
                     f"{r.reachable_now:>10d} {r.unreachable_now:>11d} {r.other_now:>6d} "
                     f"{f'{r.replanned_reached}/{r.replanned_now}':>10} {r.refined_rows:>12d} {r.wall_time_s:>9.1f}")
    lines.append("re-planned: midpoints the chain step did not reach, planned again from the reachable end's "
                 "plan (reached / tried)")
    return "\n".join(lines)


__all__ = ["MAX_REFINE", "RefineReport", "check_refine", "format_refine", "run_refine"]
