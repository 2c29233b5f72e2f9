"""The jump graph of a wall (``clio-reach graph``, :func:`build_graph`): every jump between the
landing patches of a ``[graph]`` lattice (:mod:`clio_reach.config.graph`), planned by the sweep's
machinery (the one target pipeline, :func:`clio_reach.jump.pipeline.plan_target`, through
:mod:`clio_reach.sweeps.chains`' worker tasks, the Parquet store of :mod:`clio_reach.sweeps.store`).

Layout of a graph folder ``DIR``::

    _clio_reach_graph.json          the graph: its config text, lattice, nodes, costs
    lift_y<Y>_z<Z>/                 one sweep dataset per lift-off node (its own metadata, lock,
        _clio_reach.json            mu partitions, warm starts): the node's point is its p0, its
        mu_0.7/part-*.parquet       targets the other nodes' points; one row per edge tried

Every row carries its lift-off point as ``p0_x_m``, ``p0_y_m``, ``p0_z_m`` beside the target's
``x_m``, ``y_m``, ``z_m``, so ``pandas.read_parquet(DIR)`` reads every edge of the graph at once
(the node folders are not Hive ``key=value`` names: no extra column), and
:func:`load_graph` / :func:`clio_reach.load_results` (on ``DIR`` or on a node's folder) read them
with the store's dtypes.

Building (per mu, per lift-off node, nodes breadth-first from the first in lattice order, Z
outer: :func:`build_order`): a node's point is the
surface's front at its (Y, Z) plus the standoff, the robot at rest there.  Its edges *grow
outward* from it, round by round, as ``sweep --grow`` grows a grid: the first round plans the
node's lattice neighbours and the regions of the lattice neighbours built before it (without
one, of the nearest built node: :func:`seed_nodes`) moved by the step
between them (the neighbouring lift-off point: its region is nearly this one's, so one round in
parallel replaces the many small rounds of growing from nothing), each with that neighbour's plan
of the same relative jump, every position shifted by the step, as its chain's previous plan (a
plan of the same target from the other lift-off point started 1 m off and converged worse than a
cold start); each later round the lattice neighbours of the targets found
reachable that are not planned yet, each warm-started from its reachable neighbour's plan (the
one two steps in too: the secant predictor).  When a round finds nothing new,
the unreached targets next to reachable ones are hole-filled from their reachable neighbours'
plans (:func:`clio_reach.sweeps.runner._fill_holes`), and growing goes on from what that closed.
When the region has closed, once, the *probe* plans every target another lift-off node built
before reaches that this one has not planned (a region need not be connected on the lattice: an
obstacle splits it), and growing goes on from what it found; after the last node, every node is
built again (its seed regions grown, the targets reached by then to probe) until a pass plans
nothing (:meth:`_Passes.later`).  The probe runs only where something can split a region
(:func:`probes`): on a scene of one plane alone with no node excluded, only the first node
built is probed (it alone has no seed region).
It ends when the reachable region closes (every lattice neighbour of a reachable target planned)
or the lattice ends.  An edge's near misses get IPOPT's hard-terminal cold starts too
(:func:`clio_reach.sweeps.chains.target_rules`, ``graph_edge``).  Targets far outside the region are never tried: the report counts the
solves against the N (N - 1) pairs.  Nodes inside an obstacle (or without a surface) are neither
lift-off nodes nor targets (``excluded`` rows).  Forbidden nodes (``inf`` cost) are no lift-off node; they are
planned as targets (the region grows through them) but a route never lands there
(:mod:`clio_reach.sweeps.route`).

A node reads only its seed nodes' stores and, where it probes, the targets the nodes before it
reach: with loky and two jobs or more, the nodes whose seed nodes have ended are built at once,
each on one worker of its own, a node alone on every worker (:func:`run_nodes`); the rows are
those of the nodes built one after the other.

On a wall and a robot symmetric about Y = 0 with a symmetric lattice, only the nodes at Y >= 0 are
built (a node on Y = 0 plans only its targets at Y >= 0), and the nodes and targets at Y < 0 are
written as their mirror images (:mod:`clio_reach.sweeps.graph_mirror`).

Resuming: the same command plans only what is not stored (each node's dataset resumes as a
sweep does; its ``timeout`` and ``error`` rows are planned again).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .dataset import (GRAPH_FILE, GRAPH_FORMAT, _round_key, is_graph, load_graph, load_results_empty,  # noqa: F401
                      point_key, read_graph_meta)
from .edge_config import graph_config  # noqa: F401  (here too: the graph's readers import it from here)
from .graph_mirror import mirror_half, mirror_pairs, plane_nodes, statuses, write_mirrored

GRAPH_VERSION = 1
FLUSH_ROWS = 64  # rows are stored at least this often


def node_dir_name(y: float, z: float) -> str:
    """The folder of the lift-off node at (y, z) [m] (not a Hive name: no extra column)."""
    return f"lift_y{_round_key(y):g}_z{_round_key(z):g}"


@dataclass
class NodeReport:
    """One lift-off node at one mu: the edges planned now, the rounds grown, the reachable
    targets (stored, in all), the solves (the rows' ``attempts``) and hole-filling tasks, its
    wall time [s]."""

    y_m: float
    z_m: float
    mu: float
    planned: int = 0
    rounds: int = 0
    reachable: int = 0
    solves: int = 0
    fill_tasks: int = 0
    holes_closed: int = 0
    probed: int = 0         # targets planned because another lift-off node reaches them (the probe)
    wall_time_s: float = 0.0
    reached: frozenset = frozenset()   # the reachable targets' point keys (not shown)
    known: frozenset = frozenset()     # every stored target's point key (not shown)
    fill_tried: frozenset = frozenset()  # the (hole, neighbour) pairs its hole filling tried (not shown)
    mirrored_from: tuple | None = None   # (Y, Z) [m] of the node it is the mirror image of (graph_mirror)


@dataclass
class GraphReport:
    out: str
    nodes: int = 0          # nodes of the lattice
    lift_offs: int = 0      # of them lift-off nodes (not forbidden, not excluded: inside an obstacle, no surface)
    per_node: list = field(default_factory=list)
    wall_time_s: float = 0.0
    jobs: int = 1

    @property
    def pairs(self) -> int:
        """The ordered pairs (lift-off node, other node) at every mu: what trying all would plan."""
        mus = len({r.mu for r in self.per_node}) or 1
        return self.lift_offs * max(self.nodes - 1, 0) * mus

    @property
    def planned(self) -> int:
        return sum(r.planned for r in self.per_node)

    @property
    def solves(self) -> int:
        return sum(r.solves for r in self.per_node)

    @property
    def edges(self) -> int:
        return sum(r.reachable for r in self.per_node)

    @property
    def mirrored(self) -> int:
        """The lift-off nodes written as mirror images (:mod:`clio_reach.sweeps.graph_mirror`)."""
        return len({(r.y_m, r.z_m) for r in self.per_node if r.mirrored_from is not None})


def format_graph_report(rep: GraphReport) -> str:
    share = 100.0 * rep.planned / rep.pairs if rep.pairs else 0.0
    mirrored = f" ({rep.mirrored} of them mirror images)" if rep.mirrored else ""
    return (f"graph {rep.out}: {rep.nodes} nodes, {rep.lift_offs} lift-off nodes{mirrored}; {rep.planned} edge(s) "
            f"planned now ({share:.1f} % of the {rep.pairs} pairs), {rep.solves} solves; {rep.edges} verified "
            f"edge(s) in all; {rep.wall_time_s:.1f} s, {rep.jobs} job(s)")


# --- the graph's configs -----------------------------------------------------------------------------


def node_config(gcfg, p0):
    """``gcfg`` (:func:`graph_config`) lifting off from ``p0`` [m]; and its TOML text."""
    from ..config import to_toml

    data = tomllib.loads(gcfg.source_text)
    data["jump"] = {"p0_m": [float(c) for c in p0]}
    return dataclasses.replace(gcfg, p0_m=tuple(float(c) for c in p0)), to_toml(data)


def node_points(gcfg) -> dict:
    """{(iy, iz): point [m]} of every node of the lattice (the surface's front plus the standoff;
    NaN where there is no surface)."""
    from ..physics.targets import target_point

    lat = gcfg.sweep.grid
    return {(iy, iz): target_point(gcfg, lat.standoff_m, y, z)
            for iz, z in enumerate(lat.z_m) for iy, y in enumerate(lat.y_m)}


def node_exclusions(gcfg, points: dict) -> dict:
    """{(iy, iz): why} of the nodes that are no place to stand: no surface there, inside an
    obstacle (the rule of a sweep's targets, :func:`clio_reach.physics.scene.target_exclusion`)."""
    from ..physics.scene import target_exclusion

    clear = [gcfg.checks.wall_clearance_m] + [gcfg.checks.obstacle_clearance_m] * len(gcfg.scene.obstacles)
    out = {}
    for key, p in points.items():
        why = ("no surface at this (Y, Z)" if not np.all(np.isfinite(p))
               else target_exclusion(gcfg.scene, p, clear, gcfg.checks.landing_tol_m))
        if why:
            out[key] = why
    return out


def write_graph_meta(cfg, out: Path, points: dict, excluded: dict) -> None:
    """``DIR/_clio_reach_graph.json``: the config, the lattice, the edges' objective, the
    forbidden regions, the nodes (their folders, points, costs, whether forbidden, why excluded)."""
    from .atomic import atomic_write_bytes

    g = cfg.graph
    costs = g.costs()
    nodes = [{"iy": iy, "iz": iz, "y_m": y, "z_m": z, "p0_m": [float(c) for c in points[(iy, iz)]],
              "cost": None if not math.isfinite(costs[iz, iy]) else float(costs[iz, iy]),
              "forbidden": not math.isfinite(costs[iz, iy]), "excluded": excluded.get((iy, iz)),
              "dir": node_dir_name(y, z)}
             for iy, iz, y, z in g.nodes()]
    meta = {"format": GRAPH_FORMAT, "version": GRAPH_VERSION, "name": cfg.name, "config_toml": cfg.source_text,
            "y_m": list(g.y_m), "z_m": list(g.z_m), "standoff_m": g.lattice.standoff_m,
            "patch_m": g.lattice.patch_m, "forbidden": [list(map(list, r)) for r in g.forbidden],
            "forbidden_polygons": [[list(v) for v in poly] for poly in g.polygons],
            "objective": g.objective or cfg.weights.objective, "nodes": nodes}
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / GRAPH_FILE, json.dumps(meta, indent=1).encode("utf-8"))


# --- building -----------------------------------------------------------------------------------------


def build_graph(cfg, out, jobs: int = 0, progress: bool = False, backend: str | None = None,
                scheduler: str | None = None, echo=None) -> GraphReport:
    """Build (or resume) the jump graph of ``cfg``'s ``[graph]`` into ``out`` (see the module
    docstring); ``echo(line)``: a line per lift-off node done."""
    from ..config import check_jobs
    from .grid_chains import default_jobs
    from .runner import COMPILE_FIRST_ROWS, compile_nlps
    from .dispatch import fault_folder
    from .workers import node_pools, read_fault

    t0 = time.perf_counter()
    gcfg = graph_config(cfg)
    out = Path(out)
    jobs = check_jobs(default_jobs(jobs or cfg.sweep.jobs), "--jobs")
    points = node_points(gcfg)
    costs = cfg.graph.costs()
    excluded = node_exclusions(gcfg, points)
    write_graph_meta(cfg, out, points, excluded)
    lifts = [(iy, iz) for iy, iz, _, _ in cfg.graph.nodes() if math.isfinite(costs[iz, iy]) and (iy, iz) not in excluded]
    report = GraphReport(out=str(out), nodes=len(points), lift_offs=len(lifts), jobs=jobs)
    images = {c: d for d, c in mirror_pairs(cfg, lifts).items()}   # canonical -> its mirror image
    order = build_order([k for k in lifts if k not in images.values()])
    # the edges' NLPs compiled (once: the cache serves every later run), first where the graph is
    # large (its interpreted solves would cost more than the compile), as a sweep's
    compile_nlps(cfg, jobs=jobs, first=report.pairs * len(gcfg.sweep.mu) > COMPILE_FIRST_ROWS)
    fault = read_fault()
    with fault_folder(fault) as fault_dir, \
            node_pools(backend or cfg.sweep.backend, cfg.sweep.scheduler if scheduler is None else scheduler,
                       jobs) as pools:
        for mu in gcfg.sweep.mu:
            passes = _Passes(gcfg, out, points, mu, (fault, fault_dir), progress, order, probes(gcfg, excluded),
                             plane_nodes(cfg, lifts), images, echo)
            passes.first(pools)
            passes.later(pools)
            report.per_node += passes.node_reports()
    report.wall_time_s = time.perf_counter() - t0
    return report


class _Passes:
    """The passes of building one mu's lift-off nodes ``order`` (:func:`build_order`; module
    docstring) with the fault injection ``faults`` (its spec and marker folder,
    :func:`~clio_reach.sweeps.dispatch.fault_folder`): each node's seed nodes
    (:func:`seed_nodes`: its lattice neighbours before it in ``order``), its report, the targets
    reached, its mirror image written after each build."""

    def __init__(self, gcfg, out, points, mu, faults, progress, order, probe, plane, images, echo):
        idx_pos, negated = plan_indices(gcfg)
        fault, self.fault_dir = faults
        self.args = (gcfg, out, points, mu, fault, progress)
        self.idx_pos, self.order, self.probe, self.echo = idx_pos, order, probe, echo
        self.halves = {k: negated for k in plane}   # on Y = 0: each its own mirror image
        self.index = {k: i for i, k in enumerate(order)}
        self.seeds = {k: seed_nodes(k, order[:i], points) for i, k in enumerate(order)}
        self.deps = {k: frozenset(order[:i]) if _probes_node(probe, self.seeds[k]) else frozenset(self.seeds[k])
                     for i, k in enumerate(order)}
        self.reps: dict = {}
        self.reached: set = set()   # every target a built node (or its mirror image) reaches
        self.imaging = _Mirrors(gcfg, out, points, mu, negated, images, self.reached, echo)

    def node_reports(self) -> list:
        """The nodes' reports in build order, each mirror image's after its node's."""
        reps = [[self.reps[k], self.imaging.reps.get(k)] for k in self.order if k in self.reps]
        return [r for pair in reps for r in pair if r is not None]

    def _elsewhere(self, key, base) -> frozenset:
        """The targets ``key`` probes (:func:`_build_node`'s ``elsewhere``): where it probes
        (:func:`_probes_node`), ``base`` and every target reached by the nodes before it in
        ``order`` (and their mirror images), all built by then (its ``deps``): what built one
        after the other they would have reached, whichever other node has ended since."""
        if not _probes_node(self.probe, self.seeds[key]):
            return frozenset()
        out = set(base)
        for k in self.order[:self.index[key]]:
            out |= self.reps[k].reached
            if k in self.imaging.reps:
                out |= self.imaging.reps[k].reached
        return frozenset(out)

    def first(self, pools) -> None:
        """The first pass: every node built once."""
        gcfg, out, points, mu, fault, progress = self.args

        def start(key):
            elsewhere, prevs = self._elsewhere(key, ()), self.seeds[key]
            return lambda pool: _build_node(gcfg, out, key, points, mu, pool, fault, progress, prevs, self.idx_pos,
                                            elsewhere, half=self.halves.get(key), fault_dir=self.fault_dir)

        def finish(key, rep):
            self.reps[key] = rep
            self.reached |= rep.reached
            _echo(self.echo, rep, "")
            self.imaging.write(key)

        run_nodes(self.order, self.deps, start, finish, *pools)

    def later(self, pools) -> None:
        """The later passes: every node again, with the same seed nodes (whose regions may have
        grown since) and, where the graph probes, every target reached by then to probe (the
        first node has nothing to probe with in the first pass); without it the node with no
        seed node (the first built: nothing else seeds its region, whose lattice neighbours may
        be out of reach) is probed all the same (:func:`_probes_node`); none of its stored
        targets planned twice in this run, until a pass plans nothing (so a second build plans
        nothing but what a resume re-plans: ``timeout``, ``error``); its counts are added to its
        :class:`NodeReport`, and its mirror image is written again."""
        gcfg, out, points, mu, fault, progress = self.args
        while True:
            base, planned = frozenset(self.reached), []

            def start(key):
                rep, prevs = self.reps[key], self.seeds[key]
                args = (self.idx_pos, self._elsewhere(key, base), rep.known, rep.fill_tried,
                        {p: self.reps[p].reached for p in prevs}, self.halves.get(key))
                return lambda pool: _build_node(gcfg, out, key, points, mu, pool, fault, progress, prevs, *args,
                                                fault_dir=self.fault_dir)

            def finish(key, again):
                if again is None:   # nothing it could plan: its store stays as it is
                    return
                rep = self.reps[key]
                for name in ("planned", "rounds", "solves", "fill_tasks", "holes_closed", "probed", "wall_time_s"):
                    setattr(rep, name, getattr(rep, name) + getattr(again, name))
                rep.reachable, rep.reached, rep.known = again.reachable, again.reached, again.known
                rep.fill_tried = again.fill_tried
                self.reached |= again.reached
                planned.append(again.planned)
                if again.planned:
                    _echo(self.echo, rep, " (again)")
                self.imaging.write(key)   # its store may have changed (planned or hole-filled)

            run_nodes(self.order, self.deps, start, finish, *pools)
            if not sum(planned):
                return


def run_nodes(keys, deps, start, finish, wide, narrow) -> None:
    """Build the nodes ``keys`` (in build order): ``start(key)``, called here, gives the build, a
    function of the pool it runs on, called in a thread of its own; ``finish(key, result)`` is
    called here as each ends.  A node starts once every node of ``deps[key]`` has finished, so
    that what it reads (its seed nodes' stores, the targets reached before it) is what it would
    read with the nodes built one after the other: the rows do not depend on which node ends
    first (tested).  A node alone (none running, no other one ready) runs on ``wide``, every
    worker, else each on a free pool of ``narrow`` (one worker each: no round's tail and no
    node's store work leaves the other workers idle); without ``narrow`` (Dask, one job) one
    after the other, here."""
    if not narrow:
        for key in keys:
            finish(key, start(key)(wide))
        return
    todo, done, running, free = list(keys), set(), {}, list(narrow)
    rank = {k: i for i, k in enumerate(keys)}
    with cf.ThreadPoolExecutor(len(narrow), thread_name_prefix="clio-reach-node") as threads:
        try:
            while todo or running:
                ready = [k for k in todo if deps[k] <= done]
                alone = len(ready) == 1 and not running
                for key in ready[:1] if alone else ready[:len(free)]:
                    pool = wide if alone else free.pop(0)
                    todo.remove(key)
                    running[threads.submit(start(key), pool)] = (key, pool)
                ended, _ = cf.wait(running, timeout=0.5, return_when=cf.FIRST_COMPLETED)
                for f in sorted(ended, key=lambda f: rank[running[f][0]]):
                    key, pool = running.pop(f)
                    result = f.result()
                    if pool is not wide:
                        free.append(pool)
                    finish(key, result)
                    done.add(key)
        except BaseException:
            for _, pool in running.values():   # Ctrl-C here, or a node's error: the others stop too
                pool.halt()
            cf.wait(running)
            raise


class _Mirrors:
    """The mirror images of the built nodes (:mod:`clio_reach.sweeps.graph_mirror`): ``write(key)``
    (re)writes the image of node ``key``, if it has one, from its stored rows; the image's
    report is ``reps[key]``, its targets join ``reached`` (the probe's)."""

    def __init__(self, gcfg, out, points, mu, negated, images, reached, echo):
        self.args = (gcfg, out, points, mu, negated)
        self.images, self.reached, self.echo = images, reached, echo
        self.reps: dict = {}

    def write(self, key) -> None:
        if key not in self.images:
            return
        gcfg, out, points, mu, negated = self.args
        t0, derived, lat = time.perf_counter(), self.images[key], gcfg.sweep.grid
        status = write_mirrored(_node_store(gcfg, out, key, points)[1], _node_store(gcfg, out, derived, points)[1],
                                mu, negated)
        rep = self.reps.get(key)
        if rep is None:
            rep = self.reps[key] = NodeReport(y_m=lat.y_m[derived[0]], z_m=lat.z_m[derived[1]], mu=mu,
                                              mirrored_from=(lat.y_m[key[0]], lat.z_m[key[1]]))
        rep.reached = frozenset(k for k, s in status.items() if s == "reachable")
        rep.known, rep.reachable = frozenset(status), len(rep.reached)
        rep.wall_time_s += time.perf_counter() - t0
        self.reached |= rep.reached
        _echo(self.echo, rep, "")


def _echo(echo, rep: NodeReport, note: str) -> None:
    if echo and rep.mirrored_from is not None:
        y, z = rep.mirrored_from
        echo(f"mu={rep.mu:g} lift-off (Y, Z) = ({rep.y_m:g}, {rep.z_m:g}) m: the mirror image of ({y:g}, {z:g}) m, "
             f"{rep.reachable} reachable; {rep.wall_time_s:.1f} s")
    elif echo:
        echo(f"mu={rep.mu:g} lift-off (Y, Z) = ({rep.y_m:g}, {rep.z_m:g}) m{note}: {rep.planned} edge(s) planned in "
             f"{rep.rounds} round(s), {rep.solves} solves, {rep.reachable} reachable; {rep.wall_time_s:.1f} s")


def probes(gcfg, excluded) -> bool:
    """Whether the graph's nodes probe (module docstring): where a lift-off node's region can be
    split on the lattice, by an obstacle (a second surface; its nodes ``excluded``) or a relief
    (a surface that is not a plane: its local optima split what growing finds).  On one plane
    alone a region is found by growing from the node and from its seed regions (the built
    neighbours' regions moved), and the probe only screens far targets from the cold guesses
    (the first node built, the only one without a seed region, is probed all the same:
    :func:`_probes_node`).  Measured: the paper's robot on a 143-node plane wall (12 m x 10 m at
    1 m), all 13 257 verified edges lie in the region grown from their lift-off node, and the
    probe's 6957 targets out of reach took 150 s of the graph's 312 s of solves; the two-rope
    robot's nodes by the upper corner reach none of their lattice neighbours, yet ~100 targets
    farther off, which their seed regions find (its 25-node corner: the same 125 edges with the
    probe and without); with an obstacle (the pillar graph, configs/routes-paper.toml) 15 of
    194 edges lie outside the grown regions, on the rock sub-lattice 3 of 161."""
    surfaces = gcfg.scene.surfaces
    return len(surfaces) > 1 or not all(s.linear for s in surfaces) or bool(excluded)


def _probes_node(probe: bool, prevs) -> bool:
    """Whether a node with seed nodes ``prevs`` probes every target reached before it
    (:func:`_build_node`'s ``elsewhere``): where the graph probes (:func:`probes`), and the node
    without a seed node (the first built), whose region nothing else seeds."""
    return probe or not prevs


def build_order(lifts) -> list:
    """The lift-off nodes (iy, iz) in the order they are built: lattice order (Z outer), except
    that the next node is the first one in lattice order with a lattice neighbour built already
    (a breadth-first walk), so that every node of a connected set of lift-off nodes has one and
    starts from its region (:func:`seed_nodes`); a node with none (behind an obstacle's excluded
    nodes) starts a new walk."""
    todo, out, done = list(lifts), [], set()
    while todo:
        nxt = next((k for k in todo if any(n in done for n in _four(k))), todo[0])
        todo.remove(nxt)
        out.append(nxt)
        done.add(nxt)
    return out


def _four(key):
    iy, iz = key
    return ((iy - 1, iz), (iy, iz - 1), (iy + 1, iz), (iy, iz + 1))


def seed_nodes(key, built, points) -> list:
    """The built lift-off nodes whose regions seed ``key``'s first round (:func:`_prev_seeds`):
    every built lattice neighbour; without one, the nearest built node (by the distance between
    the lift-off points [m]; the first built on a tie); [] for the first node."""
    near = [n for n in _four(key) if n in built]
    if near or not built:
        return near
    p = np.asarray(points[key], float)
    return [min(built, key=lambda n: float(np.linalg.norm(np.asarray(points[n], float) - p)))]


def _node_store(gcfg, out: Path, key, points):
    from .store import SweepStore

    lat = gcfg.sweep.grid
    ncfg, text = node_config(gcfg, points[key])
    folder = out / node_dir_name(lat.y_m[key[0]], lat.z_m[key[1]])
    return ncfg, SweepStore(folder, ncfg.result_hash(), text, gcfg.name)


def _lattice_neighbours(key, ny, nz):
    iy, iz = key
    return [(iy + dy, iz + dz) for dy, dz in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= iy + dy < ny and 0 <= iz + dz < nz]


def _build_node(gcfg, out: Path, key, points, mu, pool, fault, progress, prevs, idx_pos=None,
                elsewhere=frozenset(), done_now=frozenset(), fill_done=frozenset(),
                reached_of=None, half=None, fault_dir: str = "") -> NodeReport | None:
    """Grow the edges of lift-off node ``key`` = (iy, iz) at ``mu`` (module docstring);
    ``elsewhere``: the targets other lift-off nodes reach (the probe's); ``done_now``: the
    targets this run planned already (not again); ``fill_done``: the (hole, neighbour) pairs
    this run's hole filling tried already (the same plans again: the same failure).  None, with
    the store not opened, when a later pass (``done_now`` given, and ``reached_of``: each seed
    node's reachable targets) has nothing to plan: no target of the moved seed regions
    (:func:`_seed_targets`) or of ``elsewhere`` that is not stored (then no round grows, and no
    hole has a neighbour's plan it was not filled from).  ``half``: for a node on the plane Y = 0
    of a graph that mirrors, the plan indices a mirror image negates: the node plans its targets
    at Y >= 0, and those at Y < 0 are their mirror images (:func:`~clio_reach.sweeps.graph_mirror.
    mirror_half`).  ``fault_dir``: the marker folder of the fault injection's ``-once`` actions."""
    from .dataset import load_warm_starts
    from .dispatch import Workers
    from .grid_chains import grid_neighbours, make_chains
    from .grid_chains import grid_step
    from .runner import MuReport, _fill_holes, _store_excluded, is_hole

    t0 = time.perf_counter()
    if done_now and not (_seed_targets(points, key, prevs, reached_of) | set(elsewhere)) - done_now:
        return None
    lat = gcfg.sweep.grid
    ncfg, store = _node_store(gcfg, out, key, points)
    rep = NodeReport(y_m=lat.y_m[key[0]], z_m=lat.z_m[key[1]], mu=mu)
    xs, ys, zs = np.array([lat.standoff_m]), np.array(lat.y_m, float), np.array(lat.z_m, float)
    chains, excluded = make_chains(ncfg, xs, ys, zs)
    admissible = {point_key(*p) for c in chains for p in c.targets}
    if half is not None:
        admissible = {t for t in admissible if t[1] >= 0.0}
    at = {k: point_key(*p) for k, p in points.items() if np.all(np.isfinite(p))}   # node index -> target key
    steps = (1.0, grid_step(ys), grid_step(zs))
    seeds = _prev_seeds(gcfg, out, prevs, key, points, mu, idx_pos)
    with store.lock():
        workers = Workers(pool, ncfg, fault, fault_dir, progress, p0_m=tuple(float(c) for c in points[key]))
        done = store.done_keys()
        _store_excluded(ncfg, store, excluded, False, mu, done)
        sols = load_warm_starts(store.root, mu, store.config_hash)
        status = statuses(store, mu)
        mrep = MuReport(mu=mu)
        tried: set = set(done_now)   # the targets planned in this run (a timeout is not retried for ever)
        fill_tried: set = set(fill_done)  # the (hole, neighbour) pairs a hole filling tried
        firsts, probed = set(seeds), False
        while True:
            grown = _grow_rounds(ncfg, store, workers, key, at, admissible, status, sols, seeds, steps, mu, rep, tried,
                                 firsts)
            firsts = set()
            closed = 0
            if _may_fill(ncfg, {t: st for t, st in status.items() if t in admissible}, sols, steps, fill_tried):
                closed, _ = _fill_holes(ncfg, store, mu, workers, sols, steps, False, mrep, tried=fill_tried)
                rep.holes_closed += closed
                status = statuses(store, mu)
            fill_tried |= {(h, n) for h, st in status.items() if is_hole(st)
                           for n in grid_neighbours(h, steps, ncfg) if n in sols}
            if not closed and not grown:
                if probed:
                    break
                # the region closed: once, every target another node reaches that this one has not
                # planned (a region split by an obstacle is not grown across it), then grow again
                firsts, probed = set(elsewhere) - set(status) - tried, True
                rep.probed = len(firsts & admissible)
        rep.fill_tasks = mrep.fill_tasks
        store.mark_fill_done(mu)
        if half is not None:
            mirror_half(store, mu, half)
        store.compact(mu)
        final = statuses(store, mu)
        rep.reached = frozenset(k for k, s in final.items() if s == "reachable")
        rep.known = frozenset(final)
        rep.fill_tried = frozenset(fill_tried)
        rep.reachable = len(rep.reached)
    rep.wall_time_s = time.perf_counter() - t0
    return rep


def _may_fill(ncfg, status, sols, steps, fill_tried) -> bool:
    """Whether hole filling (:func:`clio_reach.sweeps.runner._fill_holes`) may have a hole to
    fill: a hole with a neighbour whose plan it was not filled from (``fill_tried``; the rule of
    ``is_hole`` and ``hole_neighbours``); ``status``: every stored target's, as the store has it.
    A superset of its holes (it also skips the hopeless and the dropped), known without reading
    the store (most calls found none: 389 of a 143-node graph's 432)."""
    from .runner import hole_neighbours, is_hole

    return any(hole_neighbours(h, status, sols, steps, ncfg, fill_tried) for h, st in status.items() if is_hole(st))


def plan_indices(gcfg) -> tuple[np.ndarray, np.ndarray]:
    """(the indices of the positions p [m] at every node of the NLP's decision vector: the
    transcription's ``idx_states[:, :3]``; the indices a mirror image negates:
    :meth:`~clio_reach.jump.ocp.Transcription.mirror_negated`), from one transcription built
    symbolically for its index maps alone."""
    from ..jump.ocp import build_transcription

    g = gcfg.sweep.grid
    tr = build_transcription(gcfg.scene, gcfg.robot, gcfg.ocp, gcfg.weights, gcfg.checks.landing_radius_m,
                             g.patch())
    return np.asarray(tr.idx_states, int)[:, :3].ravel(), tr.mirror_negated()


def _prev_seeds(gcfg, out: Path, prevs, key, points, mu, idx_pos) -> dict:
    """The quick starts from the lift-off nodes ``prevs`` built before ``key``
    (:func:`seed_nodes`): each of their reachable plans, p0' -> t', moved by d = p0 - p0' (every
    position of the trajectory shifted by d: the same jump, started from this node) as the start
    of the target nearest t' + d on the lattice (the first node of ``prevs`` that has one there);
    {} without any.  The dynamics about the fixed anchors differ a little; the solver corrects
    that from a start already at p0 and at the target."""
    from .dataset import load_warm_starts

    if not prevs or idx_pos is None:
        return {}
    lat = gcfg.sweep.grid
    moved = _mover(points)
    out_seeds = {}
    for prev in prevs:
        ncfg, _ = node_config(gcfg, points[prev])
        folder = out / node_dir_name(lat.y_m[prev[0]], lat.z_m[prev[1]])
        sols = load_warm_starts(folder, mu, ncfg.result_hash()) if folder.is_dir() else {}
        d = np.asarray(points[key], float) - np.asarray(points[prev], float)
        for t, (w, lam_x, lam_g) in sols.items():
            target = moved(t, d)
            if target is None or target in out_seeds or len(w) <= int(idx_pos.max()):
                continue
            w2 = np.array(w, float)
            w2[idx_pos] += np.tile(d, len(idx_pos) // 3)
            out_seeds[target] = (w2, lam_x, lam_g)
    return out_seeds


def _mover(points):
    """``moved(t, d)``: the key of the lattice target at target ``t`` moved by ``d`` [m] in (Y,
    Z) (a neighbouring node's target seen from this node, :func:`_prev_seeds`), or None."""
    by_yz = {(_round_key(p[1]), _round_key(p[2])): point_key(*p) for p in points.values() if np.all(np.isfinite(p))}

    def moved(t, d):
        return by_yz.get((_round_key(t[1] + d[1]), _round_key(t[2] + d[2])))
    return moved


def _seed_targets(points, key, prevs, reached_of) -> set:
    """The targets the seed regions of ``key`` can start (:func:`_prev_seeds`), from the seed
    nodes' reachable targets ``reached_of[prev]`` alone: a superset of the moved plans' targets
    (a node's stored plans are its reachable targets'), known without reading a store."""
    moved, out = _mover(points), set()
    for prev in prevs:
        d = np.asarray(points[key], float) - np.asarray(points[prev], float)
        out.update(moved(t, d) for t in reached_of[prev])
    out.discard(None)
    return out


def _moved(seeds, t):
    """The chain state of target ``t`` from the neighbouring lift-off node's moved plan (its start
    with a chain's iteration cap, :data:`clio_reach.jump.pipeline.CHAIN_MAX_ITER`: a moved plan
    needs more than a plan at another mu), or None."""
    from ..jump.warm_start import ChainState

    return ChainState(sol=seeds[t], reached=True, sol_at=t) if t in seeds else None


def _grow_rounds(ncfg, store, workers, key, at, admissible, status, sols, seeds, steps, mu, rep, tried_now,
                 firsts=()) -> bool:
    """Rounds of growing outward from lift-off node ``key`` until no new target is reachable,
    the first one with the targets ``firsts`` too (the neighbouring lift-off nodes' regions, or
    the probe's); updates ``status``, ``sols`` and ``tried_now`` (the targets planned in this
    run: none twice) in place.  True when anything was planned.  Rounds, not a target's
    neighbours queued as soon as it verifies: a round's starts are fixed when it is made, so the
    rows do not depend on the order its tasks end in (a machine's speed; tested).  The rows are
    stored every :data:`FLUSH_ROWS` and when growing ends (Ctrl-C included), not after each
    round: a round reads nothing from the store (each round's append was workers idle)."""
    from .dispatch import RowBuffer, Task, plan_tasks
    from .grow import _neighbour_state
    from .runner import MuReport, _lost_row

    anything = False
    rows = RowBuffer(store, False, every=FLUSH_ROWS, on_existing="replace")

    def keep(row, sol):
        rep.solves += int(row.get("attempts") or 0)
        t = point_key(row["x_m"], row["y_m"], row["z_m"])
        status[t] = row["status"]
        if sol is not None:
            sols[t] = sol
        rows.add(row)

    def on_done(task, result):
        for row, sol in result[0]:
            keep(row, sol)

    def on_lost(task, st, reason):
        for q in task.payload:
            keep(_lost_row(ncfg, q, mu, st, reason), None)

    try:
        while True:
            new = _next_round(ncfg, key, at, admissible, status, tried_now, firsts if not anything else ())
            if not new:
                return anything
            anything = True
            rep.rounds += 1
            tasks = [Task("chain", [np.array(t)], [None], state=_neighbour_state(t, sols, steps, ncfg) or _moved(seeds, t))
                     for t in sorted(new)]
            rep.planned += len(tasks)
            plan_tasks(workers, tasks, mu, on_done, on_lost, MuReport(mu=mu),
                       desc=f"mu={mu:g} lift-off {key} round {rep.rounds}")
    finally:
        rows.flush()


def _next_round(ncfg, key, at, admissible, status, tried_now, firsts) -> list:
    """The targets of the next round of growing (:func:`_grow_rounds`), added to ``tried_now``:
    ``firsts`` (the first round's), then every lattice neighbour of the lift-off node and of its
    reachable targets not planned yet (or to plan again: ``timeout``, ``error``)."""
    from ..status import REACHABLE, RETRIED_ON_RESUME

    ny, nz = len(ncfg.sweep.grid.y_m), len(ncfg.sweep.grid.z_m)
    index = {v: k for k, v in at.items()}

    def fresh(t):
        return (t is not None and t in admissible and t not in tried_now
                and (t not in status or status[t] in RETRIED_ON_RESUME))

    new = [t for t in sorted(firsts) if fresh(t)]
    tried_now.update(new)
    sources = [key] + [index[k] for k, s in status.items() if s == REACHABLE and k in index]
    for src in sources:
        for n in _lattice_neighbours(src, ny, nz):
            t = at.get(n)
            if fresh(t):
                tried_now.add(t)
                new.append(t)
    return new
