"""A route of K jumps solved as one NLP (issue 35's check of the jump graph against a joint
multi-jump optimisation; ``benchmarks/bench_joint_routes.py``): :func:`joint_route`.

The NLP stacks K copies of the one-jump NLP of a graph's edges (its config, the point-target
transcription, ``weights.objective = "energy"``, the hard terminal rows): jump k lifts off from
the landing point of jump k - 1 and lands on the next, the K - 1 intermediate landing points
(Y_k, Z_k) [m] being decision variables on the plane X = the lattice's standoff, bounded by the
lattice's (Y, Z) rectangle.  The graph's forbidden regions are not rows of it (it is meant for a
lattice without them; the result gives its landing points, to be checked against them).  Its objective is the sum of the K
jumps' objectives (their winch energies, smoothed as the energy objective is).  Each jump of the
solution is then replayed and verified on its own, as any plan is (:meth:`Planner.finish`), and
the route's winch energy is the sum of the replayed energies.

Starts: ``"graph"`` -- the graph's least-energy route of exactly K jumps (its stored plans and its
intermediate nodes), when it has one; ``"line"`` -- the intermediate points evenly on the segment
from start to goal, every jump from the planner's first cold start (the pendulum guess).

Only for a scene whose lift-off frame and path thresholds do not depend on the point (a plane
wall at X = 0, no obstacles): :func:`joint_route` refuses others.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

STARTS = ("graph", "line")
JOINT_MAX_ITER = 1500


@dataclass
class JointResult:
    """One joint solve: its start, the IPOPT status, iterations and time [s], the landing
    points (Y, Z) [m] (the start, the K - 1 intermediate ones, the goal), every jump's verdict
    and replayed winch energy [J], and the total (NaN unless every jump verified)."""

    start: str
    n_jumps: int
    solver_status: str = ""
    success: bool = False
    iterations: int = 0
    solve_time_s: float = 0.0
    points_m: list = field(default_factory=list)
    statuses: list = field(default_factory=list)
    energies_J: list = field(default_factory=list)

    @property
    def verified(self) -> bool:
        return self.success and len(self.statuses) == self.n_jumps and all(s == "verified" for s in self.statuses)

    @property
    def winch_energy_J(self) -> float:
        return float(sum(self.energies_J)) if self.verified else math.nan


def _energy_planner(path):
    """(graph config with the energy objective, its point-target planner, the graph's meta)."""
    import dataclasses

    from ..config import load_config_text, make_planner
    from .graph import graph_config, read_graph_meta

    meta = read_graph_meta(path)
    cfg = load_config_text(meta["config_toml"], meta.get("name") or "graph")
    gcfg = graph_config(cfg)
    gcfg = dataclasses.replace(gcfg, weights=dataclasses.replace(gcfg.weights, objective="energy"),
                               ocp=dataclasses.replace(gcfg.ocp, compiled=False, solver="ipopt"))
    if gcfg.scene.obstacles or type(gcfg.scene.wall).__name__ != "Wall":
        raise InputError("DIR", str(path), "a graph on the plane wall without obstacles (the joint NLP's lift-off "
                         "frame and thresholds are those of the start)")
    return gcfg, make_planner(gcfg, patch=None), meta


def _joint_nlp(planner, K: int, p_start, p_goal, mu, frame, thr, standoff, box):
    """The stacked NLP: ({x, f, g}, lbx, ubx, lbg, ubg, the slices of each jump's w)."""
    import casadi as ca

    js = planner.solver
    tr = js.tr
    F = ca.Function("f", [tr.nlp["x"], tr.nlp["p"]], [tr.nlp["f"]])
    G = ca.Function("g", [tr.nlp["x"], tr.nlp["p"]], [tr.nlp["g"]])
    ws = [ca.SX.sym(f"w{k}", tr.n_w) for k in range(K)]
    yz = ca.SX.sym("yz", 2 * (K - 1))
    pts = [ca.DM(p_start)] + [ca.vertcat(standoff, yz[2 * k], yz[2 * k + 1]) for k in range(K - 1)] + [ca.DM(p_goal)]
    f, g = 0.0, []
    lbg1, ubg1 = js.bounds_g("hard")
    for k in range(K):
        P = ca.vertcat(pts[k], pts[k + 1], mu, ca.DM(frame.normal), ca.DM(frame.tangent), ca.DM(thr), 1.0, 0.0)
        f = f + F(ws[k], P)
        g.append(G(ws[k], P))
    (ylo, yhi), (zlo, zhi) = box
    lbx = np.concatenate([tr.lbw] * K + [np.tile([ylo, zlo], K - 1)])
    ubx = np.concatenate([tr.ubw] * K + [np.tile([yhi, zhi], K - 1)])
    nlp = {"x": ca.vertcat(*ws, yz), "f": f, "g": ca.vertcat(*g)}
    slices = [slice(k * tr.n_w, (k + 1) * tr.n_w) for k in range(K)]
    return nlp, lbx, ubx, np.tile(lbg1, K), np.tile(ubg1, K), slices


def _start_guess(planner, start: str, K: int, pts, mu, frame, stored) -> np.ndarray | None:
    """The joint start: each jump's w (a stored plan of the graph's route, or the pendulum
    guess), then the intermediate (Y, Z)."""
    from ..jump.guess import pendulum_guess

    n_w = planner.solver.tr.n_w
    parts = []
    for k in range(K):
        if start == "graph":
            w = stored[k]
            if w is None or len(w) < n_w:
                return None
            parts.append(np.asarray(w, float)[:n_w])   # a patch's 3 offsets are the last of a graph plan's w
        else:
            parts.append(pendulum_guess(planner.solver, pts[k], pts[k + 1], frame.normal, frame.tangent, mu))
    parts.append(np.array([c for p in pts[1:-1] for c in (p[1], p[2])], float))
    return np.concatenate(parts)


def _graph_route_start(path, meta, start, goal, K, mu):
    """(points [m] of the graph's least-energy route of exactly K jumps, each jump's stored w),
    or None when its best route within K jumps has another number of jumps or there is none."""
    from ..config import load_config_text
    from .dataset import load_warm_starts, point_key
    from .graph import graph_config, node_config, node_dir_name
    from .route import find_route

    r = find_route(path, start, goal, "energy", K, mu)
    if not r.found or len(r.jumps) != K:
        return None
    gcfg = graph_config(load_config_text(meta["config_toml"], meta.get("name") or "graph"))
    pts, ws = [np.asarray(r.jumps[0]["p0_m"], float)], []
    for j in r.jumps:
        ncfg, _ = node_config(gcfg, j["p0_m"])
        sols = load_warm_starts(path / node_dir_name(*j["from_m"]), r.mu, ncfg.result_hash())
        key = point_key(*j["target_m"])
        ws.append(sols.get(key, (None,))[0])
        pts.append(np.asarray(j["target_m"], float))
    return pts, ws, r


def joint_route(path, start, goal, n_jumps: int, starts=STARTS, mu=None, max_iter: int = JOINT_MAX_ITER) -> list:
    """The joint NLP of ``n_jumps`` jumps from node ``start`` to node ``goal`` ((Y, Z) [m]) of the
    graph in ``path``, solved from each of ``starts``: a :class:`JointResult` per start tried (a
    "graph" start only where the graph has a route of exactly ``n_jumps`` jumps)."""
    import casadi as ca
    from pathlib import Path

    from .route import graph_edges

    path = Path(path)
    gcfg, planner, meta = _energy_planner(path)
    _, mu, _ = graph_edges(path, mu)
    nodes = {(n["y_m"], n["z_m"]): n for n in meta["nodes"]}
    p_start = np.asarray(nodes[tuple(start)]["p0_m"], float)
    p_goal = np.asarray(nodes[tuple(goal)]["p0_m"], float)
    frame = planner.frame(p_start)
    thr = planner.thresholds(p_start, p_goal)
    box = ((min(meta["y_m"]), max(meta["y_m"])), (min(meta["z_m"]), max(meta["z_m"])))
    nlp, lbx, ubx, lbg, ubg, slices = _joint_nlp(planner, n_jumps, p_start, p_goal, mu, frame, thr,
                                                 float(p_start[0]), box)
    solver = ca.nlpsol("joint", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False,
                                                "ipopt.max_iter": max_iter, "ipopt.tol": 1e-8})
    out = []
    graph_start = _graph_route_start(path, meta, tuple(start), tuple(goal), n_jumps, mu) if "graph" in starts else None
    for name in starts:
        if name == "graph":
            if graph_start is None:
                continue
            pts, stored, _ = graph_start
        else:
            pts = [p_start + (p_goal - p_start) * k / n_jumps for k in range(n_jumps + 1)]
            stored = None
        x0 = _start_guess(planner, name, n_jumps, pts, mu, frame, stored)
        if x0 is None:
            continue
        t0 = time.perf_counter()
        res = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        st = solver.stats()
        jr = JointResult(start=name, n_jumps=n_jumps, solver_status=str(st.get("return_status", "")),
                         success=bool(st.get("success", False)), iterations=int(st.get("iter_count", 0)),
                         solve_time_s=time.perf_counter() - t0)
        x = np.asarray(res["x"]).ravel()
        yz = x[n_jumps * planner.solver.tr.n_w:]
        legs = [p_start] + [np.array([p_start[0], yz[2 * k], yz[2 * k + 1]]) for k in range(n_jumps - 1)] + [p_goal]
        jr.points_m = [[float(p[1]), float(p[2])] for p in legs]
        _verify_legs(planner, jr, x, slices, legs, mu, frame, thr)
        out.append(jr)
    return out


def _verify_legs(planner, jr: JointResult, x, slices, legs, mu, frame, thr) -> None:
    """Replay and verify every jump of the joint solution on its own (its verdict, its energy)."""
    from ..jump.solver import Solution

    for k, sl in enumerate(slices):
        w = x[sl]
        sol = Solution(w=w, lam_x=np.zeros_like(w), lam_g=np.zeros(planner.solver.tr.n_g), success=jr.success,
                       solver_status=jr.solver_status, iterations=jr.iterations, solve_time_s=jr.solve_time_s,
                       objective=math.nan)
        plan = planner.finish(legs[k], legs[k + 1], mu, frame, thr, sol, "hard", jr.solve_time_s, jr.iterations, 1,
                              f"joint-{jr.start}")
        jr.statuses.append(plan.status)
        d = plan.as_dict()
        jr.energies_J.append(float(d.get("winch_energy_J", math.nan)))
