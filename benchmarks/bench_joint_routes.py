"""The jump graph's routes against a joint multi-jump optimisation (issue 35's check).

For (start, goal) pairs of a stored jump graph (``clio-reach graph``, best built with
``[graph] objective = "energy"``), the route of at most K jumps of least winch energy over the
graph (``clio_reach.route``) beside the same K-jump route solved as ONE NLP, its K - 1
intermediate landing points free on the lattice's surface (a plane or a height map), outside the
graph's forbidden regions and the cells of its forbidden and excluded nodes, their lift-off frames
and path thresholds functions of the point (obstacles included)
(:func:`clio_reach.sweeps.joint_route.joint_route`), from several starts (the graph's route
itself, the start-goal segment and the segment bent 1 m either way, with cold jumps).  Every jump
of a joint solution is replayed and verified on its own, every landing checked with the graph's
own forbidden test.  ``--landing patch`` (the default, the issue's "inside allowed patches"): each
intermediate landing within one allowed node's landing patch (the square of ``[graph] patch_m``
round it); ``--landing surface``: anywhere on the surface (the lattice's resolution then counts
against the graph).

    .venv/bin/python benchmarks/bench_joint_routes.py results/routes-two-ropes-energy \\
        --pairs 10 --jumps 2 3 [--starts graph line left right] [--max-iter 1500] \\
        [--landing patch|surface] [--md out.md]

Reports per pair and K: the graph's energy (NaN: no route within K jumps), the best verified
joint energy and its start, the ratio, and where one finds a route the other does not.  The
issue's goals: the graph within 5 % of the best joint solution where that converges (a joint
energy below the graph's by more than max(5 %, 0.5 J) counts as the graph missing it), and a
graph route wherever the joint NLP finds one.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ABS_TOL_J = 0.5    # energies closer than this [J] are equal (the energy objective smooths |P| by 1 W)
REL_TOL = 0.05     # the 5 %


def pairs_of(path, n: int) -> list:
    """``n`` (start, goal) pairs of allowed nodes, the farthest apart first (ties in lattice order),
    each start once until every node has been one."""
    from clio_reach.sweeps.graph import read_graph_meta

    meta = read_graph_meta(path)
    ok = [(nd["y_m"], nd["z_m"]) for nd in meta["nodes"] if not nd["forbidden"] and not nd.get("excluded")]
    pairs = [(a, b) for a in ok for b in ok if a != b]
    pairs.sort(key=lambda p: (-math.hypot(p[0][0] - p[1][0], p[0][1] - p[1][1]), p))
    out, used = [], set()
    for a, b in pairs:   # spread: no start twice
        if a in used:
            continue
        out.append((a, b))
        used.add(a)
        if len(out) == n:
            return out
    rest = [p for p in pairs if p not in out]   # a small lattice: starts again
    return out + rest[:n - len(out)]


def compare(path, pairs, jumps, starts, max_iter, landing="patch") -> list:
    import clio_reach
    from clio_reach.sweeps.joint_route import joint_route

    rows = []
    for a, b in pairs:
        for K in jumps:
            r = clio_reach.route(path, a, b, max_jumps=K)
            g = r.winch_energy_J if r.found else math.nan
            t0 = time.perf_counter()
            c0 = time.process_time()
            res = joint_route(path, a, b, K, starts=starts, max_iter=max_iter, landing=landing)
            best = min((j for j in res if j.verified and j.start != "pinned"),   # pinned: a diagnostic
                       key=lambda j: j.winch_energy_J, default=None)
            jb = best.winch_energy_J if best else math.nan
            rows.append({"from": a, "to": b, "K": K, "graph_J": g, "graph_jumps": len(r.jumps) if r.found else 0,
                         "joint_J": jb, "joint_start": best.start if best else "-",
                         "joint_tried": ", ".join(f"{j.start}: {_outcome(j)}" for j in res),
                         "joint_landings": " ".join(f"({y:.2f}, {z:.2f})" for y, z in best.points_m[1:-1]) if best else "-",
                         "graph_landings": " ".join(f"({j['to_m'][0]:g}, {j['to_m'][1]:g})" for j in r.jumps[:-1])
                         if r.found else "-",
                         "joint_s": time.perf_counter() - t0, "joint_cpu_s": time.process_time() - c0})
    return rows


def _outcome(j) -> str:
    """A joint solve in a few words: ok and its energy, or what failed."""
    if j.verified:
        again = f" (jump {', '.join(str(k + 1) for k in j.replanned)} re-planned alone)" if j.replanned else ""
        return f"ok {j.winch_energy_J:.1f} J{again}"
    if not j.success:
        return j.solver_status
    if any(j.forbidden):
        return "lands forbidden"
    return "/".join(s for s in j.statuses if s != "verified") or "not verified"


def verdict(row) -> str:
    g, j = row["graph_J"], row["joint_J"]
    if math.isnan(g) and math.isnan(j):
        return "neither"
    if math.isnan(g):
        return "JOINT ONLY"
    if math.isnan(j):
        return "graph only"
    if g <= j * (1 + REL_TOL) or g - j <= ABS_TOL_J:
        return "graph better" if g < j - ABS_TOL_J else "within 5 %"
    return "JOINT BETTER"


def markdown(rows) -> str:
    lines = ["| from (Y, Z) | to (Y, Z) | K | graph [J] (jumps; via) | joint [J] (start; via) | verdict | joint tried | "
             "joint wall / CPU [s] |", "|---|---|---:|---:|---:|---|---|---:|"]
    for r in rows:
        lines.append(f"| {r['from']} | {r['to']} | {r['K']} | {r['graph_J']:.2f} ({r['graph_jumps']}; {r['graph_landings']}) | "
                     f"{r['joint_J']:.2f} ({r['joint_start']}; {r['joint_landings']}) | {verdict(r)} | "
                     f"{r['joint_tried']} | {r['joint_s']:.1f} / {r['joint_cpu_s']:.1f} |")
    counts = {}
    for r in rows:
        counts[verdict(r)] = counts.get(verdict(r), 0) + 1
    lines.append("")
    lines.append("verdicts: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("graph", type=Path)
    ap.add_argument("--pairs", type=int, default=10)
    ap.add_argument("--jumps", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--starts", nargs="+", default=None,
                    help="the joint NLP's starts (default: graph line left right; 'pinned' adds the graph's "
                         "route re-optimised with its landing points fixed, shown beside, not a joint route)")
    ap.add_argument("--max-iter", type=int, default=None, help="IPOPT's iteration cap per joint solve")
    ap.add_argument("--landing", choices=("patch", "surface"), default="patch",
                    help="the joint NLP's intermediate landings: within an allowed node's patch (the issue's "
                         "'inside allowed patches', the default) or anywhere on the surface")
    ap.add_argument("--md", type=Path, default=None, help="also write the table here")
    args = ap.parse_args(argv)
    from clio_reach.sweeps.joint_route import JOINT_MAX_ITER, STARTS

    t0 = time.process_time()
    w0 = time.perf_counter()
    rows = compare(args.graph, pairs_of(args.graph, args.pairs), args.jumps, tuple(args.starts or STARTS),
                   args.max_iter or JOINT_MAX_ITER, args.landing)
    text = markdown(rows) + f"\n{time.perf_counter() - w0:.1f} s wall, {time.process_time() - t0:.1f} s CPU\n"
    print(text)
    if args.md:
        args.md.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
