"""Frontier refinement (``clio-reach sweep --refine K``): after the grid sweep, bisect every edge
between a reachable grid target and an unreachable neighbour K times, so the frontier is known
2^K times finer along the grid lines at a cost that grows with the frontier's length, not the
region's area.

Which edges, the midpoints, how a verdict moves the bracket, and how the area and the outline
use the result: :mod:`clio_reach.sweeps.frontier` (numpy only; this module runs the solves).

Each midpoint is an ordinary target planned by the sweep's chain step
(:func:`clio_reach.sweeps.chains.run_chain`, through the sweep's worker task with its time
limit, crash handling and fault injection), warm-started from the reachable side of its
bracket: a :class:`~clio_reach.sweeps.chain_state.ChainState` holding the plan of the bracket's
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
from ..physics.targets import SurfaceGrid, target_point
from ..status import EXCLUDED, REACHABLE, UNREACHABLE
from .chain_state import ChainState
from .chains import worth_filling
from .grid_chains import default_jobs, sweep_axes
from .frontier import REFINE_COLUMN, edges, map_grid, midpoint, split_refined, status_lookup, walk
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
    if g.stack is None:  # a surface grid: (Y, Z) on the map, X on the surface plus the standoff
        return target_point(cfg, cfg.sweep.grid.standoff_m, point[0], point[1])
    return np.array(point[:3], float)


def run_refine(cfg: Config, out, levels: int, jobs: int = 0, progress: bool = True,
               backend: str | None = None, scheduler: str | None = None, **_ignored) -> list[RefineReport]:
    """Refine the frontier of the swept dataset ``out`` of ``cfg`` by ``levels`` bisections
    (module docstring); returns one :class:`RefineReport` per mu of ``cfg.sweep.mu``."""
    from .dispatch import RowBuffer, Task, open_workers, plan_tasks
    from .runner import _excluded_row, _lost_row
    from .workers import read_fault

    levels = check_refine(levels)
    reports = []
    if levels == 0:
        return reports
    jobs = check_jobs(default_jobs(jobs or cfg.sweep.jobs), "--jobs")  # as run_sweep: before anything
    fault = read_fault()
    store = SweepStore(out, resolve_config_hash(out, cfg), cfg.source_text, cfg.name)
    surface = isinstance(cfg.sweep.grid, SurfaceGrid)
    mirror = sweep_axes(cfg)[3]
    clear = [cfg.checks.wall_clearance_m] + [cfg.checks.obstacle_clearance_m] * len(cfg.scene.obstacles)
    with open_workers(cfg, store, jobs, backend, scheduler, fault, progress) as workers:
        for mu in cfg.sweep.mu:
            t0 = time.perf_counter()
            rep = RefineReport(mu=float(mu), levels=levels)
            rows = load_results(out, columns=["status", "mirrored", REFINE_COLUMN], mu=mu)
            rows = rows[~rows["mirrored"].fillna(False).astype(bool)]
            grid, refined = split_refined(rows)
            if not len(grid):
                reports.append(rep)
                continue
            g = map_grid(grid, surface=surface)
            sols = load_warm_starts(out, mu, store.config_hash)
            # a midpoint's own plan at the nearest mu refined before (as the sweep seeds a mu)
            others = [m for m in cfg.sweep.mu[:cfg.sweep.mu.index(mu)]]
            seed_mu = min(others, key=lambda m: (abs(m - mu), m)) if others else None
            seeds = load_warm_starts(out, seed_mu, store.config_hash) if seed_mu is not None else {}
            status_at = status_lookup(g, refined)
            runs = []
            for e in edges(g, projection_only=True):
                b = walk(g, e, status_at, levels)
                rep.edges += 1
                if b.next is None:
                    continue
                runs.append(_EdgeRun(e, b.lo, b.hi, b.level, list(b.los)))
            rep.pending = len(runs)

            def behind(run):
                """The grid node behind the edge's reachable end (for the secant), or None."""
                e = run.edge
                n = list(e.reach)
                n[e.axis] += e.reach[e.axis] - e.other[e.axis]
                if not 0 <= n[e.axis] < g.status.shape[e.axis] or g.status[tuple(n)] != REACHABLE:
                    return None
                return float((g.u, g.v)[e.axis][n[e.axis]])

            def run_label(run):
                return f"{g.axes[run.edge.axis][0]}={run.lo:g}"  # e.g. "y=1.25": the reachable end

            def task_of(run):
                m = midpoint(run.lo, run.hi)
                pf = _target(cfg, g, g.point(run.edge.reach, run.edge.axis, m))
                lo_at = _target(cfg, g, g.point(run.edge.reach, run.edge.axis, run.lo))
                sol = sols.get(_k3(lo_at))
                state = None
                if sol is not None:
                    prev = run.los[-2] if len(run.los) >= 2 else behind(run)
                    prev_at = None if prev is None else _target(cfg, g, g.point(run.edge.reach, run.edge.axis, prev))
                    prev_sol = None if prev_at is None else sols.get(_k3(prev_at))
                    state = ChainState(sol=sol, reached=True, sol_at=tuple(lo_at),
                                       prev_w=None if prev_sol is None else prev_sol[0],
                                       prev_at=None if prev_sol is None else tuple(prev_at))
                return Task("chain", [pf], [seeds.get(_k3(pf))], state=state, chain=run)

            stored_now = RowBuffer(store, mirror)  # every row stored as it arrives

            def store_row(row, run):
                row[REFINE_COLUMN] = run.level
                stored_now.add(row)

            def advance(run, status):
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
                if run.level > levels or midpoint(run.lo, run.hi) in (run.lo, run.hi):
                    return []
                return start(run)

            def start(run):
                """The edge's next task, or (an inadmissible midpoint) its excluded row."""
                task = task_of(run)
                pf = task.payload[0]
                why = ("no surface at this (Y, Z)" if not np.all(np.isfinite(pf))
                       else target_exclusion(cfg.scene, pf, clear, cfg.checks.landing_tol_m))
                if why:
                    store_row(_excluded_row(cfg, pf, mu, why), run)
                    rep.other_now += 1
                    return []
                return [task]

            def settle(run, pf, row, sol):
                """A midpoint's final row: stored, counted, and the edge moved on."""
                if sol is not None:
                    sols[_k3(pf)] = sol
                store_row(row, run)
                rep.planned_now += 1
                st = row["status"]
                rep.reachable_now += st == REACHABLE
                rep.unreachable_now += st == UNREACHABLE
                rep.other_now += st not in (REACHABLE, UNREACHABLE)
                return advance(run, st)

            def on_done(task, result):
                run = task.chain
                if task.kind == "fill":  # the hole-filling attempt from the reachable end's plan
                    (row, sol), = result
                    held, run.held = run.held, None
                    rep.replanned_now += 1
                    rep.replanned_reached += row is not None
                    return settle(run, task.payload[0][0], *((row, sol) if row is not None else held))
                (row, sol), = result[0]
                lo_sol = task.state.sol if task.state is not None else None
                if row["status"] not in (REACHABLE, EXCLUDED) and lo_sol is not None and \
                        worth_filling(row["status"], float(row.get("miss_distance_m") or math.nan), cfg):
                    run.held = (row, sol)  # kept unless the attempt from the neighbour's plan verifies
                    task.settles = False  # the attempt settles the midpoint
                    return [Task("fill", [(task.payload[0], [("refine:" + run_label(run), lo_sol)])],
                                  chain=run)]
                return settle(run, task.payload[0], row, sol)

            def on_lost(task, status, reason):
                run = task.chain
                if task.kind == "fill":  # the attempt was lost: the chain step's verdict stands
                    held, run.held = run.held, None
                    rep.replanned_now += 1
                    return settle(run, task.payload[0][0], *held)
                store_row(_lost_row(cfg, task.payload[0], mu, status, reason), run)
                rep.planned_now += 1
                rep.other_now += 1
                return []

            tasks = [t for run in runs for t in start(run)]
            plan_tasks(workers, tasks, mu, on_done, on_lost, desc=f"mu={mu:g} refine",
                       total=sum(levels - r.level + 1 for r in runs), rows=stored_now)
            store.compact(mu)
            stored = load_results(out, columns=[REFINE_COLUMN], mu=mu)
            rep.refined_rows = int((stored[REFINE_COLUMN].fillna(0) > 0).sum())
            rep.wall_time_s = time.perf_counter() - t0
            reports.append(rep)
    return reports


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
