"""The best route across a wall over a stored jump graph (``clio-reach route``, :func:`find_route`,
``clio_reach.route``): an exact shortest path over the graph's verified edges
(:mod:`clio_reach.sweeps.graph`).

* An *edge* is a ``reachable`` row of the graph (a plan whose replay lands within
  ``checks.verify_tol_m``) from one node's point to another's, at the chosen mu.
* Its *weight* is what the route minimises: ``energy`` the row's winch energy
  ``winch_energy_J`` [J] (>= 0: motor plus brake), ``time`` its ``tf_s`` [s], ``jumps`` 1; plus the
  landing cost of the patch it lands on (``[graph] cost``, the same units).
* A forbidden patch (``inf`` cost, or inside a ``[graph] forbidden`` rectangle or polygon) is never a
  landing, and no start.
* Without ``max_jumps`` the route is Dijkstra's shortest path; with ``max_jumps`` = K the best
  route of at most K jumps, by the layered recursion ``best_k(v) = min(best_{k-1}(v),
  min_u best_{k-1}(u) + w(u, v))`` (Bellman-Ford cut at K layers): exact in both cases over the
  stored edges.  Ties are broken by fewer jumps, then by node order, so the answer is
  deterministic.
* The route's totals are the sums of its jumps' stored values (``winch_energy_J``, ``tf_s``), so
  a route's energy is exactly the sum of its edges' stored energies.

* A route is as good as its edges' plans: they minimise the graph's ``objective`` (``[graph]
  objective``, stored in the graph's metadata; "cost" for a graph built before the key).  A route
  that minimises the energy (or the time) over edges planned for another objective is the best
  over those plans, not over every plan of each jump: :attr:`Route.note` says so in one line
  (:func:`objective_note`), and ``clio-reach route`` prints it on stderr (the route is still
  given, and the exit code is that of the route).

When no route reaches the goal (within K jumps): :attr:`Route.found` is False and
:attr:`Route.closest` names the reachable patch nearest the goal (in (Y, Z)) and its distance [m].
"""

from __future__ import annotations

import copy
import heapq
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..keys import key_round

MINIMIZE = ("energy", "jumps", "time")
MAX_JUMPS = 1000
WEIGHT_COLUMN = {"energy": "winch_energy_J", "time": "tf_s", "jumps": None}
# the columns of a jump in a route (its full plan, as the store holds it)
JUMP_COLUMNS = ("status", "reason", "plan_source", "tf_s", "fun_N", "fut_N", "fub_N", "push_frame", "kf_J",
                "winch_energy_J", "winch_motor_J", "winch_brake_J", "winch_effort", "winch_energy_ropes_J",
                "final_error_m", "miss_distance_m", "min_clearance_m", "fr_N", "fr_ropes_N", "t_controls_s",
                "impulse_model", "tth_s", "mass_kg", "p0_m", "normal", "tangent", "patch_m", "land_x_m",
                "land_y_m", "land_z_m", "p0_x_m", "p0_y_m", "p0_z_m", "iterations", "attempts", "warm_start",
                "solve_time_s", "config_hash")


@dataclass
class Route:
    """A route from node ``start`` to node ``goal`` ((Y, Z) [m] each): its ``jumps`` (one dict per
    jump: the stored row's plan, ``from_m`` / ``to_m`` the nodes' (Y, Z)), the objective, the
    mu, the jump cap (None: none) and whether a route was found; ``closest``: (the reachable
    node nearest the goal (Y, Z) [m], its distance [m]) when not."""

    start: tuple
    goal: tuple
    minimize: str
    mu: float
    max_jumps: int | None
    found: bool
    jumps: list = field(default_factory=list)
    closest: tuple | None = None
    objective: float = math.nan
    edge_objective: str = "cost"   # what the edges' plans minimise (the graph's objective)
    note: str = ""                 # one line when the edges were not planned for ``minimize``

    @property
    def winch_energy_J(self) -> float:
        return float(sum(j["winch_energy_J"] for j in self.jumps))

    @property
    def tf_s(self) -> float:
        return float(sum(j["tf_s"] for j in self.jumps))

    @property
    def landing_cost(self) -> float:
        return float(sum(j["landing_cost"] for j in self.jumps))

    def totals(self) -> dict:
        return {"jumps": len(self.jumps), "winch_energy_J": self.winch_energy_J, "tf_s": self.tf_s,
                "landing_cost": self.landing_cost, "objective": self.objective}

    def as_dict(self) -> dict:
        d = {"from_m": list(self.start), "to_m": list(self.goal), "minimize": self.minimize, "mu": self.mu,
             "max_jumps": self.max_jumps, "found": self.found, "jumps": self.jumps, "totals": self.totals(),
             "edge_objective": self.edge_objective, "note": self.note}
        d.update({k: v for k, v in self.totals().items() if k != "jumps"}, n_jumps=len(self.jumps))
        if self.closest is not None:
            d["closest_m"], d["closest_distance_m"] = list(self.closest[0]), self.closest[1]
        return d


def check_minimize(value: str, fieldname: str = "--minimize") -> str:
    if value not in MINIMIZE:
        raise InputError(fieldname, value, ", ".join(MINIMIZE))
    return value


EDGE_OBJECTIVE_OF = {"energy": "energy", "time": "time"}  # the edges' objective a route's minimize asks for


def objective_note(edge_objective: str, minimize: str) -> str:
    """"" when the edges' plans minimise what the route does (or the route counts jumps); else
    one line saying that they do not."""
    want = EDGE_OBJECTIVE_OF.get(minimize)
    if want is None or edge_objective == want:
        return ""
    what = {"energy": "winch energy", "time": "flight time"}[minimize]
    return (f"the graph's edges minimise the {edge_objective!r} objective, not the {what}: this is the least-"
            f"{minimize} route over those plans, not over every plan of each jump (build the graph with "
            f"[graph] objective = \"{want}\" for that)")


def _graph_mu(meta_mus, mu, fieldname="--mu") -> float:
    mus = sorted(meta_mus)
    if not mus:
        raise InputError("DIR", "(no edges)", "a graph with planned edges (run clio-reach graph first)")
    if mu is None:
        if len(mus) > 1:
            raise InputError(fieldname, "(not given)", "one of the graph's mu: " + ", ".join(f"{m:g}" for m in mus))
        return mus[0]
    for m in mus:
        if abs(m - float(mu)) <= 1e-6:
            return m
    raise InputError(fieldname, mu, "one of the graph's mu: " + ", ".join(f"{m:g}" for m in mus))


def graph_edges(path, mu=None):
    """(meta, mu, edges DataFrame) of the graph in ``path``: its verified edges at ``mu`` (default:
    its only mu), each with the lift-off node ``i`` and the landing node ``j`` (flat indices, Z
    outer, Y inner).  Kept for the next call while no file of the folder changes (its names,
    sizes and modification times, :func:`_folder_stamp`): a notebook's or a test's many routes
    over one graph read its node datasets once (25 ms a read for a 9-node graph), and a graph
    that was built further or edited is read again."""
    key = (str(Path(path).resolve()), mu, _folder_stamp(path))
    hit = _EDGES.get(key)
    if hit is None:
        hit = _read_edges(path, mu)
        _EDGES.clear()  # one graph at a time: a study of routes reads one folder over and over
        _EDGES[key] = hit
    meta, got_mu, df = hit
    return copy.deepcopy(meta), got_mu, df.copy()


_EDGES: dict = {}


def _folder_stamp(path) -> tuple:
    """(relative name, size [bytes], mtime [ns]) of every file under ``path``, sorted."""
    root = Path(path)
    out = []
    for dirpath, _, files in os.walk(root):
        for f in files:
            try:
                st = os.stat(os.path.join(dirpath, f))
            except OSError:
                continue
            out.append((os.path.relpath(os.path.join(dirpath, f), root), st.st_size, st.st_mtime_ns))
    return tuple(sorted(out))


def _read_edges(path, mu):
    from .graph import load_graph, read_graph_meta

    meta = read_graph_meta(path)
    allrows = load_graph(path, columns=["status"])
    mu = _graph_mu({key_round(m) for m in allrows["mu"]}, mu)
    df = load_graph(path, columns=list(JUMP_COLUMNS), mu=mu, status="reachable")
    ys, zs = meta["y_m"], meta["z_m"]
    df = df.assign(i=[_flat(ys, zs, y, z) for y, z in zip(df["p0_y_m"], df["p0_z_m"])],
                   j=[_flat(ys, zs, y, z) for y, z in zip(df["y_m"], df["z_m"])])
    df = df[(df["i"] >= 0) & (df["j"] >= 0) & (df["i"] != df["j"])].reset_index(drop=True)
    return meta, mu, df


def _flat(ys, zs, y, z) -> int:
    iy = next((k for k, v in enumerate(ys) if abs(v - y) <= 1e-6), None)
    iz = next((k for k, v in enumerate(zs) if abs(v - z) <= 1e-6), None)
    return -1 if iy is None or iz is None else iz * len(ys) + iy


def find_route(path, start, goal, minimize: str = "energy", max_jumps: int | None = None, mu=None,
               fields=("--from", "--to", "--minimize", "--max-jumps", "--mu")) -> Route:
    """The best route over the graph in ``path`` from node ``start`` to node ``goal`` ((Y, Z) [m])
    (see the module docstring); InputError (naming ``fields``) for a start or goal off the
    lattice or forbidden, an unknown objective, a bad jump cap or mu."""
    minimize = check_minimize(minimize, fields[2])
    if max_jumps is not None and (isinstance(max_jumps, bool) or not isinstance(max_jumps, (int, np.integer))
                                  or not 1 <= max_jumps <= MAX_JUMPS):
        raise InputError(fields[3], max_jumps, f"an integer from 1 to {MAX_JUMPS}")
    meta, mu, df = graph_edges(path, mu)
    ys, zs = meta["y_m"], meta["z_m"]
    nodes = {n["iz"] * len(ys) + n["iy"]: n for n in meta["nodes"]}
    s, g = (_node(ys, zs, nodes, p, f) for p, f in ((start, fields[0]), (goal, fields[1])))
    cost = {k: (math.inf if n["forbidden"] else float(n["cost"] or 0.0)) for k, n in nodes.items()}
    col = WEIGHT_COLUMN[minimize]
    adj: dict = {}
    for r in df.itertuples(index=False):
        if not math.isfinite(cost[r.j]):
            continue  # a forbidden patch is never a landing
        w = 1.0 if col is None else float(getattr(r, col))
        if not (math.isfinite(w) and w >= 0):
            continue
        adj.setdefault(r.i, []).append((w + cost[r.j], r.j, r))
    dist, prev = (_dijkstra(adj, s) if max_jumps is None else _layered(adj, s, max_jumps))
    edge_objective = str(meta.get("objective") or "cost")
    route = Route(start=(ys[s % len(ys)], zs[s // len(ys)]), goal=(ys[g % len(ys)], zs[g // len(ys)]),
                  minimize=minimize, mu=mu, max_jumps=max_jumps, found=g in dist and g != s or s == g,
                  edge_objective=edge_objective, note=objective_note(edge_objective, minimize))
    if not route.found:
        reach = [k for k in dist if k != s] or [s]
        gy, gz = route.goal
        best = min(reach, key=lambda k: (math.hypot(ys[k % len(ys)] - gy, zs[k // len(ys)] - gz), k))
        bp = (ys[best % len(ys)], zs[best // len(ys)])
        route.closest = (bp, float(math.hypot(bp[0] - gy, bp[1] - gz)))
        return route
    route.objective = float(dist[g][0]) if s != g else 0.0
    route.jumps = [_jump(r, ys, zs, cost) for r in _path(prev, s, g)]
    return route


def _node(ys, zs, nodes, p, fieldname) -> int:
    from ..config.graph import NODE_TOL_M

    if not isinstance(p, (list, tuple)) or len(p) != 2 or not all(
            isinstance(v, (int, float)) and math.isfinite(v) for v in p):
        raise InputError(fieldname, p, "Y Z [m], two finite numbers")
    iy = next((k for k, v in enumerate(ys) if abs(v - p[0]) <= NODE_TOL_M), None)
    iz = next((k for k, v in enumerate(zs) if abs(v - p[1]) <= NODE_TOL_M), None)
    if iy is None or iz is None:
        raise InputError(fieldname, [float(v) for v in p], f"a node of the graph's lattice: Y in "
                         f"{_values(ys)}, Z in {_values(zs)} [m]")
    k = iz * len(ys) + iy
    if nodes[k].get("excluded"):
        raise InputError(fieldname, [float(v) for v in p], f"a patch to stand on (this one: {nodes[k]['excluded']})")
    if nodes[k]["forbidden"]:
        raise InputError(fieldname, [float(v) for v in p], "a patch that is not forbidden (its landing cost is "
                         "inf, or it lies in a [graph] forbidden rectangle or polygon)")
    return k


def _values(vs) -> str:
    return "{" + ", ".join(f"{v:g}" for v in vs) + "}" if len(vs) <= 8 else f"{min(vs):g} .. {max(vs):g}"


def _dijkstra(adj: dict, s: int):
    """{node: (cost, jumps)} and {node: (previous node, the edge's row)} from ``s``."""
    dist = {s: (0.0, 0)}
    prev: dict = {}
    heap = [(0.0, 0, s)]
    while heap:
        d, n, u = heapq.heappop(heap)
        if (d, n) > dist[u]:
            continue
        for w, v, row in adj.get(u, ()):
            cand = (d + w, n + 1)
            if v not in dist or cand < dist[v]:
                dist[v] = cand
                prev[v] = (u, row)
                heapq.heappush(heap, (cand[0], cand[1], v))
    return dist, prev


def _layered(adj: dict, s: int, k_max: int):
    """The best routes of at most ``k_max`` jumps: (dist, prev) as :func:`_dijkstra`'s, with
    ``prev`` = {"layers": [(best, parent) per layer]}: layer k's ``best[v]`` = (cost, jumps) of
    the best route of at most k jumps, ``parent[v]`` = (u, edge row) when its last jump is new in
    layer k, None when it is layer k-1's."""
    layers = [({s: (0.0, 0)}, {s: None})]
    for _ in range(k_max):
        last, _ = layers[-1]
        best, parent = dict(last), {v: None for v in last}
        for u, (d, n) in sorted(last.items()):
            for w, v, row in adj.get(u, ()):
                cand = (d + w, n + 1)
                if v not in best or cand < best[v]:
                    best[v], parent[v] = cand, (u, row)
        layers.append((best, parent))
        if best == last:
            break
    return layers[-1][0], {"layers": layers}


def _path(prev, s, g) -> list:
    """The edge rows of the route from ``s`` to ``g``, in order."""
    rows, v = [], g
    if "layers" in prev:
        layers = prev["layers"]
        k = len(layers) - 1
        while k > 0:
            step = layers[k][1][v]
            if step is not None:
                v, row = step
                rows.append(row)
            k -= 1
        return rows[::-1]
    while v != s:
        u, row = prev[v]
        rows.append(row)
        v = u
    return rows[::-1]


def _jump(row, ys, zs, cost) -> dict:
    d = {}
    for k in JUMP_COLUMNS:
        v = getattr(row, k)
        if isinstance(v, np.ndarray):
            v = [x.tolist() if isinstance(x, np.ndarray) else x for x in v] if v.dtype == object else v.tolist()
        elif isinstance(v, (np.floating, float)):
            v = None if not math.isfinite(float(v)) else float(v)
        elif isinstance(v, (np.integer,)):
            v = int(v)
        elif v is not None and not isinstance(v, (str, int, bool, list)):
            v = None if _isna(v) else v
        d[k] = v
    d["mu"] = float(row.mu)
    d["from_m"] = [ys[row.i % len(ys)], zs[row.i // len(ys)]]
    d["to_m"] = [ys[row.j % len(ys)], zs[row.j // len(ys)]]
    d["target_m"] = [float(row.x_m), float(row.y_m), float(row.z_m)]
    d["landing_cost"] = float(cost[row.j])
    return d


def _isna(v) -> bool:
    try:
        import pandas as pd

        return bool(pd.isna(v))
    except (TypeError, ValueError):
        return False


# --- k-jump maps ------------------------------------------------------------------------------------


@dataclass
class JumpMap:
    """From the patch ``start`` ((Y, Z) [m]) at ``mu``: per node of the lattice (a DataFrame
    ``nodes``: ``x_m`` (the node's point's X [m], NaN without a surface), ``y_m``, ``z_m``, ``fewest_jumps`` (NaN: never reached), ``least_energy_J`` (the
    least-energy route's winch energy, any number of jumps; its landing costs not counted),
    ``forbidden``, ``excluded``), and the patch's cell area [m²] (the lattice's steps)."""

    start: tuple
    mu: float
    nodes: object
    cell_area_m2: float

    def reach_by_jumps(self, k_max: int | None = None):
        """Per k = 1 ... k_max (default: the most jumps any patch needs): the patches reached in at
        most k jumps (the start not counted) and their wall area [m²] (patches x cell area)."""
        import pandas as pd

        fj = self.nodes["fewest_jumps"].to_numpy(float)
        top = int(np.nanmax(fj)) if np.isfinite(fj).any() else 0
        k_max = max(top, 1) if k_max is None else k_max
        rows = [{"jumps": k, "patches": int(np.sum((fj >= 1) & (fj <= k))),
                 "area_m2": float(np.sum((fj >= 1) & (fj <= k))) * self.cell_area_m2} for k in range(1, k_max + 1)]
        return pd.DataFrame(rows)


def jump_map(path, start, mu=None, fieldname: str = "--from") -> JumpMap:
    """The k-jump map of the graph in ``path`` from ``start`` = (Y, Z) [m]: the fewest jumps
    (breadth-first over the verified edges, never landing on a forbidden patch) and the least
    winch energy (Dijkstra) to every patch."""
    import pandas as pd

    meta, mu, df = graph_edges(path, mu)
    ys, zs = meta["y_m"], meta["z_m"]
    nodes = {n["iz"] * len(ys) + n["iy"]: n for n in meta["nodes"]}
    s = _node(ys, zs, nodes, start, fieldname)
    adj_j: dict = {}
    adj_e: dict = {}
    for r in df.itertuples(index=False):
        if nodes[r.j]["forbidden"]:
            continue
        adj_j.setdefault(r.i, []).append((1.0, r.j, None))
        e = float(r.winch_energy_J)
        if math.isfinite(e) and e >= 0:
            adj_e.setdefault(r.i, []).append((e, r.j, None))
    fewest, _ = _dijkstra(adj_j, s)
    least, _ = _dijkstra(adj_e, s)
    rows = [{"x_m": float(n["p0_m"][0]), "y_m": n["y_m"], "z_m": n["z_m"], "fewest_jumps": float(fewest[k][1]) if k in fewest else math.nan,
             "least_energy_J": float(least[k][0]) if k in least else math.nan,
             "forbidden": bool(n["forbidden"]), "excluded": n.get("excluded") or ""}
            for k, n in sorted(nodes.items())]
    dy = float(np.min(np.diff(sorted(ys)))) if len(ys) > 1 else 1.0
    dz = float(np.min(np.diff(sorted(zs)))) if len(zs) > 1 else 1.0
    return JumpMap(start=(ys[s % len(ys)], zs[s // len(ys)]), mu=mu, nodes=pd.DataFrame(rows), cell_area_m2=dy * dz)


def reach_table(path, start, k_max: int, mu=None, label: str = "", fieldname: str = "--from"):
    """The wall area reached from ``start`` = (Y, Z) [m] in at most k = 1 ... ``k_max`` jumps over
    the graph in ``path`` (:meth:`JumpMap.reach_by_jumps`), one row per k: ``graph`` (its name),
    ``label``, ``from_y_m``, ``from_z_m``, ``mu``, ``jumps``, ``patches``, ``area_m2`` [m²], the
    allowed area ``allowed_m2`` [m²] (the patches neither forbidden nor excluded, the start not
    counted, x the cell area) and ``share`` (area / allowed) [-]."""
    from .graph import read_graph_meta

    m = jump_map(path, start, mu, fieldname)
    t = m.reach_by_jumps(k_max)
    n = m.nodes
    allowed = int(((~n["forbidden"]) & (n["excluded"] == "")).sum()) - 1
    allowed_m2 = allowed * m.cell_area_m2
    t.insert(0, "mu", m.mu)
    t.insert(0, "from_z_m", m.start[1])
    t.insert(0, "from_y_m", m.start[0])
    t.insert(0, "label", label or str(read_graph_meta(path).get("name", "")))
    t.insert(0, "graph", str(read_graph_meta(path).get("name", "")))
    t["allowed_m2"] = allowed_m2
    t["share"] = t["area_m2"] / allowed_m2 if allowed_m2 > 0 else math.nan
    return t
