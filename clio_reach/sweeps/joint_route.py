"""A route of K jumps solved as one NLP (issue 35's check of the jump graph against a joint
multi-jump optimisation; ``benchmarks/bench_joint_routes.py``): :func:`joint_route`.

The NLP stacks K copies of the one-jump NLP of a graph's edges (its config, the point-target
transcription, ``weights.objective = "energy"``, the hard terminal rows): jump k lifts off from
the landing point of jump k - 1 and lands on the next.  The decision variables beside the K
jumps' are the K - 1 intermediate landing points' (Y_k, Z_k) [m], bounded by the lattice's
(Y, Z) rectangle, and with ``landing = "patch"`` (the default: issue 35's "inside allowed
patches") each by the landing patch of one allowed node, the square of the graph's ``patch_m``
round it (the node's point for ``patch_m = 0``: the landing then is the node), the node chosen per
start (:func:`patch_nodes`); everything the one-jump NLP takes as a parameter for a given point is a
symbolic function of them, posed as the pipeline poses it for a numeric point:

* the landing point on the lattice's surface: p = (X_front(Y, Z) + standoff, Y, Z) [m], as
  :func:`~clio_reach.physics.targets.target_point` (a plane: linear; a height map: its CasADi
  cubic B-spline, twice differentiable, so its derivatives are exact rows of the NLP);
* the lift-off frame at p: n = grad d / |grad d| of the surface's signed distance d, t = e_Z x n
  normalised (:func:`~clio_reach.physics.scene.lift_off_frame`'s rule, for the lattice's surface);
* the path thresholds min(clearance_i, d_i(p0)) per surface (wall and obstacles, the pillar's
  included: :func:`~clio_reach.physics.scene.path_thresholds`), the OCP's own path rows then
  keeping every jump's path off every surface as a one-jump plan's;
* p outside every obstacle by more than ``-landing_tol_m`` (the exclusion of a target,
  :func:`~clio_reach.physics.scene.target_exclusion`).

**Forbidden regions as rows.**  A landing point must lie in the patch of a node the graph can
land on: outside the graph's forbidden rectangles and polygons, and outside the cell (the
rectangle half a lattice step either way: the lattice's patches are points, ``patch_m = 0``, so
a point belongs to its nearest node's cell) of every forbidden (``inf`` cost) or excluded node,
contiguous such cells merged into rectangles.  Every region must be convex (a non-convex polygon
is refused); for a convex region with edges' outward unit normals n_i and offsets b_i, "outside"
is max_i s_i >= 0 with s_i = n_i . q - b_i [m].  The max is not differentiable and a per-start
choice of one edge (a disjunction fixed by the start) would forbid the landing to slide round a
corner, so the row is the smoothed max, log-sum-exp with sharpness kappa [1/m]:
LSE(s) = (1/kappa) log sum_i exp(kappa s_i) >= log(m)/kappa.  As max <= LSE <= max + log(m)/kappa,
the row implies max s_i >= 0 (never inside) and admits every point at least
log(m)/kappa = ``OUTSIDE_MARGIN_M`` outside: conservative by at most that, smooth everywhere
(it is evaluated shifted by max s_i, the same value without overflow).  After the solve every
landing point is checked exactly with the graph's own tests (its nodes' ``forbidden`` and
``excluded`` flags for the point's cell, :meth:`GraphSettings.in_forbidden_region`,
:func:`target_exclusion`): a solution with one in a forbidden place is not verified.

Its objective is the sum of the K jumps' objectives (their winch energies, smoothed as the
energy objective is).  Each jump of the solution is then replayed and verified on its own, with
the frame and thresholds the pipeline computes for its lift-off point (:meth:`Planner.frame`,
:meth:`Planner.thresholds`, :meth:`Planner.finish`); a jump whose replay disagrees
("unverified": e.g. its path between the NLP's nodes a centimetre inside the pillar) is planned
again alone between the same two points (:meth:`Planner.plan`, warm from its joint plan, then
the cold starts) and counts when that verifies (``JointResult.replanned``); the route's winch
energy is the sum of the replayed energies.

Starts: ``"graph"`` -- the graph's least-energy route of exactly K jumps (its stored plans and
its intermediate nodes), when it has one; ``"line"`` -- the intermediate points evenly on the
segment from start to goal; ``"left"``, ``"right"`` -- the same moved ``BEND_M`` sideways (left
of the direction start -> goal, and right), clipped into the lattice's rectangle; the last three
with every jump from the planner's first cold start (the pendulum guess).  ``"pinned"`` (a
diagnostic, not among the default starts): the graph start with its landing points fixed at the
graph's nodes, i.e. the graph's own route re-optimised as one NLP -- its energy below the
graph's says the graph's edge plans are not the least-energy plans of their jumps, the rest of
a joint gain is the landing points' freedom off the lattice.

Refused (InputError): a robot with a foot offset (its landing point is a foot point, not the
CoM), a lattice on a surface other than a plane with n_X != 0 or a height map, a non-convex
forbidden polygon, a start or goal off the lattice, excluded or forbidden, a jump count outside
2 .. MAX_JOINT_JUMPS, an unknown start.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..keys import key_round

STARTS = ("graph", "line", "left", "right")
LANDINGS = ("patch", "surface")   # where the intermediate landings may be (joint_route's landing)
DIAGNOSTIC_STARTS = ("pinned",)   # the graph's route with its landing points fixed (not a joint route)
JOINT_MAX_ITER = 1500
MAX_JOINT_JUMPS = 5
OUTSIDE_MARGIN_M = 0.02   # the smoothed "outside" row's conservatism log(m)/kappa [m]
BEND_M = 1.0              # the sideways shift of the "left" and "right" starts [m]
FRAME_TOL = 1e-6          # the symbolic frame and the pipeline's agree to this [-]
ROW_MARGIN_M = 1e-3       # the landing rows' margin [m] beyond IPOPT's constraint tolerance (1e-4)


@dataclass
class JointResult:
    """One joint solve: its start, the IPOPT status, iterations and time [s], the landing
    points (Y, Z) [m] (the start, the K - 1 intermediate ones, the goal), every jump's verdict
    and replayed winch energy [J], why each intermediate landing is forbidden ("" where it is
    allowed, the graph's exact test), and the total (NaN unless every jump verified and every
    landing is allowed)."""

    start: str
    n_jumps: int
    solver_status: str = ""
    success: bool = False
    iterations: int = 0
    solve_time_s: float = 0.0
    points_m: list = field(default_factory=list)
    statuses: list = field(default_factory=list)
    energies_J: list = field(default_factory=list)
    forbidden: list = field(default_factory=list)
    reasons: list = field(default_factory=list)   # each jump's verdict's reason ("" when verified)
    replanned: list = field(default_factory=list)  # the jumps re-planned alone (their joint plan unverified)

    @property
    def verified(self) -> bool:
        return (self.success and len(self.statuses) == self.n_jumps and all(s == "verified" for s in self.statuses)
                and not any(self.forbidden))

    @property
    def winch_energy_J(self) -> float:
        return float(sum(self.energies_J)) if self.verified else math.nan


# --- the scene's pieces as functions of the landing point -------------------------------------------


@dataclass(frozen=True)
class ConvexRegion:
    """A convex forbidden region in (Y, Z): its edges' outward unit normals (m, 2) [-] and
    offsets (m,) [m] (outside an edge: n . q > b)."""

    name: str
    normals: np.ndarray
    offsets: np.ndarray


def convex_region(vertices, name: str) -> ConvexRegion:
    """The half-planes of a convex polygon ((y, z) [m], in order, either way round); InputError
    when it is not convex (the joint NLP's outside row needs convex regions)."""
    v = np.asarray(vertices, float)
    e = np.roll(v, -1, axis=0) - v
    cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    if not (np.all(cross >= -1e-12) or np.all(cross <= 1e-12)) or not np.any(np.abs(cross) > 1e-12):
        raise InputError(name, v.tolist(), "a convex polygon (the joint NLP keeps landings out of convex regions)",
                         "split it into convex ones")
    sign = 1.0 if cross.sum() > 0 else -1.0   # counter-clockwise: the outward normal is the edge turned right
    nrm = sign * np.column_stack([e[:, 1], -e[:, 0]])
    keep = np.linalg.norm(nrm, axis=1) > 0
    nrm = nrm[keep] / np.linalg.norm(nrm[keep], axis=1)[:, None]
    return ConvexRegion(name, nrm, np.einsum("ij,ij->i", nrm, v[keep]))


def _rectangle(name, y_lo, y_hi, z_lo, z_hi) -> ConvexRegion:
    return convex_region([[y_lo, z_lo], [y_hi, z_lo], [y_hi, z_hi], [y_lo, z_hi]], name)


def _cell_edges(values) -> np.ndarray:
    """The cell bounds [m] of sorted lattice values: midpoints, half a step beyond the ends."""
    v = np.asarray(values, float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def forbidden_regions(gs, meta) -> list:
    """Every region a landing must stay out of (module docstring): the graph's rectangles and
    polygons, and the cells of its forbidden and excluded nodes, a row's contiguous cells one
    rectangle, equal runs of consecutive rows merged."""
    out = [_rectangle(f"graph.forbidden[{i}]", *r[0], *r[1]) for i, r in enumerate(gs.forbidden)]
    out += [convex_region(p, f"graph.forbidden[{len(gs.forbidden) + i}]") for i, p in enumerate(gs.polygons)]
    ys, zs = list(meta["y_m"]), list(meta["z_m"])
    oy, oz = np.argsort(ys), np.argsort(zs)
    ey, ez = _cell_edges(np.sort(ys)), _cell_edges(np.sort(zs))
    bad = {(n["iy"], n["iz"]) for n in meta["nodes"] if n["forbidden"] or n.get("excluded")}
    runs = []   # (iz sorted index, iy lo, iy hi) in sorted indices
    for kz, iz in enumerate(oz):
        ky = 0
        while ky < len(oy):
            if (int(oy[ky]), int(iz)) in bad:
                k0 = ky
                while ky + 1 < len(oy) and (int(oy[ky + 1]), int(iz)) in bad:
                    ky += 1
                runs.append([kz, kz, k0, ky])
            ky += 1
    merged = []
    for r in runs:
        m = next((m for m in merged if m[1] == r[0] - 1 and m[2:] == r[2:]), None)
        if m is not None:
            m[1] = r[0]
        else:
            merged.append(r)
    out += [_rectangle(f"the cells of the forbidden or excluded nodes Y {ey[a]:g} .. {ey[b + 1]:g}, "
                       f"Z {ez[c]:g} .. {ez[d + 1]:g}", ey[a], ey[b + 1], ez[c], ez[d + 1])
            for c, d, a, b in merged]
    return out


def outside_row(region: ConvexRegion, q):
    """LSE(s) - log(m)/kappa >= 0 (module docstring) of the (Y, Z) q (CasADi) [m]."""
    import casadi as ca

    m = len(region.offsets)
    kappa = math.log(m) / OUTSIDE_MARGIN_M
    s = [float(n[0]) * q[0] + float(n[1]) * q[1] - float(b) for n, b in zip(region.normals, region.offsets)]
    top = s[0]
    for si in s[1:]:
        top = ca.fmax(top, si)
    return top + ca.log(sum(ca.exp(kappa * (si - top)) for si in s)) / kappa - OUTSIDE_MARGIN_M


def why_forbidden(gs, meta, scene, clearances_m, landing_tol_m: float, p) -> str:
    """Why the landing point p [m] is no allowed landing, "" when it is: the graph's own tests
    (its cell's node forbidden or excluded, :meth:`GraphSettings.in_forbidden_region`,
    :func:`~clio_reach.physics.scene.target_exclusion`)."""
    from ..physics.scene import target_exclusion

    y, z = float(p[1]), float(p[2])
    iy = int(np.argmin(np.abs(np.asarray(meta["y_m"]) - y)))
    iz = int(np.argmin(np.abs(np.asarray(meta["z_m"]) - z)))
    node = next(n for n in meta["nodes"] if n["iy"] == iy and n["iz"] == iz)
    if node["forbidden"]:
        return f"in the cell of the forbidden node ({node['y_m']:g}, {node['z_m']:g})"
    if node.get("excluded"):
        return f"in the cell of the excluded node ({node['y_m']:g}, {node['z_m']:g}): {node['excluded']}"
    if gs.in_forbidden_region(y, z):
        return "in a [graph] forbidden region"
    return target_exclusion(scene, p, clearances_m, landing_tol_m) or ""


def surface_functions(scene, surface, standoff_m: float, clearances_m):
    """CasADi Functions of the scene for a free landing point: point((Y, Z)) -> p [m] (the
    surface's front plus the standoff along X), frames(p) -> (n_i, t_i) [-] of every surface i
    (n_i = grad d_i / |grad d_i|, t_i = e_Z x n_i normalised: lift_off_frame's rule for surface i),
    thresholds(p0) [m] per surface, distances(p) [m] per surface.  InputError for a lattice
    surface without a front X(Y, Z)."""
    import casadi as ca

    kind = getattr(surface, "kind", "")
    lin = getattr(surface, "linear", False) and abs(getattr(surface, "normal", (0.0,))[0]) > 1e-12
    if kind != "heightmap" and not lin:
        raise InputError("graph.surface", surface.name, "a plane wall (n_X != 0) or a height map for the joint NLP")
    yz, p = ca.SX.sym("yz", 2), ca.SX.sym("p", 3)
    slope = 1.0 if kind == "heightmap" else float(surface.normal[0])   # d is linear in X with this slope
    x_front = -surface.signed_distance(ca.vertcat(0.0, yz[0], yz[1]), sqrt=ca.sqrt) / slope
    point = ca.Function("point", [yz], [ca.vertcat(x_front + standoff_m, yz[0], yz[1])])
    d = [s.signed_distance(p, sqrt=ca.sqrt) for s in scene.surfaces]
    frames = []
    for di in d:
        grad = ca.gradient(di, p)
        n = grad / ca.norm_2(grad)
        t = ca.cross(ca.DM([0.0, 0.0, 1.0]), n)
        frames += [n, t / ca.norm_2(t)]
    frame = ca.Function("frames", [p], frames)
    thr = ca.Function("thr", [p], [ca.vertcat(*[ca.fmin(float(c), di) for c, di in zip(clearances_m, d)])])
    dist = ca.Function("dist", [p], [ca.vertcat(*d)])
    return point, frame, thr, dist


# --- the NLP -----------------------------------------------------------------------------------------


@dataclass
class JointProblem:
    """The stacked NLP ({x, f, g} and bounds), each jump's slice of x, the intermediate
    points' (Y, Z) offset in x, and the Functions of the scene."""

    nlp: dict          # its parameter p: the lift-off surface of each intermediate point, one-hot
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    slices: list
    i_yz: int
    point: object


def joint_problem(planner, K: int, p_start, p_goal, mu, box, regions, fns, landing_tol_m) -> JointProblem:
    """The K-jump NLP from p_start to p_goal [m] (module docstring).  The lift-off frame at an
    intermediate point is that of the surface its parameter selects (one-hot, chosen per start:
    the nearest surface at the start's point, as lift_off_frame chooses), and rows
    sel_i (d_i(p)^2 - d_j(p)^2) <= 0 keep the point where that surface stays the nearest, so the
    frame is the pipeline's at the solution too (a smooth row where the rule's argmin is not)."""
    import casadi as ca

    point, frames, thr_fn, dist = fns
    js = planner.solver
    tr = js.tr
    ns = len(planner.scene.surfaces)
    F = ca.Function("f", [tr.nlp["x"], tr.nlp["p"]], [tr.nlp["f"]])
    G = ca.Function("g", [tr.nlp["x"], tr.nlp["p"]], [tr.nlp["g"]])
    ws = [ca.SX.sym(f"w{k}", tr.n_w) for k in range(K)]
    yz = ca.SX.sym("yz", 2 * (K - 1))
    sel = ca.SX.sym("sel", ns * (K - 1))
    mids = [point(yz[2 * k:2 * k + 2]) for k in range(K - 1)]
    pts = [ca.DM(p_start)] + mids + [ca.DM(p_goal)]
    fr0 = planner.frame(p_start)
    f, g = 0.0, []
    lbg1, ubg1 = js.bounds_g("hard")
    for k in range(K):
        if k == 0:
            n, t = ca.DM(fr0.normal), ca.DM(fr0.tangent)
        else:
            fk = frames(pts[k])
            n = sum(sel[(k - 1) * ns + i] * fk[2 * i] for i in range(ns))
            t = sum(sel[(k - 1) * ns + i] * fk[2 * i + 1] for i in range(ns))
        part = {"p0": pts[k], "pf": pts[k + 1], "mu": mu, "normal": n, "tangent": t, "thresholds": thr_fn(pts[k]),
                "a_cost": 1.0, "b_miss": 0.0}   # the hard mode's weights (JumpSolver.parameters)
        P = ca.vertcat(*[part[name] for name, _ in tr.parameters.names])
        f = f + F(ws[k], P)
        g.append(G(ws[k], P))
    lbg, ubg = [np.tile(lbg1, K)], [np.tile(ubg1, K)]
    n_obs = ns - 1
    for k, p in enumerate(mids):
        for reg in regions:
            g.append(outside_row(reg, yz[2 * k:2 * k + 2]))
        d = dist(p)
        if n_obs:
            g.append(d[1:])
            g += [sel[k * ns + i] * (d[i] ** 2 - d[j] ** 2 + ROW_MARGIN_M * (ca.fabs(d[i]) + ca.fabs(d[j])))
                  for i in range(ns) for j in range(ns) if i != j]   # |d_i| <= |d_j| - ROW_MARGIN_M
        lbg.append(np.concatenate([np.zeros(len(regions)), np.full(n_obs, ROW_MARGIN_M - landing_tol_m),
                                   np.full(ns * (ns - 1), -np.inf)]))
        ubg.append(np.concatenate([np.full(len(regions) + n_obs, np.inf), np.zeros(ns * (ns - 1))]))
    (ylo, yhi), (zlo, zhi) = box
    lbx = np.concatenate([tr.lbw] * K + [np.tile([ylo, zlo], K - 1)])
    ubx = np.concatenate([tr.ubw] * K + [np.tile([yhi, zhi], K - 1)])
    nlp = {"x": ca.vertcat(*ws, yz), "p": sel, "f": f, "g": ca.vertcat(*g)}
    slices = [slice(k * tr.n_w, (k + 1) * tr.n_w) for k in range(K)]
    return JointProblem(nlp, lbx, ubx, np.concatenate(lbg), np.concatenate(ubg), slices, K * tr.n_w, point)


def _start_points(name: str, K: int, a, b, box) -> list:
    """The (Y, Z) [m] of the start ``name``'s landing points (start, intermediate, goal)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    side = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-12)
    shift = {"line": 0.0, "left": BEND_M, "right": -BEND_M}[name]
    lo, hi = np.array([box[0][0], box[1][0]]), np.array([box[0][1], box[1][1]])
    return [a] + [np.clip(a + d * k / K + shift * side, lo, hi) for k in range(1, K)] + [b]


def _start_guess(planner, start: str, pts, mu, stored) -> np.ndarray | None:
    """The joint start: each jump's w (a stored plan of the graph's route, or the pendulum
    guess in the pipeline's frame), then the intermediate (Y, Z)."""
    from ..jump.guess import pendulum_guess

    n_w = planner.solver.tr.n_w
    parts = []
    for k in range(len(pts) - 1):
        if start == "graph":
            w = stored[k]
            if w is None or len(w) < n_w:
                return None
            parts.append(np.asarray(w, float)[:n_w])   # a patch's 3 offsets are the last of a graph plan's w
        else:
            fr = planner.frame(pts[k])
            parts.append(pendulum_guess(planner.solver, pts[k], pts[k + 1], fr.normal, fr.tangent, mu))
    parts.append(np.array([c for p in pts[1:-1] for c in (p[1], p[2])], float))
    return np.concatenate(parts)


# --- the graph's side --------------------------------------------------------------------------------


def _energy_config(path):
    """(graph config with the energy objective, the graph's meta, the [graph] settings)."""
    import dataclasses

    from ..config import load_config_text
    from .graph import graph_config, read_graph_meta

    meta = read_graph_meta(path)
    cfg = load_config_text(meta["config_toml"], meta.get("name") or "graph")
    gcfg = graph_config(cfg)
    gcfg = dataclasses.replace(gcfg, weights=dataclasses.replace(gcfg.weights, objective="energy"),
                               ocp=dataclasses.replace(gcfg.ocp, compiled=False, solver="ipopt"))
    if float(gcfg.robot.foot_offset_m) != 0.0:
        raise InputError("robot.leg.foot_offset_m", float(gcfg.robot.foot_offset_m),
                         "0 for the joint NLP (its landing points are centres of mass)")
    return gcfg, meta, cfg.graph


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
    gcfg = graph_config(load_config_text(meta["config_toml"], meta.get("name") or "graph"))   # the edges' own
    pts, ws = [np.asarray(r.jumps[0]["p0_m"], float)], []
    for j in r.jumps:
        ncfg, _ = node_config(gcfg, j["p0_m"])
        sols = load_warm_starts(path / node_dir_name(*j["from_m"]), r.mu, ncfg.result_hash())
        ws.append(sols.get(point_key(*j["target_m"]), (None,))[0])
        pts.append(np.asarray(j["target_m"], float))
    return pts, ws


def _check_request(n_jumps, starts) -> tuple:
    if isinstance(n_jumps, bool) or not isinstance(n_jumps, (int, np.integer)) or not 2 <= n_jumps <= MAX_JOINT_JUMPS:
        raise InputError("n_jumps", n_jumps, f"an integer from 2 to {MAX_JOINT_JUMPS} (the joint NLP's jumps)")
    starts = tuple(starts)
    bad = [s for s in starts if s not in STARTS + DIAGNOSTIC_STARTS]
    if bad or not starts:
        raise InputError("starts", list(starts), "one or more of "
                         + ", ".join(repr(s) for s in STARTS + DIAGNOSTIC_STARTS))
    return int(n_jumps), starts


def patch_nodes(meta, yzs) -> list:
    """The allowed nodes (not forbidden, not excluded) whose patches the intermediate landing
    points ``yzs`` [(Y, Z) m] (the start's, the first and last being the route's start and goal)
    are held in by ``landing = "patch"``: each the allowed node nearest its point, neither the
    route's start nor goal nor the node chosen before it (a jump goes somewhere); [(Y, Z)]."""
    ok = [(float(n["y_m"]), float(n["z_m"])) for n in meta["nodes"] if not n["forbidden"] and not n.get("excluded")]
    ends = {tuple(map(key_round, yzs[0])), tuple(map(key_round, yzs[-1]))}
    out, last = [], None
    for q in yzs[1:-1]:
        cand = [n for n in ok if tuple(map(key_round, n)) not in ends and n != last] or ok
        last = min(cand, key=lambda n: (math.hypot(n[0] - q[0], n[1] - q[1]), n))
        out.append(last)
    return out


def _patch_bounds(jp, lbx, ubx, nodes, side_m: float, box):
    """``lbx``, ``ubx`` with intermediate landing k held in the patch of ``nodes[k]``: the
    square of side ``side_m`` [m] round it (a point for ``patch_m = 0``), within ``box``."""
    lbx, ubx = lbx.copy(), ubx.copy()
    h = 0.5 * float(side_m)
    for k, (y, z) in enumerate(nodes):
        i = jp.i_yz + 2 * k
        lbx[i], ubx[i] = max(y - h, box[0][0]), min(y + h, box[0][1])
        lbx[i + 1], ubx[i + 1] = max(z - h, box[1][0]), min(z + h, box[1][1])
    return lbx, ubx


def joint_route(path, start, goal, n_jumps: int, starts=STARTS, mu=None, max_iter: int = JOINT_MAX_ITER,
                landing: str = "patch") -> list:
    """The joint NLP of ``n_jumps`` jumps from node ``start`` to node ``goal`` ((Y, Z) [m]) of the
    graph in ``path``, solved from each of ``starts``: a :class:`JointResult` per start tried (a
    "graph" start only where the graph has a route of exactly ``n_jumps`` jumps).  ``landing``:
    ``"patch"`` (the issue's "inside allowed patches"): each intermediate landing within the
    landing patch of one allowed node, the square of the graph's ``patch_m`` round it (the node's
    point for ``patch_m = 0``), the node chosen per start (:func:`patch_nodes`; the graph start's
    own nodes); ``"surface"``: anywhere on the surface in the lattice's rectangle outside the
    forbidden regions."""
    import casadi as ca

    from .route import _graph_mu, _node, graph_edges

    from ..config import make_planner
    from ..physics.targets import find_surface

    n_jumps, starts = _check_request(n_jumps, starts)
    if landing not in LANDINGS:
        raise InputError("landing", landing, " or ".join(repr(v) for v in LANDINGS))
    path = Path(path)
    gcfg, meta, gs = _energy_config(path)
    ys, zs = meta["y_m"], meta["z_m"]
    by_k = {n["iz"] * len(ys) + n["iy"]: n for n in meta["nodes"]}
    p_start, p_goal = (np.asarray(by_k[_node(ys, zs, by_k, p, f)]["p0_m"], float)
                       for p, f in ((start, "start"), (goal, "goal")))
    if {"graph", "pinned"} & set(starts):   # the edges' mu; without the graph's route the NLP needs no edge
        _, mu, _ = graph_edges(path, mu)
    else:
        mu = _graph_mu({key_round(m) for m in gcfg.sweep.mu}, mu, "mu")
    surface = find_surface(gcfg.scene, gcfg.sweep.grid.surface)
    planner = make_planner(gcfg, patch=None)
    fns = surface_functions(gcfg.scene, surface, float(meta["standoff_m"]), planner.clearances_m)
    regions = forbidden_regions(gs, meta)
    box = ((min(ys), max(ys)), (min(zs), max(zs)))
    tol = float(gcfg.checks.landing_tol_m)
    jp = joint_problem(planner, n_jumps, p_start, p_goal, mu, box, regions, fns, tol)
    solver = ca.nlpsol("joint", "ipopt", jp.nlp, {"ipopt.print_level": 0, "print_time": False,
                                                  "ipopt.max_iter": max_iter, "ipopt.tol": 1e-8})
    graph_start = (_graph_route_start(path, meta, tuple(start), tuple(goal), n_jumps, mu)
                   if {"graph", "pinned"} & set(starts) else None)
    out = []
    for name in starts:
        lbx, ubx = jp.lbx, jp.ubx
        if name in ("graph", "pinned"):
            if graph_start is None:
                continue
            pts, stored = graph_start
            if name == "pinned":
                lbx, ubx = lbx.copy(), ubx.copy()
                lbx[jp.i_yz:] = ubx[jp.i_yz:] = [c for q in pts[1:-1] for c in (q[1], q[2])]
        else:
            yzs = _start_points(name, n_jumps, p_start[1:], p_goal[1:], box)
            if landing == "patch":
                yzs = [yzs[0]] + [np.asarray(n, float) for n in patch_nodes(meta, yzs)] + [yzs[-1]]
            pts = [p_start] + [np.asarray(jp.point(q)).ravel() for q in yzs[1:-1]] + [p_goal]
            stored = None
        if landing == "patch" and name != "pinned":
            lbx, ubx = _patch_bounds(jp, lbx, ubx, [(float(q[1]), float(q[2])) for q in pts[1:-1]],
                                     float(meta.get("patch_m") or 0.0), box)
        x0 = _start_guess(planner, "graph" if name == "pinned" else name, pts, mu, stored)
        if x0 is None:
            continue
        ns = len(gcfg.scene.surfaces)
        sel = np.zeros(ns * (n_jumps - 1))
        for k, q in enumerate(pts[1:-1]):
            sel[k * ns + planner.frame(q).surface_index] = 1.0
        t0 = time.perf_counter()
        res = solver(x0=x0, p=sel, lbx=lbx, ubx=ubx, lbg=jp.lbg, ubg=jp.ubg)
        st = solver.stats()
        jr = JointResult(start=name, n_jumps=n_jumps, solver_status=str(st.get("return_status", "")),
                         success=bool(st.get("success", False)), iterations=int(st.get("iter_count", 0)),
                         solve_time_s=time.perf_counter() - t0)
        x = np.asarray(res["x"]).ravel()
        yz = x[jp.i_yz:]
        legs = [p_start] + [np.asarray(jp.point(yz[2 * k:2 * k + 2])).ravel() for k in range(n_jumps - 1)] + [p_goal]
        jr.points_m = [[float(p[1]), float(p[2])] for p in legs]
        jr.forbidden = [why_forbidden(gs, meta, gcfg.scene, planner.clearances_m, tol, p) for p in legs[1:-1]]
        _verify_legs(planner, jr, x, jp.slices, legs, mu, fns[1], sel)
        out.append(jr)
    return out


def _verify_legs(planner, jr: JointResult, x, slices, legs, mu, frame_fn, sel) -> None:
    """Replay and verify every jump of the joint solution on its own (its verdict, its energy),
    in the frame and with the thresholds the pipeline computes for its lift-off point; a jump
    whose symbolic frame differs from that (another surface nearest) is "frame differs"."""
    from ..jump.solver import Solution

    for k, sl in enumerate(slices):
        w = x[sl]
        frame = planner.frame(legs[k])
        n_sym = frame_fn(legs[k])[2 * frame.surface_index]   # the posed frame, if its surface was the nearest
        if k > 0 and (sel[(k - 1) * len(planner.scene.surfaces) + frame.surface_index] != 1.0
                      or np.max(np.abs(np.asarray(n_sym).ravel() - frame.normal)) > FRAME_TOL):
            jr.statuses.append("frame differs")
            jr.energies_J.append(math.nan)
            jr.reasons.append(f"the nearest surface at its lift-off is {frame.surface_name}, not the one posed")
            continue
        thr = planner.thresholds(legs[k], legs[k + 1])
        sol = Solution(w=w, lam_x=np.zeros_like(w), lam_g=np.zeros(planner.solver.tr.n_g), success=jr.success,
                       solver_status=jr.solver_status, iterations=jr.iterations, solve_time_s=jr.solve_time_s,
                       objective=math.nan)
        plan = planner.finish(legs[k], legs[k + 1], mu, frame, thr, sol, "hard", jr.solve_time_s, jr.iterations, 1,
                              f"joint-{jr.start}")
        if jr.success and plan.status == "unverified":   # its replay disagrees (e.g. between the nodes):
            again = planner.plan(legs[k], legs[k + 1], mu, warm=sol, warm_label=f"joint-{jr.start}")
            if again.verified:                            # the jump alone between the same points
                plan = again
                jr.replanned.append(k)
        jr.statuses.append(plan.status)
        jr.reasons.append(plan.reason)
        jr.energies_J.append(float(plan.as_dict().get("winch_energy_J", math.nan)))
