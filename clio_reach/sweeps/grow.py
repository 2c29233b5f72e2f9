"""Growing the grid until the reachable region closes (``sweep --grow``, ``[sweep.grow]``).

A sweep tries a finite grid; where reachable targets lie on one of its outer faces the region
goes on beyond it (:mod:`clio_reach.sweeps.grid_edges`) and its areas are lower bounds.  After
the sweep, :func:`grow_sweep` repeats *rounds*:

1. the faces that reachable targets of any mu lie on (:func:`~clio_reach.sweeps.grid_edges.touched_faces`,
   on the rows stored so far: the union of every grid swept into the dataset);
2. each such face gets one more grid line at the same spacing, unless a limit stops it
   (:func:`face_limit`): the wall (the new X would put a target closer to the wall than the
   lift-off point stands off it), the anchor (the new Z is not below the lowest anchor less
   ``ocp.anchor_margin_m``), the maximum extent (``sweep.grow.x_m`` / ``y_m`` / ``z_m``), no
   spacing (an axis of one line, e.g. the X of a surface grid), ``sweep.grow.max_layers`` lines
   added to that face, or the sweep's size cap (``--max-targets``);
3. the targets of the grown box not stored yet are planned at every mu, each as a one-target
   chain warm-started from the stored plan of a reachable grid neighbour (the one two steps in
   along the same line, when reachable too, gives the chain's secant predictor), cold when it
   has none; the target of the same key at the nearest mu done is its quick start, as in a sweep;
4. hole filling (:func:`clio_reach.sweeps.runner._fill_holes`) of the new targets, and of the
   old ones from the newly reachable neighbours only (the pairs tried before are not tried
   again).

The rounds end when no face is cut, or every cut face is stopped by a limit, and every target
of the grid grown so far has a final row; the report says which.  A round cut short (the run
killed or interrupted: its new lines are in the stored rows, so its faces count as grown) or
grown targets lost (``timeout``, ``error``) are planned again by one more round on the same grid
when the same command runs again (:func:`_not_done`); what a run's own rounds lose waits for
the next run, as in a sweep.  The grid stays a box (every line of each axis crossed with every line of the others),
at every mu of the config, so the summary's cells and the maps are those of a uniform grid.
The grid is not part of the result hash (:meth:`clio_reach.config.Config.result_hash`): the grown
grid resumes into the same dataset, and a second ``sweep --grow`` plans nothing already stored.
On a surface grid (:class:`~clio_reach.physics.targets.SurfaceGrid`) the grid grows in Y and Z along
the surface.  Y grows on both sides at once (a grid's Y values are symmetric about 0,
:func:`clio_reach.sweeps.grid_chains.sweep_axes`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..config.grow import GrowSettings, parse_grow  # noqa: F401 - parse_grow re-exported
from ..errors import InputError
from ..keys import KEY_DECIMALS as _R, key_round as _r

FLUSH_ROWS = 64  # new rows are stored at least this often (a killed grow loses at most these)


# --- the grid: its lines, its faces and their limits --------------------------------------------------


def union_axes(cfg, df) -> dict:
    """{"x", "y", "z": sorted lines [m]} of the box grid holding the config's grid and every
    row of ``df``: Y as the values >= 0 (mirrored or swept on both sides alike); on a surface
    grid X is the standoff alone."""
    from ..physics.targets import SurfaceGrid

    g = cfg.sweep.grid
    surface = isinstance(g, SurfaceGrid)
    axes = {"x": {_r(v) for v in g.x_m}, "y": {abs(_r(v)) for v in g.y_m}, "z": {_r(v) for v in g.z_m}}
    if len(df):  # (df: rows with x_m, y_m, z_m; or [] for the config's grid alone)
        if not surface:
            axes["x"] |= set(np.round(df["x_m"].astype(float).to_numpy(), _R).tolist())
        axes["y"] |= set(np.abs(np.round(df["y_m"].astype(float).to_numpy(), _R)).tolist())
        axes["z"] |= set(np.round(df["z_m"].astype(float).to_numpy(), _R).tolist())
    return {k: sorted(v + 0.0 for v in vals) for k, vals in axes.items()}


def with_axes(cfg, axes: dict):
    """``cfg`` with the grid of the lines ``axes`` (the same kind of grid; the rest unchanged)."""
    from ..physics.targets import SurfaceGrid

    g = cfg.sweep.grid
    if isinstance(g, SurfaceGrid):
        grid = dataclasses.replace(g, y_m=tuple(axes["y"]), z_m=tuple(axes["z"]))
    else:
        grid = dataclasses.replace(g, x_m=tuple(axes["x"]), y_m=tuple(axes["y"]), z_m=tuple(axes["z"]))
    return dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, grid=grid))


def _step(lines) -> float:
    d = np.diff(np.asarray(lines, float))
    return _r(d.min()) if d.size else math.nan  # the spacing to 1 um (0.377, not 0.3769999999999998)


def face_limit(cfg, settings: GrowSettings, face: str, beyond_m: float, axes: dict, added: int) -> str | None:
    """Why the face ``face`` (:data:`clio_reach.sweeps.grid_edges.FACES`) cannot get the grid line
    ``beyond_m`` [m] (see the module docstring), or None when it can."""
    k = face[0]
    if len(axes[k]) < 2 or not math.isfinite(beyond_m):
        return f"a single grid line along {k.upper()} (no spacing to grow by)"
    if face == "z_max":
        z_top = min(a.position_m[2] for a in cfg.robot.ropes)
        if beyond_m >= min(z_top - cfg.ocp.anchor_margin_m, 0.0):
            return (f"anchor (Z = {beyond_m:g} m is not below the anchor's Z = {z_top:g} m less "
                    f"ocp.anchor_margin_m = {cfg.ocp.anchor_margin_m:g} m)")
    if face == "x_min":
        standoff = float(cfg.scene.distances(np.asarray(cfg.p0_m, float))[0])
        pts = np.array([[beyond_m, y, z] for y in axes["y"] for z in axes["z"]], float)
        d = min(float(cfg.scene.distances(p)[0]) for p in pts)
        if d <= standoff:
            return (f"wall (X = {beyond_m:g} m puts targets {d:.3g} m from the wall, not beyond the "
                    f"lift-off point's standoff of {standoff:.3g} m)")
    bounds = getattr(settings, f"{k}_m")
    if k == "y":
        beyond_m = abs(beyond_m)
        if bounds is not None and not (bounds[0] <= -beyond_m and beyond_m <= bounds[1]):
            return f"max extent (sweep.grow.y_m = [{bounds[0]:g}, {bounds[1]:g}] m; |Y| = {beyond_m:g} m)"
    elif bounds is not None and not bounds[0] <= beyond_m <= bounds[1]:
        return f"max extent (sweep.grow.{k}_m = [{bounds[0]:g}, {bounds[1]:g}] m; {k.upper()} = {beyond_m:g} m)"
    if added >= settings.max_layers:
        return f"max layers (sweep.grow.max_layers = {settings.max_layers})"
    return None


# --- the report -----------------------------------------------------------------------------------------


@dataclass
class GrowRound:
    """One round: the lines added ({face: coordinate [m]}), the targets planned (one Y half when
    mirrored; every mu), the new ones found reachable, their solves and IPOPT iterations (the
    rows' ``attempts`` and ``iterations``), the hole-filling tasks and the holes they closed,
    and its wall time [s]."""
    index: int
    added: dict
    planned: int = 0
    reachable: int = 0
    holes_closed: int = 0
    hole_attempts: int = 0  # hole-filling tasks run (each: a few solves per reachable neighbour)
    solves: int = 0
    iterations: int = 0
    wall_time_s: float = 0.0


@dataclass
class GrowReport:
    out: str
    rounds: list = field(default_factory=list)
    stopped: dict = field(default_factory=dict)  # face -> the limit that stopped it (cut faces only)
    extent: dict = field(default_factory=dict)   # axis -> (lowest, highest) line [m] at the end
    wall_time_s: float = 0.0

    @property
    def planned(self) -> int:
        return sum(r.planned for r in self.rounds)

    @property
    def solves(self) -> int:
        return sum(r.solves for r in self.rounds)


def format_grow_report(rep: GrowReport) -> str:
    lines = []
    for r in rep.rounds:
        added = (", ".join(f"{f} -> {v:g} m" for f, v in r.added.items())
                 or "no new line (the grid grown so far, completed)")
        lines.append(f"grow round {r.index}: {added}: {r.planned} target(s) planned, {r.reachable} reachable, "
                     f"{r.solves} solves; {r.holes_closed} of {r.hole_attempts} hole(s) closed; {r.wall_time_s:.1f} s")
    ext = ", ".join(f"{k.upper()} {lo:g} .. {hi:g} m" for k, (lo, hi) in rep.extent.items())
    if rep.stopped:
        why = "; ".join(f"{f} stopped by {w}" for f, w in rep.stopped.items())
        lines.append(f"grow: the region still touches the grid's edge: {why}; grid {ext}")
    else:
        lines.append(f"grow: the region closes inside the grid ({ext}); "
                     f"{rep.planned} target(s) and {rep.solves} solves added in {len(rep.rounds)} round(s)")
    return "\n".join(lines)


# --- the rounds -------------------------------------------------------------------------------------------


def grow_sweep(cfg, out, jobs: int = 0, progress: bool = True, backend: str | None = None,
               scheduler: str | None = None, max_targets: int | None = None,
               settings: GrowSettings | None = None, echo=None) -> GrowReport:
    """Grow the grid of the dataset ``out`` (a sweep of ``cfg``, already run) until the
    reachable region closes or a limit stops every cut face (see the module docstring)."""
    from ..config import MAX_TARGETS, check_sweep_size
    from ..physics.targets import SurfaceGrid
    from .dataset import load_results
    from .frontier import grid_rows  # not the midpoints of sweep --refine
    from .grid_edges import touched_faces

    settings = settings or cfg.sweep.grow or GrowSettings()
    report = GrowReport(out=str(out))
    t0 = time.perf_counter()
    given = union_axes(cfg, [])  # the config's own grid: max_layers counts the lines beyond it
    planned: set = set()  # the grids (their lines) this run's rounds planned
    while True:
        df = grid_rows(load_results(out, columns=["status", "p0_m", "refine_level"], mu=cfg.sweep.mu))
        axes = union_axes(cfg, df)
        cut = {}
        for faces in touched_faces(df).values():
            for f in faces:
                cut.setdefault(f.name, f)
        grown, stopped, adds = {k: list(v) for k, v in axes.items()}, {}, {}
        for name, f in sorted(cut.items()):
            k = name[0]
            if k == "x" and isinstance(cfg.sweep.grid, SurfaceGrid):
                continue  # its targets stand off the surface: it grows along the surface only
            step = _step(axes[k])
            if k == "y":
                beyond = _r(axes["y"][-1] + step) if len(axes["y"]) > 1 else math.nan
                if name == "y_min" and "y_max" in cut:
                    continue  # Y grows on both sides at once
            else:
                beyond = _r(f.at_m - step if name.endswith("min") else f.at_m + step)
            why = face_limit(cfg, settings, name, beyond, axes, _lines_beyond(axes, given, name))
            if why:
                stopped[name] = why
                continue
            grown[k] = sorted(set(grown[k]) | {beyond})
            adds[name] = beyond
        if grown == axes:
            # the grid grown by an earlier run may still have targets without a final row: a
            # round cut short (the client killed or interrupted while it ran: its lines are in
            # the stored rows, so its faces count as grown) or targets lost (timeout, error).
            # This run plans them in one more round on that grid (what this run's own rounds
            # lost waits for the next run, as a sweep's lost targets do).
            key = tuple(tuple(v) for v in axes.values())
            if key in planned or not _not_done(with_axes(cfg, axes), out):
                report.stopped = stopped
                break
        gcfg = with_axes(cfg, grown)
        try:
            check_sweep_size(gcfg, max_targets or MAX_TARGETS)
        except InputError:
            report.stopped = {**stopped, **{n: f"max targets ({max_targets or MAX_TARGETS}; --max-targets)"
                                            for n in cut if n not in stopped}}
            break
        rnd = GrowRound(len(report.rounds) + 1, adds)
        _plan_round(gcfg, out, rnd, jobs, progress, backend, scheduler)
        planned.add(tuple(tuple(v) for v in grown.values()))
        report.rounds.append(rnd)
        if echo:
            echo(format_grow_report(GrowReport(str(out), [rnd])).splitlines()[0])
    report.extent = {k: (v[0], v[-1]) for k, v in axes.items()}
    if "y" in report.extent:
        report.extent["y"] = (-axes["y"][-1], axes["y"][-1])
    report.wall_time_s = time.perf_counter() - t0
    return report


def _not_done(cfg, out) -> int:
    """How many targets of ``cfg``'s grid (every mu; the +Y half of a mirrored grid, excluded
    targets included) have no final row in the dataset ``out``: none stored, or a ``timeout`` /
    ``error`` one (:meth:`~clio_reach.sweeps.store.SweepStore.done_keys`)."""
    from .dataset import target_key
    from .grid_chains import make_chains, sweep_axes
    from .store import SweepStore, resolve_config_hash

    done = SweepStore(out, resolve_config_hash(out, cfg), cfg.source_text, cfg.name).done_keys()
    chains, excluded = make_chains(cfg, *sweep_axes(cfg)[:3])
    points = [p for c in chains for p in c.targets] + [p for p, _ in excluded]
    return sum(target_key(mu, *p) not in done for mu in cfg.sweep.mu for p in points)


def _lines_beyond(axes: dict, given: dict, face: str) -> int:
    """The grid lines of ``axes`` beyond the face ``face`` of the config's grid ``given``."""
    k, lines = face[0], np.asarray(axes[face[0]], float)
    if face.endswith("min") and k != "y":
        return int(np.sum(lines < given[k][0] - 1e-9))
    return int(np.sum(lines > given[k][-1] + 1e-9))


def _neighbour_state(key, sols, steps, cfg):
    """The chain state a new target starts from: a reachable grid neighbour's stored plan (the
    neighbour two steps in along the same line too, when reachable: the secant predictor), or
    None (a cold start)."""
    from ..jump.warm_start import ChainState
    from .grid_chains import grid_neighbours

    best = None
    for n in grid_neighbours(key, steps, cfg):
        if n not in sols:
            continue
        n2 = tuple(_r(2 * b - a) for a, b in zip(key, n))
        state = ChainState(sol=sols[n], reached=True, sol_at=n,
                           prev_w=sols[n2][0] if n2 in sols else None, prev_at=n2 if n2 in sols else None)
        if state.prev_w is not None:
            return state
        best = best or state
    return best


def _plan_round(cfg, out, rnd: GrowRound, jobs, progress, backend, scheduler) -> None:
    """Plan the targets of ``cfg``'s (grown) grid not stored in ``out``, at every mu; then fill
    holes around them (see the module docstring)."""
    from ..config import check_jobs
    from ..status import REACHABLE
    from .grid_chains import default_jobs, grid_neighbours, make_chains, sweep_axes
    from .dataset import load_results, load_warm_starts, target_key
    from .dispatch import RowBuffer, Task, open_workers, plan_tasks
    from .frontier import grid_rows
    from .grid_chains import grid_step
    from .runner import MuReport, _fill_holes, _k3, _lost_row, _mu_seeds, _store_excluded
    from .store import SweepStore, resolve_config_hash
    from .workers import read_fault

    t0 = time.perf_counter()
    jobs = check_jobs(default_jobs(jobs or cfg.sweep.jobs), "--jobs")
    store = SweepStore(out, resolve_config_hash(out, cfg), cfg.source_text, cfg.name)
    xs, ys, zs, mirror = sweep_axes(cfg)
    chains, excluded = make_chains(cfg, xs, ys, zs)
    targets = [p for c in chains for p in c.targets]
    steps = (grid_step(xs), grid_step(ys), grid_step(zs))
    with open_workers(cfg, store, jobs, backend, scheduler, read_fault(), progress) as workers:
        done = store.done_keys()
        solutions: dict = {}
        for mu in cfg.sweep.mu:
            rep = MuReport(mu=mu)
            _store_excluded(cfg, store, excluded, mirror, mu, done)
            new = [p for p in targets if target_key(mu, *p) not in done]
            sols = load_warm_starts(out, mu, store.config_hash)
            solutions[mu] = sols
            seeds = _mu_seeds(solutions, mu)
            old = grid_rows(load_results(out, columns=["status", "mirrored", "refine_level"], mu=mu))
            old = old[~old["mirrored"].fillna(False).astype(bool)]
            old_status = {(_r(r.x_m), _r(r.y_m), _r(r.z_m)): r.status for r in old.itertuples()}
            # the pairs an earlier fill tried: an old hole is retried from new neighbours only
            tried = {(h, n) for h, st in old_status.items() if st != REACHABLE
                     for n in grid_neighbours(h, steps, cfg) if n in sols}
            tasks = [Task("chain", [p], [seeds.get(_k3(p))], state=_neighbour_state(_k3(p), sols, steps, cfg))
                     for p in new]
            rnd.planned += len(tasks)
            rows, new_sols = RowBuffer(store, mirror, every=FLUSH_ROWS), {}

            def keep(row, sol):
                rnd.solves += int(row.get("attempts") or 0)
                rnd.iterations += int(row.get("iterations") or 0)
                if sol is not None:
                    new_sols[_k3(row)] = sol
                    rnd.reachable += 1
                rows.add(row)

            def on_done(task, result):
                for row, sol in result[0]:
                    keep(row, sol)

            def on_lost(task, status, reason, mu=mu):
                for q in task.payload:
                    keep(_lost_row(cfg, q, mu, status, reason), None)

            plan_tasks(workers, tasks, mu, on_done, on_lost, rep, desc=f"mu={mu:g} grow {rnd.index}", rows=rows)
            sols.update(new_sols)
            closed, _ = _fill_holes(cfg, store, mu, workers, sols, steps, mirror, rep, tried=tried)
            rnd.holes_closed += closed
            rnd.hole_attempts += rep.fill_tasks
            store.mark_fill_done(mu)
            store.compact(mu)
    rnd.wall_time_s = time.perf_counter() - t0
