"""The jump graph (issue 35): ``[graph]`` parsed and checked, ``clio-reach graph`` on a tiny
lattice (edges from every lift-off node, the Parquet store readable by pandas, resumable),
``clio-reach route`` (Dijkstra over the stored verified edges: energy the sum of the stored
edges', forbidden patches never landings, --max-jumps, exit codes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clio_reach.config import parse_config
from clio_reach.errors import InputError

BASE = {"name": "g", "jump": {"p0_m": [0.24, 0.0, -8.0]}}


def _graph(**kw):
    return parse_config({**BASE, "graph": {"y_m": [0.0, 1.0, 2.0], "z_m": [-9.0, -8.0], **kw}}, "g").graph


def test_a_graph_section_gives_its_lattice_costs_and_forbidden_nodes():
    g = _graph(cost=[[0.0, 1.0, math.inf], [0.0, 0.0, 2.5]], forbidden=[{"y_m": [0.0, 0.5], "z_m": [-8.0, -8.0]}])
    assert g.y_m == (0.0, 1.0, 2.0) and g.z_m == (-9.0, -8.0) and g.lattice.standoff_m == 0.24
    c = g.costs()
    assert c.shape == (2, 3) and c[0, 1] == 1.0 and c[1, 2] == 2.5
    assert math.isinf(c[0, 2]) and math.isinf(c[1, 0]) and np.isfinite(c).sum() == 4
    assert g.node_of(1.0, -9.0) == (1, 0)
    with pytest.raises(InputError, match="--to"):
        g.node_of(0.5, -9.0, "--to")
    assert parse_config(BASE, "g").graph is None


def test_a_cost_file_npz_or_csv_is_read_over_the_lattice(tmp_path):
    np.savez(tmp_path / "c.npz", cost=np.array([[0.0, 1.0, np.inf], [3.0, 0.0, 0.0]]))
    (tmp_path / "c.csv").write_text("0,1,inf\n3,0,0\n")
    for name in ("c.npz", "c.csv"):
        g = parse_config({**BASE, "graph": {"y_m": [0.0, 1.0, 2.0], "z_m": [-9.0, -8.0], "cost": name}}, "g",
                         base=tmp_path).graph
        assert g.costs()[1, 0] == 3.0 and math.isinf(g.costs()[0, 2]), name


@pytest.mark.parametrize("table, field", [
    ({"cost": [[0.0, 1.0]]}, "graph.cost"),                                 # another shape
    ({"cost": [[0.0, math.nan, 0.0], [0.0, 0.0, 0.0]]}, r"graph.cost\[0\]\[1\]"),
    ({"cost": [[0.0, -1.0, 0.0], [0.0, 0.0, 0.0]]}, r"graph.cost\[0\]\[1\]"),
    ({"cost": [["a", 0.0, 0.0], [0.0, 0.0, 0.0]]}, r"graph.cost\[0\]\[0\]"),
    ({"cost": "no-such-file.npz"}, "graph.cost"),
    ({"forbidden": [{"y_m": [1.0, 0.0], "z_m": [-9.0, -8.0]}]}, r"graph.forbidden\[0\].y_m"),
    ({"forbidden": [{"y_m": [0.0, 1.0]}]}, r"graph.forbidden\[0\].z_m"),
    ({"standoff_m": -0.1}, "graph.standoff_m"),
    ({"y_m": [0.0, 0.0]}, "graph.y_m"),
    ({"nodes": 3}, "graph.nodes"),
])
def test_bad_graph_input_names_its_field(table, field):
    with pytest.raises(InputError, match=field):
        _graph(**table)


def test_a_cost_file_of_another_shape_is_refused(tmp_path):
    (tmp_path / "c.csv").write_text("0,1\n3,0\n")
    with pytest.raises(InputError, match="graph.cost.*2 x 3"):
        parse_config({**BASE, "graph": {"y_m": [0.0, 1.0, 2.0], "z_m": [-9.0, -8.0], "cost": "c.csv"}}, "g",
                     base=tmp_path)


# --------------------------------------------------------------------------- a graph on a 3 x 3 lattice

TINY = """
name = "tiny-graph"
[ocp]
n_intervals = 20
[checks]
landing_tol_m = 0.2
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
target_time_limit_s = 120.0
[graph]
y_m = [0.0, 1.0, 2.0]
z_m = [-10.0, -9.0, -8.0]
"""


@pytest.fixture(scope="module")
def tiny_graph(tmp_path_factory):
    from clio_reach.config import load_config
    from clio_reach.sweeps.graph import build_graph

    d = tmp_path_factory.mktemp("graph")
    (d / "tiny.toml").write_text(TINY)
    cfg = load_config(d / "tiny.toml")
    rep = build_graph(cfg, d / "g", jobs=1)
    return cfg, d / "g", rep


def _edges(out):
    import pandas as pd

    df = pd.read_parquet(out)
    return df[df["status"] == "reachable"]


def _energy_of(df, a, b) -> float:
    sel = df[(np.isclose(df["p0_y_m"], a[0])) & (np.isclose(df["p0_z_m"], a[1]))
             & (np.isclose(df["y_m"], b[0])) & (np.isclose(df["z_m"], b[1]))]
    assert len(sel) == 1, (a, b, len(sel))
    return float(sel["winch_energy_J"].iloc[0])


def test_the_graph_stores_one_row_per_edge_tried_with_its_lift_off_point(tiny_graph):
    import pandas as pd

    from clio_reach import load_results

    cfg, out, rep = tiny_graph
    df = pd.read_parquet(out)
    assert {"p0_x_m", "p0_y_m", "p0_z_m", "x_m", "y_m", "z_m", "status", "winch_energy_J"} <= set(df.columns)
    nodes = {(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m}
    assert {(r.p0_y_m, r.p0_z_m) for r in df.itertuples()} == nodes     # every node lifts off
    assert np.allclose(df["p0_x_m"], 0.24) and np.allclose(df["x_m"], 0.24)  # on the wall, standing off it
    for r in df.itertuples():   # the lift-off point of each row is its p0_m
        assert np.allclose(r.p0_m, [r.p0_x_m, r.p0_y_m, r.p0_z_m])
    assert rep.nodes == 9 and rep.lift_offs == 9 and rep.pairs == 72
    assert rep.planned == int((df["status"] != "excluded").sum()) <= rep.pairs
    assert (df["status"] == "reachable").sum() == rep.edges > 0
    assert len(load_results(out)) == len(df)       # the store's reader reads the graph folder too


def test_a_second_build_plans_nothing(tiny_graph):
    from clio_reach.sweeps.graph import build_graph

    cfg, out, _ = tiny_graph
    rep = build_graph(cfg, out, jobs=1)
    assert rep.planned == 0 and rep.solves == 0


class _LastDonePool:
    """A pool of three slots in this process whose tasks end in the reverse order of their
    submission (each runs when submitted; ``wait`` hands back only the newest one done): the
    order a busy machine's workers could end them in."""

    breaks_all = False
    depth = 1

    def slots(self) -> int:
        return 3

    def submit(self, *args):
        import concurrent.futures as cf

        from clio_reach.sweeps.workers import run_task

        f = cf.Future()
        f.set_result(run_task(*args))
        f.order = next(self._count)
        return f

    def __init__(self):
        import itertools

        self._count = itertools.count()

    @staticmethod
    def wait(futures, timeout):
        done = [f for f in futures if f.done()]
        return {max(done, key=lambda f: f.order)} if done else set()

    @staticmethod
    def is_crash(exc) -> bool:
        return False

    def stop(self, futures):
        pass


def test_the_graph_s_rows_do_not_depend_on_the_order_its_tasks_end_in(tiny_graph, tmp_path, monkeypatch):
    """A round's targets start from the plans of the rounds before it, fixed when the round is
    made, so the order in which its tasks end changes nothing (measured: growing without rounds,
    each verified target's neighbours queued at once, stored other rows in two runs of the
    143-node plane graph, 13 256 and 13 257 edges).  The tiny graph built on a pool whose tasks
    end last-first stores the rows of the one built on one worker."""
    import contextlib

    from clio_reach.sweeps import workers
    from clio_reach.sweeps.graph import build_graph

    @contextlib.contextmanager
    def pools(backend, scheduler, jobs):
        yield _LastDonePool(), []

    monkeypatch.setattr(workers, "node_pools", pools)
    cfg, out, _ = tiny_graph
    build_graph(cfg, tmp_path / "g", jobs=3)
    _same_rows(out, tmp_path / "g")


def _same_rows(a, b) -> None:
    """The graphs ``a`` and ``b`` store the same rows: verdicts and numbers, column by column."""
    import pandas as pd

    keys = ["p0_y_m", "p0_z_m", "y_m", "z_m"]
    cols = keys + ["status", "miss_distance_m", "winch_energy_J", "tf_s", "iterations", "attempts", "warm_start"]
    a, b = (pd.read_parquet(o)[cols].sort_values(keys).reset_index(drop=True) for o in (a, b))
    assert len(a) == len(b) > 0
    for c in cols:
        assert a[c].equals(b[c]), c


def test_the_nodes_built_at_once_store_the_rows_of_the_nodes_built_one_after_the_other(tiny_graph, tmp_path):
    """With two jobs the nodes whose seed nodes have ended are built at once, each on one worker
    of its own (:func:`clio_reach.sweeps.graph.run_nodes`), the first alone on both; the tiny
    graph so built stores the rows of the one built on one worker, column by column."""
    from clio_reach.sweeps.graph import build_graph

    cfg, out, rep1 = tiny_graph
    rep2 = build_graph(cfg, tmp_path / "g", jobs=2)
    _same_rows(out, tmp_path / "g")
    # the report lists the nodes in build order whichever ended first
    assert [(r.y_m, r.z_m) for r in rep2.per_node] == [(r.y_m, r.z_m) for r in rep1.per_node]


def test_a_later_pass_repeats_no_hole_filling_and_skips_a_node_with_nothing_to_plan(tiny_graph):
    """The passes after the first (``_Passes.later``) carry each node's tried (hole, neighbour)
    pairs: the same plans would fail the same way (measured on a 5 x 5 one-rope lattice: 52 of
    its 78 hole-filling tasks repeated a first pass's, none closed a hole).  On the built tiny
    graph, with what the run planned, every node has nothing left: ``_build_node`` returns None
    before it opens its store (no worker pool is given: it would fail), and the hole filling
    given the node's pairs finds no hole, where without them some node has holes to fill again."""
    from clio_reach.sweeps.dataset import load_warm_starts
    from clio_reach.sweeps.graph import (_build_node, _node_store, _prev_seeds, _probes_node, _seed_targets,
                                         build_order, graph_config, node_exclusions, node_points,
                                         plan_indices, probes, seed_nodes)
    from clio_reach.sweeps.grid_chains import grid_step
    from clio_reach.sweeps.runner import MuReport, _fill_holes

    class NoWorkers:   # a task submitted here is a hole filled again
        def __getattr__(self, name):
            raise AssertionError(f"a task was planned ({name})")

    cfg, out, rep = tiny_graph
    gcfg = graph_config(cfg)
    points, idx, lat = node_points(gcfg), plan_indices(gcfg)[0], gcfg.sweep.grid
    reps = {(r.y_m, r.z_m): r for r in rep.per_node}
    reached = frozenset().union(*(r.reached for r in rep.per_node))
    probe = probes(gcfg, node_exclusions(gcfg, points))   # one plane: only the first node built probes
    steps = (1.0, grid_step(np.array(lat.y_m)), grid_step(np.array(lat.z_m)))
    reached_of = {k: reps[(lat.y_m[k[0]], lat.z_m[k[1]])].reached for k in points}
    built, refilled, seeded = [], 0, 0
    for key in build_order(list(points)):
        prevs = seed_nodes(key, built, points)
        built.append(key)
        r = reps[(lat.y_m[key[0]], lat.z_m[key[1]])]
        # the later passes' check from the seed nodes' reachable targets alone covers the moved plans
        moved = set(_prev_seeds(gcfg, out, prevs, key, points, 0.7, idx))
        assert moved <= _seed_targets(points, key, prevs, reached_of) <= r.known
        seeded += bool(moved)
        assert r.known and _build_node(gcfg, out, key, points, 0.7, None, None, False, prevs, idx,
                                       reached if _probes_node(probe, prevs) else frozenset(), r.known, r.fill_tried,
                                       reached_of) is None
        ncfg, store = _node_store(gcfg, out, key, points)
        sols = load_warm_starts(store.root, 0.7, store.config_hash)
        with store.lock():
            assert _fill_holes(ncfg, store, 0.7, NoWorkers(), sols, steps, False, MuReport(mu=0.7),
                               tried=r.fill_tried) == (0, 0)
            try:
                _fill_holes(ncfg, store, 0.7, NoWorkers(), sols, steps, False, MuReport(mu=0.7))
            except AssertionError:
                refilled += 1
    assert refilled >= 1   # the pairs are what keeps those holes from being filled again
    assert seeded >= len(points) - 1   # every node but the first has moved plans


def test_the_probe_runs_where_an_obstacle_or_a_relief_can_split_a_region():
    """``probes``: the probe (every target another node reaches, planned once a region has
    closed) runs on the pillar graph (a second surface, its nodes excluded) and on the rock wall
    (a relief), not on one plane alone, where it only screened far targets (measured on a
    143-node plane wall: every verified edge lies in the region grown from its lift-off node);
    a plane with an excluded node probes."""
    from pathlib import Path

    from clio_reach.config import load_config
    from clio_reach.sweeps.graph import graph_config, node_exclusions, node_points, probes

    root = Path(__file__).resolve().parents[1] / "configs"
    got = {}
    for name in ("routes-paper.toml", "routes-rock-wall.toml", "routes-two-ropes.toml"):
        g = graph_config(load_config(root / name))
        got[name] = probes(g, node_exclusions(g, node_points(g)))
    assert got == {"routes-paper.toml": True, "routes-rock-wall.toml": True, "routes-two-ropes.toml": False}
    g = graph_config(load_config(root / "routes-two-ropes.toml"))
    assert probes(g, {(0, 0): "no surface"})


def _all_routes(df, ys, zs, forbidden=()):
    """{(a, b): least energy} by Floyd-Warshall over the stored verified edges (independent of
    clio_reach.sweeps.route)."""
    nodes = [(y, z) for z in zs for y in ys]
    best = {(a, b): (0.0 if a == b else math.inf) for a in nodes for b in nodes}
    for r in df.itertuples():
        b = (r.y_m, r.z_m)
        if b not in forbidden:
            best[((r.p0_y_m, r.p0_z_m), b)] = min(best[((r.p0_y_m, r.p0_z_m), b)], r.winch_energy_J)
    for k in nodes:
        for a in nodes:
            for b in nodes:
                if best[(a, k)] + best[(k, b)] < best[(a, b)]:
                    best[(a, b)] = best[(a, k)] + best[(k, b)]
    return best


def test_route_energy_is_the_sum_of_its_stored_edges_and_the_least(tiny_graph):
    import clio_reach

    cfg, out, _ = tiny_graph
    df = _edges(out)
    best = _all_routes(df, cfg.graph.y_m, cfg.graph.z_m)
    found = 0
    for (a, b), e in best.items():
        if a == b:
            continue
        r = clio_reach.route(out, a, b)
        assert r.found == math.isfinite(e), (a, b)
        if not r.found:
            assert r.closest is not None and r.closest[1] > 0
            continue
        found += 1
        assert r.jumps[0]["from_m"] == list(a) and r.jumps[-1]["to_m"] == list(b)
        for j1, j2 in zip(r.jumps, r.jumps[1:]):
            assert j1["to_m"] == j2["from_m"]
        stored = sum(_energy_of(df, j["from_m"], j["to_m"]) for j in r.jumps)
        assert r.winch_energy_J == pytest.approx(stored, rel=1e-12, abs=1e-12)
        assert r.winch_energy_J == pytest.approx(e, rel=1e-9, abs=1e-9)
        assert all(j["status"] == "reachable" for j in r.jumps)
    assert found > 0


def test_a_forbidden_patch_is_never_a_landing(tiny_graph, tmp_path):
    import json
    import shutil

    import clio_reach
    from clio_reach.sweeps.graph import GRAPH_FILE

    cfg, out, _ = tiny_graph
    df = _edges(out)
    # the intermediate landing most used by the least-energy routes: forbid it
    used = {}
    for a in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]:
        for b in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]:
            if a != b:
                r = clio_reach.route(out, a, b)
                for j in r.jumps[:-1]:
                    used[tuple(j["to_m"])] = used.get(tuple(j["to_m"]), 0) + 1
    assert used, "no route of two jumps or more in the tiny graph"
    banned = max(used, key=used.get)
    copy = tmp_path / "g"
    shutil.copytree(out, copy)
    meta = json.loads((copy / GRAPH_FILE).read_text())
    for n in meta["nodes"]:
        if (n["y_m"], n["z_m"]) == banned:
            n["forbidden"], n["cost"] = True, None
    (copy / GRAPH_FILE).write_text(json.dumps(meta))
    best = _all_routes(df, cfg.graph.y_m, cfg.graph.z_m, forbidden={banned})
    for a in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]:
        for b in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]:
            if a == b or banned in (a, b):
                continue
            r = clio_reach.route(copy, a, b)
            assert all(tuple(j["to_m"]) != banned for j in r.jumps)
            assert r.found == math.isfinite(best[(a, b)])
            if r.found:
                assert r.winch_energy_J == pytest.approx(best[(a, b)], rel=1e-9, abs=1e-9)
    with pytest.raises(InputError, match="start.*forbidden"):
        clio_reach.route(copy, banned, (0.0, -8.0))


def test_a_graph_edited_in_place_is_read_again_by_the_next_route(tiny_graph, tmp_path):
    """route() keeps a graph's edges while no file of its folder changes: a patch forbidden in
    the folder's own graph.json, after a route through it, is never the next route's landing."""
    import json
    import shutil

    import clio_reach
    from clio_reach.sweeps.graph import GRAPH_FILE

    cfg, out, _ = tiny_graph
    copy = tmp_path / "g"
    shutil.copytree(out, copy)
    nodes = [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]
    via = next(((a, b, r) for a in nodes for b in nodes if a != b
                for r in [clio_reach.route(copy, a, b)] if len(r.jumps) > 1), None)
    assert via, "no route of two jumps or more in the tiny graph"
    a, b, r = via
    banned = tuple(r.jumps[0]["to_m"])
    meta = json.loads((copy / GRAPH_FILE).read_text())
    for n in meta["nodes"]:
        if (n["y_m"], n["z_m"]) == banned:
            n["forbidden"], n["cost"] = True, None
    (copy / GRAPH_FILE).write_text(json.dumps(meta, indent=1))   # another size: another stamp
    again = clio_reach.route(copy, a, b)
    assert all(tuple(j["to_m"]) != banned for j in again.jumps)


def test_max_jumps_caps_the_route(tiny_graph):
    import clio_reach

    cfg, out, _ = tiny_graph
    df = _edges(out)
    pairs = [(a, b) for a in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]
             for b in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m] if a != b]
    checked = 0
    for a, b in pairs:
        free = clio_reach.route(out, a, b)
        if not free.found:
            continue
        one = clio_reach.route(out, a, b, max_jumps=1)
        direct = df[np.isclose(df["p0_y_m"], a[0]) & np.isclose(df["p0_z_m"], a[1])
                    & np.isclose(df["y_m"], b[0]) & np.isclose(df["z_m"], b[1])]
        assert one.found == (len(direct) == 1)
        if one.found:
            assert len(one.jumps) == 1 and one.winch_energy_J >= free.winch_energy_J - 1e-9
        capped = clio_reach.route(out, a, b, max_jumps=len(free.jumps))
        assert capped.found and capped.winch_energy_J == pytest.approx(free.winch_energy_J, rel=1e-12, abs=1e-12)
        if len(free.jumps) > 1:
            fewer = clio_reach.route(out, a, b, max_jumps=len(free.jumps) - 1)
            assert not fewer.found or (len(fewer.jumps) < len(free.jumps)
                                       and fewer.winch_energy_J >= free.winch_energy_J - 1e-9)
            checked += 1
        fewest = clio_reach.route(out, a, b, minimize="jumps")
        assert len(fewest.jumps) <= len(free.jumps)
    assert checked > 0


def test_route_exit_codes(tiny_graph, tmp_path):
    import json

    from click.testing import CliRunner

    from clio_reach.cli import main

    cfg, out, _ = tiny_graph
    run = CliRunner().invoke
    ok = None
    for a in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]:
        for b in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]:
            if a == b:
                continue
            res = run(main, ["route", str(out), "--from", *map(str, a), "--to", *map(str, b), "--json"])
            assert res.exit_code in (0, 1), res.output
            if res.exit_code == 0 and ok is None:
                ok = json.loads(res.stdout)
            if res.exit_code == 1:
                assert "closest patch reached" in res.stderr and "from the goal" in res.stderr
    assert ok is not None and ok["found"] and ok["jumps"] and "winch_energy_J" in ok["jumps"][0]
    assert ok["winch_energy_J"] == pytest.approx(sum(j["winch_energy_J"] for j in ok["jumps"]))
    bad = [(["--from", "0.5", "-9", "--to", "0", "-8"], "--from"),
           (["--from", "0", "-9", "--to", "0", "-8.5"], "--to"),
           (["--from", "0", "-9", "--to", "0", "-8", "--minimize", "fast"], "--minimize"),
           (["--from", "0", "-9", "--to", "0", "-8", "--max-jumps", "0"], "--max-jumps"),
           (["--from", "0", "-9", "--to", "0", "-8", "--mu", "0.3"], "--mu")]
    for args, field in bad:
        res = run(main, ["route", str(out), *args])
        assert res.exit_code == 2 and res.stderr.strip().startswith(f"clio-reach: error: {field}"), (args, res.stderr)
        assert len(res.stderr.strip().splitlines()) == 1
    res = run(main, ["route", str(tmp_path), "--from", "0", "-9", "--to", "0", "-8"])
    assert res.exit_code == 2 and "graph folder" in res.stderr
    (tmp_path / "nograph.toml").write_text("[jump]\np0_m = [0.24, 0.0, -8.0]\n")
    res = run(main, ["graph", "--config", str(tmp_path / "nograph.toml"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "[graph]" in res.stderr and not (tmp_path / "o").exists()


def test_nodes_behind_the_pillar_are_excluded_from_the_paper_routes_config():
    from pathlib import Path

    from clio_reach.config import load_config
    from clio_reach.sweeps.graph import graph_config, node_exclusions, node_points

    cfg = load_config(Path(__file__).resolve().parents[1] / "configs" / "routes-paper.toml")
    g = graph_config(cfg)
    ex = node_exclusions(g, node_points(g))
    lat = g.sweep.grid
    got = {(lat.y_m[iy], lat.z_m[iz]) for iy, iz in ex}
    assert got == {(y, z) for y in (1.0, 2.0) for z in (-9.0, -8.0, -7.0, -6.0)}
    assert all("pillar" in why for why in ex.values())
    assert g.sweep.mirror == "no" and g.sweep.grid.y_m == cfg.graph.y_m and g.graph is None


def test_the_k_jump_map_agrees_with_the_routes(tiny_graph):
    import clio_reach
    from clio_reach.sweeps.route import jump_map

    cfg, out, _ = tiny_graph
    for a in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]:
        m = jump_map(out, a)
        for r in m.nodes.itertuples():
            b = (r.y_m, r.z_m)
            if b == a:
                assert r.fewest_jumps == 0 and r.least_energy_J == 0
                continue
            fewest = clio_reach.route(out, a, b, minimize="jumps")
            assert fewest.found == np.isfinite(r.fewest_jumps)
            if fewest.found:
                assert len(fewest.jumps) == r.fewest_jumps
                least = clio_reach.route(out, a, b)
                assert least.winch_energy_J == pytest.approx(r.least_energy_J, rel=1e-9, abs=1e-9)
        table = m.reach_by_jumps(3)
        assert list(table["jumps"]) == [1, 2, 3] and table["area_m2"].is_monotonic_increasing
        assert table["patches"].iloc[-1] <= int(np.isfinite(m.nodes["fewest_jumps"]).sum()) - 1
        assert np.allclose(table["area_m2"], table["patches"] * 1.0)   # 1 m x 1 m patches


def test_route_reach_prints_the_area_per_jump_count(tiny_graph):
    import json

    from click.testing import CliRunner

    from clio_reach.cli import main

    cfg, out, _ = tiny_graph
    res = CliRunner().invoke(main, ["route", str(out), "--from", "2", "-8", "--reach", "--max-jumps", "2", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert [r["jumps"] for r in d["reach"]] == [1, 2] and len(d["nodes"]) == 9
    res = CliRunner().invoke(main, ["route", str(out), "--from", "2", "-8"])
    assert res.exit_code == 2 and "--to" in res.stderr


def test_plot_route_writes_a_figure(tiny_graph, tmp_path):
    from click.testing import CliRunner

    from clio_reach.cli import main

    cfg, out, _ = tiny_graph
    png = tmp_path / "route.png"
    res = CliRunner().invoke(main, ["plot", "route", str(out), "--from", "2", "-8", "--to", "0", "-10", "-o", str(png)])
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = CliRunner().invoke(main, ["plot", "route", str(out), "--from", "2", "-8", "-o", str(tmp_path / "r.txt")])
    assert res.exit_code == 2 and not (tmp_path / "r.txt").exists()


def test_a_route_replayed_end_to_end_is_certified(tiny_graph):
    import clio_reach
    from clio_reach.sweeps.route_replay import replay_route

    cfg, out, _ = tiny_graph
    best = None
    for a in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]:
        for b in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]:
            if a != b:
                r = clio_reach.route(out, a, b)
                if r.found and (best is None or len(r.jumps) > len(best.jumps)):
                    best = r
    assert best is not None and len(best.jumps) >= 2
    rep = replay_route(out, best)
    assert len(rep.jumps) == len(best.jumps)
    assert rep.jumps[0].p0_m == pytest.approx(best.jumps[0]["p0_m"])
    for j1, j2 in zip(rep.jumps, rep.jumps[1:]):
        assert j2.p0_m == j1.land_m          # each jump lifts off where the one before landed
    assert rep.certified == (all(j.status == "reachable" for j in rep.jumps) and rep.final_error_m <= 0.01)
    assert rep.certified, rep.as_dict()


def test_the_graph_metadata_marks_forbidden_and_costed_patches(tmp_path):
    import json

    from clio_reach.config import load_config
    from clio_reach.sweeps.graph import GRAPH_FILE, graph_config, node_points, read_graph_meta, write_graph_meta

    (tmp_path / "g.toml").write_text(TINY + "cost = [[0.0, 5.0, inf], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]\n"
                                     "forbidden = [{ y_m = [0.0, 0.0], z_m = [-8.0, -8.0] }]\n")
    cfg = load_config(tmp_path / "g.toml")
    g = graph_config(cfg)
    write_graph_meta(cfg, tmp_path / "out", node_points(g), {})
    nodes = {(n["y_m"], n["z_m"]): n for n in read_graph_meta(tmp_path / "out")["nodes"]}
    assert nodes[(2.0, -10.0)]["forbidden"] and nodes[(0.0, -8.0)]["forbidden"]
    assert nodes[(1.0, -10.0)]["cost"] == 5.0 and not nodes[(1.0, -10.0)]["forbidden"]
    assert sum(n["forbidden"] for n in nodes.values()) == 2
    assert json.loads((tmp_path / "out" / GRAPH_FILE).read_text())["config_toml"] == cfg.source_text
    with pytest.raises(InputError, match="graph folder"):
        read_graph_meta(tmp_path)


TWO_ROPES = """
name = "tiny-two-ropes-graph"
[robot]
mass_kg = 10.08
[[robot.anchors]]
position_m = [0.0, 0.0, 0.0]
fr_min_N = 10.0
fr_max_N = 90.0
[[robot.anchors]]
position_m = [0.0, 5.0, 0.0]
fr_min_N = 10.0
fr_max_N = 90.0
[robot.leg]
push = "3d"
pulse = "box"
fu_max_N = 600.0
tth_s = 0.05
[ocp]
n_intervals = 20
tf_max_s = 8.0
[checks]
landing_tol_m = 0.2
[jump]
p0_m = [0.24, 2.5, -6.0]
[sweep]
mu = [0.8]
target_time_limit_s = 120.0
[graph]
y_m = [2.0, 3.0]
z_m = [-7.0, -6.0]
"""


def tiny_two_ropes_graph(tmp_path):
    from clio_reach.config import load_config
    from clio_reach.sweeps.graph import build_graph

    (tmp_path / "two.toml").write_text(TWO_ROPES)
    cfg = load_config(tmp_path / "two.toml")
    return cfg, build_graph(cfg, tmp_path / "g", jobs=1)


def test_the_two_rope_robot_gets_its_graph_and_routes(tmp_path):
    import pandas as pd

    import clio_reach

    cfg, rep = tiny_two_ropes_graph(tmp_path)
    df = pd.read_parquet(tmp_path / "g")
    ok = df[df["status"] == "reachable"]
    assert rep.lift_offs == 4 and len(ok) >= 4
    for r in ok.itertuples():   # every edge: both ropes' winch energies, their sum the row's
        assert len(r.winch_energy_ropes_J) == 2
        assert sum(r.winch_energy_ropes_J) == pytest.approx(r.winch_energy_J, rel=1e-9, abs=1e-9)
    r0 = ok.iloc[0]
    route = clio_reach.route(tmp_path / "g", (r0.p0_y_m, r0.p0_z_m), (r0.y_m, r0.z_m))
    assert route.found and route.winch_energy_J <= r0.winch_energy_J + 1e-9
    assert route.winch_energy_J == pytest.approx(sum(j["winch_energy_J"] for j in route.jumps))


# --------------------------------------------------------------------------- the edges' objective


def _solve_json(tmp_path, objective):
    """The two-rope robot's example jump (configs/two-ropes.toml's authors_example) planned with
    ``weights.objective = objective`` (interpreted NLP, IPOPT: `solve`), as JSON."""
    import json
    from pathlib import Path

    from click.testing import CliRunner

    from clio_reach.cli import main

    text = (Path(__file__).resolve().parents[1] / "configs" / "two-ropes.toml").read_text()
    text = text.replace("[ocp]\n", f'[weights]\nobjective = "{objective}"\n\n[ocp]\ncompiled = false\n', 1)
    cfg = tmp_path / f"two-{objective}.toml"
    cfg.write_text(text)
    res = CliRunner().invoke(main, ["solve", "--config", str(cfg), "--experiment", "authors_example", "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_an_energy_objective_plan_uses_no_more_winch_energy_and_verifies(tmp_path):
    """The issue's example: the jump cost's plan of the two-rope example jump uses 209 J, the
    winch energy's 175 J; both verified by replay (measured 209.4 and 175.5 J)."""
    cost, energy, time_ = (_solve_json(tmp_path, o) for o in ("cost", "energy", "time"))
    for d in (cost, energy, time_):
        assert d["status"] == "verified" and d["final_error_m"] <= 0.01, d["status"]
    assert energy["winch_energy_J"] <= cost["winch_energy_J"]
    assert energy["winch_energy_J"] < 0.9 * cost["winch_energy_J"]       # 175 J against 209 J
    assert time_["tf_s"] <= min(cost["tf_s"], energy["tf_s"])
    assert sum(energy["winch_energy_ropes_J"]) == pytest.approx(energy["winch_energy_J"], rel=1e-9)


def test_an_energy_plan_of_a_slack_rope_jump_converges(tmp_path):
    """A single-rope jump straight up below the anchor (TINY, (0, -10) -> (0, -9) m), whose rope
    goes slack: with a smoothing of 0.1 W IPOPT hit its iteration cap; with 1 W the plan verifies
    and uses less winch energy than the cost's (measured 44.5 J against 49.4 J)."""
    import json

    from click.testing import CliRunner

    from clio_reach.cli import main

    out = {}
    for objective in ("cost", "energy"):
        cfg = tmp_path / f"{objective}.toml"
        cfg.write_text(TINY.replace("[ocp]\n", f'[weights]\nobjective = "{objective}"\n[ocp]\ncompiled = false\n'))
        res = CliRunner().invoke(main, ["solve", "--config", str(cfg), "--from", "0.24", "0", "-10",
                                        "--target", "0.24", "0", "-9", "--json"])
        assert res.exit_code == 0, res.output
        out[objective] = json.loads(res.stdout)
        assert out[objective]["status"] == "verified"
    assert out["energy"]["winch_energy_J"] <= out["cost"]["winch_energy_J"]


def test_the_graph_objective_is_every_edge_s_weights_objective():
    from clio_reach.sweeps.graph import graph_config

    text = TINY
    base = parse_config({**BASE, "graph": {"y_m": [0.0, 1.0], "z_m": [-9.0]}}, "g", TINY)
    for objective in ("cost", "energy", "time"):
        cfg = parse_config({**BASE, "graph": {"y_m": [0.0, 1.0], "z_m": [-9.0], "objective": objective}}, "g", text)
        assert cfg.graph.objective == objective
    from clio_reach.config import load_config_text

    cost = graph_config(load_config_text(TINY))
    energy = graph_config(load_config_text(TINY + 'objective = "energy"\n'))
    explicit = graph_config(load_config_text(TINY.replace("[ocp]", '[weights]\nobjective = "cost"\n[ocp]')))
    assert cost.weights.objective == "cost" and energy.weights.objective == "energy"
    assert energy.result_hash() != cost.result_hash()         # other plans, another dataset
    assert explicit.result_hash() == cost.result_hash()       # the default keeps every hash
    assert base.graph.objective is None


@pytest.mark.parametrize("data, field", [
    ({"graph": {"y_m": [0.0, 1.0], "z_m": [-9.0], "objective": "effort"}}, "graph.objective"),
    ({"graph": {"y_m": [0.0, 1.0], "z_m": [-9.0], "objective": "time"}, "weights": {"objective": "energy"}},
     "graph.objective"),
    ({"weights": {"objective": "fast"}}, "weights.objective"),
])
def test_a_bad_objective_names_its_field(data, field):
    with pytest.raises(InputError, match=field):
        parse_config({**BASE, **data}, "g")


def test_a_least_energy_route_over_cost_plans_says_so_in_one_line(tiny_graph):
    from click.testing import CliRunner

    import clio_reach
    from clio_reach.cli import main

    cfg, out, _ = tiny_graph
    pairs = [(a, b) for a in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]
             for b in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m] if a != b]
    a, b = next((a, b) for a, b in pairs if clio_reach.route(out, a, b).found)
    r = clio_reach.route(out, a, b)
    assert r.edge_objective == "cost" and "not the winch energy" in r.note and r.as_dict()["note"] == r.note
    assert clio_reach.route(out, a, b, minimize="jumps").note == ""
    assert "not the flight time" in clio_reach.route(out, a, b, minimize="time").note
    res = CliRunner().invoke(main, ["route", str(out), "--from", *map(str, a), "--to", *map(str, b)])
    assert res.exit_code == 0 and res.stderr.count("\n") == 1 and res.stderr.startswith("clio-reach: note: ")
    res = CliRunner().invoke(main, ["route", str(out), "--from", *map(str, a), "--to", *map(str, b),
                                    "--minimize", "jumps"])
    assert res.exit_code == 0 and res.stderr == ""


# --------------------------------------------------------------------------- forbidden polygons


def test_a_forbidden_polygon_forbids_the_nodes_inside_it():
    # a triangle over (0, -9) (inside) and (1, -8) (on its edge); (2, -9) and (2, -8) outside
    g = _graph(forbidden=[{"polygon_m": [[-0.5, -9.5], [1.5, -9.5], [0.5, -7.0]]}])
    c = g.costs()
    assert g.polygons == (((-0.5, -9.5), (1.5, -9.5), (0.5, -7.0)),)
    inside = {(g.y_m[iy], g.z_m[iz]) for iz in range(2) for iy in range(3) if math.isinf(c[iz, iy])}
    assert inside == {(0.0, -9.0), (1.0, -9.0)}
    g = _graph(forbidden=[{"polygon_m": [[0.5, -10.0], [3.0, -10.0], [3.0, -7.5], [0.5, -7.5]]},  # either way round
                          {"y_m": [0.0, 0.0], "z_m": [-8.0, -8.0]}])
    assert {(g.y_m[iy], g.z_m[iz]) for iz in range(2) for iy in range(3) if math.isinf(g.costs()[iz, iy])} == \
        {(1.0, -9.0), (2.0, -9.0), (1.0, -8.0), (2.0, -8.0), (0.0, -8.0)}


@pytest.mark.parametrize("poly, field", [
    ([[0.0, 0.0], [1.0, 0.0]], r"graph.forbidden\[0\].polygon_m"),                     # 2 vertices
    ([[0.0, 0.0], [1.0, math.nan], [1.0, 1.0]], r"graph.forbidden\[0\].polygon_m\[1\]\[1\]"),
    ([[0.0, 0.0], [1.0, math.inf], [1.0, 1.0]], r"graph.forbidden\[0\].polygon_m\[1\]\[1\]"),
    ([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], r"graph.forbidden\[0\].polygon_m"),          # no area
    ([[0.0, 0.0], [1.0], [2.0, 2.0]], r"graph.forbidden\[0\].polygon_m\[1\]"),
    ("square", r"graph.forbidden\[0\].polygon_m"),
])
def test_a_bad_polygon_names_its_field(poly, field, tmp_path):
    from click.testing import CliRunner

    from clio_reach.cli import main

    with pytest.raises(InputError, match=field):
        _graph(forbidden=[{"polygon_m": poly}])
    with pytest.raises(InputError, match=r"graph.forbidden\[0\].y_m"):
        _graph(forbidden=[{"polygon_m": [[0, 0], [1, 0], [1, 1]], "y_m": [0.0, 1.0]}])
    if isinstance(poly, list) and len(poly) == 2:   # the command line: exit 2, one line
        (tmp_path / "p.toml").write_text(TINY + "forbidden = [{ polygon_m = [[0.0, 0.0], [1.0, 0.0]] }]\n")
        res = CliRunner().invoke(main, ["graph", "--config", str(tmp_path / "p.toml"), "--out", str(tmp_path / "o")])
        assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1
        assert res.stderr.startswith("clio-reach: error: graph.forbidden[0].polygon_m")


def test_a_patch_inside_a_forbidden_polygon_is_never_a_landing_nor_a_start(tiny_graph, tmp_path):
    import shutil

    import clio_reach
    from clio_reach.config import load_config_text
    from clio_reach.sweeps.graph import graph_config, node_points, write_graph_meta

    cfg, out, _ = tiny_graph
    nodes = [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]
    used = {}
    for a in nodes:
        for b in nodes:
            if a != b:
                for j in clio_reach.route(out, a, b).jumps[:-1]:
                    used[tuple(j["to_m"])] = used.get(tuple(j["to_m"]), 0) + 1
    assert used
    y, z = max(used, key=used.get)     # the landing most routes use: a diamond round it forbids it alone
    poly = f"[[{y - 0.4}, {z}], [{y}, {z - 0.4}], [{y + 0.4}, {z}], [{y}, {z + 0.4}]]"
    pcfg = load_config_text(TINY + f"forbidden = [{{ polygon_m = {poly} }}]\n")
    copy = tmp_path / "g"
    shutil.copytree(out, copy)
    write_graph_meta(pcfg, copy, node_points(graph_config(pcfg)), {})
    best = _all_routes(_edges(out), cfg.graph.y_m, cfg.graph.z_m, forbidden={(y, z)})
    for a in nodes:
        for b in nodes:
            if a == b or (y, z) in (a, b):
                continue
            r = clio_reach.route(copy, a, b)
            assert all(tuple(j["to_m"]) != (y, z) for j in r.jumps)
            assert r.found == math.isfinite(best[(a, b)])
    with pytest.raises(InputError, match="forbidden"):
        clio_reach.route(copy, (y, z), nodes[0] if nodes[0] != (y, z) else nodes[1])


def test_plot_route_draws_a_side_view_of_the_replayed_jumps_and_the_forbidden_regions(tiny_graph):
    from matplotlib.patches import Polygon, Rectangle

    import clio_reach
    from clio_reach.report.plot_route import flight_paths, plot_route
    from clio_reach.sweeps.route import jump_map

    cfg, out, _ = tiny_graph
    nodes = [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]
    r = max((clio_reach.route(out, a, b) for a in nodes for b in nodes if a != b), key=lambda r: len(r.jumps))
    assert r.found and len(r.jumps) >= 2
    paths = flight_paths(r, cfg.robot)
    for (t, p), j in zip(paths, r.jumps):   # each replayed flight from its lift-off to its landing
        assert p[0] == pytest.approx(j["p0_m"], abs=1e-9)
        assert p[-1] == pytest.approx([j["land_x_m"], j["land_y_m"], j["land_z_m"]], abs=1e-3)
        assert t[-1] == pytest.approx(j["tf_s"])
    m = jump_map(out, r.start)
    regions = ((((0.5, 1.5), (-9.5, -8.5)),), (((-0.5, -10.5), (0.5, -10.5), (0.0, -9.5)),))
    fig = plot_route(m, r, [(0.0, 0.0, 0.0)], params=cfg.robot, regions=regions, scene=cfg.scene)
    front, side = [a for a in fig.axes if a.get_label() != "<colorbar>"][:2]
    assert "side view" in side.get_title() and side.get_xlabel().startswith("X")
    red = [ln for ln in side.get_lines() if ln.get_color() == "#c0392b"]
    assert len(red) == len(r.jumps)                       # one replayed flight per jump
    assert np.allclose(red[0].get_xdata(), paths[0][1][:, 0]) and np.allclose(red[0].get_ydata(), paths[0][1][:, 2])
    hatched = [p for p in front.patches if isinstance(p, (Rectangle, Polygon)) and p.get_hatch()]
    assert len(hatched) == 2                              # the rectangle and the polygon outlined
    alone = plot_route(m, r, [(0.0, 0.0, 0.0)])           # no robot: the front view alone
    assert not any("side view" in a.get_title() for a in alone.axes)


def test_plot_route_leaves_no_wide_gap_between_its_colour_bar_and_the_side_view(tiny_graph):
    """The front view, its colour bar and the side view side by side, each equal-aspect view as
    wide as its column (docs/route-two-ropes.png had 1.3 in of empty figure there)."""
    import clio_reach
    from clio_reach.report.plot_route import plot_route
    from clio_reach.sweeps.route import jump_map

    cfg, out, _ = tiny_graph
    nodes = [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]
    r = max((clio_reach.route(out, a, b) for a in nodes for b in nodes if a != b), key=lambda r: len(r.jumps))
    fig = plot_route(jump_map(out, r.start), r, [(0.0, 0.0, 0.0)], params=cfg.robot, scene=cfg.scene)
    fig.canvas.draw()
    front, side = [a for a in fig.axes if a.get_label() != "<colorbar>"]
    (cbar,) = [a for a in fig.axes if a.get_label() == "<colorbar>"]
    pos = {k: a.get_position() for k, a in (("front", front), ("cbar", cbar), ("side", side))}
    width_in = fig.get_figwidth()
    assert pos["front"].x1 < pos["cbar"].x0 < pos["cbar"].x1 < pos["side"].x0
    assert (pos["cbar"].x0 - pos["front"].x1) * width_in < 0.3
    assert (pos["side"].x0 - pos["cbar"].x1) * width_in < 0.8   # the colour bar's ticks and label, the side's
    assert pos["front"].height == pytest.approx(pos["side"].height, rel=0.02)


# --------------------------------------------------------------------------- the rock-wall routes config


def test_the_rock_wall_routes_config_stands_on_the_relief_and_forbids_its_loose_rock():
    from pathlib import Path

    from clio_reach.config import load_config
    from clio_reach.physics.targets import surface_front_x
    from clio_reach.sweeps.graph import graph_config, node_exclusions, node_points

    cfg = load_config(Path(__file__).resolve().parents[1] / "configs" / "routes-rock-wall.toml")
    assert len(cfg.robot.ropes) == 2 and cfg.scene.wall.kind == "heightmap"
    g = graph_config(cfg)
    pts = node_points(g)
    assert len(pts) == 110 and not node_exclusions(g, pts)
    for (iy, iz), p in pts.items():   # every node 0.24 m in front of the rock
        y, z = cfg.graph.y_m[iy], cfg.graph.z_m[iz]
        assert p[0] == pytest.approx(surface_front_x(cfg.scene.wall, y, z) + 0.24, abs=1e-9)
    c = cfg.graph.costs()
    forbidden = {(cfg.graph.y_m[iy], cfg.graph.z_m[iz]) for iz in range(c.shape[0]) for iy in range(c.shape[1])
                 if math.isinf(c[iz, iy])}
    assert forbidden == {(-3.0, -8.0), (-2.0, -8.0), (-3.0, -7.0), (-2.0, -7.0)}


def test_graph_and_route_run_on_the_rock_wall(tmp_path):
    """configs/routes-rock-wall.toml on a 2 x 2 corner of its lattice (about 25 s)."""
    from pathlib import Path

    import pandas as pd

    import clio_reach
    from clio_reach.config import load_config
    from clio_reach.sweeps.graph import build_graph

    text = (Path(__file__).resolve().parents[1] / "configs" / "routes-rock-wall.toml").read_text()
    text = text.replace("y_m = { start = -5.0, stop = 5.0, step = 1.0 }\nz_m = { start = -12.0, stop = -3.0, step = 1.0 }",
                        "y_m = [-1.0, 0.0]\nz_m = [-9.0, -8.0]")
    assert "y_m = [-1.0, 0.0]" in text
    (tmp_path / "rw.toml").write_text(text)
    cfg = load_config(tmp_path / "rw.toml")
    rep = build_graph(cfg, tmp_path / "g", jobs=1)
    df = pd.read_parquet(tmp_path / "g")
    ok = df[df["status"] == "reachable"]
    assert rep.lift_offs == 4 and len(ok) >= 3
    assert (df["x_m"] < 0).all() and (df["p0_x_m"] < 0).all()        # on the relief, behind X = 0
    for r in ok.itertuples():
        assert len(r.winch_energy_ropes_J) == 2 and r.final_error_m <= 0.01
    route = clio_reach.route(tmp_path / "g", (0.0, -8.0), (-1.0, -9.0))
    assert route.found and route.winch_energy_J == pytest.approx(sum(j["winch_energy_J"] for j in route.jumps))


# --------------------------------------------------------------------------- the k-jump figure of `make figures`


def test_plot_reach_writes_the_figure_and_its_table(tiny_graph, tmp_path):
    import pandas as pd
    from click.testing import CliRunner

    from clio_reach.cli import main
    from clio_reach.sweeps.route import jump_map, reach_table

    cfg, out, _ = tiny_graph
    png = tmp_path / "reach.png"
    res = CliRunner().invoke(main, ["plot", "reach", str(out), str(out), "--from", "2", "-8", "--from", "0", "-10",
                                    "--label", "a", "--label", "b", "--max-jumps", "3", "-o", str(png)])
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    t = pd.read_csv(tmp_path / "reach.csv")
    assert list(t["label"]) == ["a"] * 3 + ["b"] * 3 and list(t["jumps"]) == [1, 2, 3] * 2
    m = jump_map(out, (2.0, -8.0))
    want = m.reach_by_jumps(3)
    assert np.allclose(t["area_m2"].iloc[:3], want["area_m2"])
    n = m.nodes
    assert t["allowed_m2"].iloc[0] == pytest.approx(((~n["forbidden"]) & (n["excluded"] == "")).sum() - 1)
    assert np.allclose(t["share"], t["area_m2"] / t["allowed_m2"]) and (t["share"] <= 1 + 1e-12).all()
    assert "| graph | label |" in (tmp_path / "reach.md").read_text()
    assert reach_table(out, (2.0, -8.0), 2)["label"].iloc[0] == "tiny-graph"   # default label: the graph's name
    for args, field in ((["--from", "2", "-8"], "--from"),                          # one start for two graphs
                        (["--from", "2", "-8", "--from", "0", "-10", "--label", "a"], "--label"),
                        (["--from", "2", "-8", "--from", "0", "-10", "--max-jumps", "0"], "--max-jumps")):
        res = CliRunner().invoke(main, ["plot", "reach", str(out), str(out), *args, "-o", str(tmp_path / "x.png")])
        assert res.exit_code == 2 and res.stderr.startswith(f"clio-reach: error: {field}"), res.stderr
        assert not (tmp_path / "x.png").exists()


def test_the_makefile_builds_a_graph_afresh_only_when_its_edges_are_another_config_s(tiny_graph, tmp_path):
    from clio_reach.report.nightly import graph_stale

    cfg, out, _ = tiny_graph
    same, other = tmp_path / "same.toml", tmp_path / "other.toml"
    same.write_text(TINY)
    other.write_text(TINY.replace("landing_tol_m = 0.2", "landing_tol_m = 0.25"))
    assert graph_stale(same, out) == "" and graph_stale(other, out) == "stale"
    assert graph_stale(same, tmp_path / "none") == ""


# --------------------------------------------------------------------------- against a joint multi-jump NLP


def test_a_joint_two_jump_nlp_from_the_graph_s_route_verifies_and_uses_no_more_energy(tiny_graph):
    """benchmarks/bench_joint_routes.py's joint NLP (the two jumps one NLP, the landing between
    them free on the wall) started from a 2-jump route of the graph: every jump verified, the
    landing points start, free, goal, its energy at most the graph route's (the graph's edges
    here minimise the cost, the joint NLP the energy) plus the 1 W smoothing's slack."""
    import clio_reach
    from clio_reach.sweeps.joint_route import joint_route

    cfg, out, _ = tiny_graph
    nodes = [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m]
    cand = [(a, b) for a in nodes for b in nodes if a != b]
    a, b, r = next((a, b, r) for a, b in cand for r in [clio_reach.route(out, a, b, max_jumps=2)]
                   if r.found and len(r.jumps) == 2 and r.winch_energy_J > 1.0)
    res = joint_route(out, a, b, 2, starts=("graph", "pinned"), landing="surface")
    assert [j.start for j in res] == ["graph", "pinned"]
    j, pinned = res
    assert pinned.points_m[1] == pytest.approx(r.jumps[0]["to_m"], abs=1e-9)   # held at the graph's node
    assert pinned.verified and pinned.winch_energy_J <= r.winch_energy_J * 1.05 + 0.5
    assert j.verified, (j.solver_status, j.statuses)
    assert j.points_m[0] == pytest.approx(list(a)) and j.points_m[-1] == pytest.approx(list(b))
    assert min(cfg.graph.y_m) - 1e-9 <= j.points_m[1][0] <= max(cfg.graph.y_m) + 1e-9
    assert j.winch_energy_J <= r.winch_energy_J * 1.05 + 0.5
    assert j.winch_energy_J == pytest.approx(sum(j.energies_J))


# --------------------------------------------------------------------------- every edge the joint NLP finds


def test_nodes_are_built_next_to_a_built_node_and_seeded_from_every_built_neighbour():
    """build_order walks the lift-off nodes breadth-first (lattice order where a node has no
    built lattice neighbour: behind the excluded nodes); seed_nodes gives every built lattice
    neighbour, else the nearest built node (the old rule: one lattice neighbour, else none)."""
    from clio_reach.sweeps.graph import build_order, seed_nodes

    # the pillar graph's corner: Y 0 .. 3 (iy 0 .. 3), Z -9 .. -7 (iz 0 .. 2); (1, -9), (2, -9), (1, -8),
    # (2, -8) excluded behind the pillar
    lifts = [(0, 0), (3, 0), (0, 1), (3, 1), (0, 2), (1, 2), (2, 2), (3, 2)]
    order = build_order(lifts)
    assert order == [(0, 0), (0, 1), (0, 2), (1, 2), (2, 2), (3, 2), (3, 1), (3, 0)]
    assert build_order([(0, 0), (5, 5), (1, 0)]) == [(0, 0), (1, 0), (5, 5)]
    points = {(iy, iz): np.array([0.24, float(iy), -9.0 + iz]) for iy in range(4) for iz in range(3)}
    assert seed_nodes((3, 1), [(3, 2), (3, 0), (2, 1)], points) == [(2, 1), (3, 0), (3, 2)]   # -Y, -Z, +Y, +Z
    assert seed_nodes((3, 0), [(0, 0), (0, 1)], points) == [(0, 0)]     # no built neighbour: the nearest
    assert seed_nodes((0, 0), [], points) == []


def test_a_graph_edge_tries_the_hard_cold_starts_where_the_fine_miss_solve_stops_short():
    """On the rock wall's graph (configs/routes-rock-wall.toml, energy edges), (-4, -8) ->
    (-1, -6) m: the fine miss-distance solve stops at a local optimum ~0.48 m off, which a sweep
    stores as unreachable; a graph's edge (target_rules(graph_edge=True)) then tries IPOPT's
    hard-terminal cold starts, and one verifies the jump.  The wall clocks are far off (no race)."""
    from pathlib import Path

    from clio_reach.config import load_config_text
    from clio_reach.jump.pipeline import GRAPH_HARD_COLD_BAND_M, plan_target
    from clio_reach.sweeps.chains import target_planners, target_rules
    from clio_reach.sweeps.graph import graph_config, node_config, node_points

    text = (Path(__file__).resolve().parents[1] / "configs" / "routes-rock-wall.toml").read_text()
    text = text.replace("y_m = { start = -5.0, stop = 5.0, step = 1.0 }\nz_m = { start = -12.0, stop = -3.0, step = 1.0 }",
                        "objective = \"energy\"\ny_m = [-4.0, -1.0]\nz_m = [-8.0, -6.0]")
    text = text.replace("[ocp]\n", "[ocp]\nmax_cpu_time_s = 300.0\n").replace("[sweep]\n", "[sweep]\ntarget_time_limit_s = 600.0\n")
    assert "y_m = [-4.0, -1.0]" in text and "max_cpu_time_s = 300.0" in text
    g = graph_config(load_config_text(text, "rw"))
    pts = node_points(g)
    ncfg, _ = node_config(g, pts[(0, 0)])
    fine, screen = target_planners(ncfg)
    old = plan_target(fine, screen, pts[(0, 0)], pts[(1, 1)], 0.8, rules=target_rules(ncfg))
    assert old.verdict == "unreachable" and old.miss_source == "fine"
    assert 0.3 < old.miss_m <= GRAPH_HARD_COLD_BAND_M
    new = plan_target(fine, screen, pts[(0, 0)], pts[(1, 1)], 0.8, rules=target_rules(ncfg, graph_edge=True))
    assert new.verdict == "reachable" and new.best.verified and new.plan_source == "hard"
    assert target_rules(g).strategy.hard_cold_band_m == 0.0   # a sweep's targets: off


def test_the_probe_finds_the_jumps_over_the_pillar_that_growing_from_the_neighbours_misses(tmp_path):
    """configs/routes-paper.toml (the single rope, the pillar) on the lattice Y -1, 1, 3, 4 x
    Z -9, -8 ((1, -9) and (1, -8) behind the pillar, excluded), about 20 s: from (-1, -9) and from
    (3, -9) every lattice neighbour is excluded or out of reach, so growing closes each region
    with no edge (the old graph's answer); the probe plans the targets other lift-off nodes reach,
    and the jumps over the pillar verify ((3, -9) in the first pass, (-1, -9), the first node
    built, in the second).  The wall clocks are far off (no race)."""
    from pathlib import Path

    import pandas as pd

    from clio_reach.config import load_config
    from clio_reach.sweeps.graph import build_graph

    text = (Path(__file__).resolve().parents[1] / "configs" / "routes-paper.toml").read_text()
    text = text.replace("y_m = { start = -1.0, stop = 4.0, step = 1.0 }\nz_m = { start = -9.0, stop = -5.0, step = 1.0 }",
                        "y_m = [-1.0, 1.0, 3.0, 4.0]\nz_m = [-9.0, -8.0]\nobjective = \"energy\"")
    text = text.replace("[ocp]\n", "[ocp]\nmax_cpu_time_s = 300.0\n").replace("[sweep]\n", "[sweep]\ntarget_time_limit_s = 600.0\n")
    assert "y_m = [-1.0, 1.0, 3.0, 4.0]" in text and "max_cpu_time_s = 300.0" in text
    (tmp_path / "p.toml").write_text(text)
    rep = build_graph(load_config(tmp_path / "p.toml"), tmp_path / "g", jobs=1)
    df = pd.read_parquet(tmp_path / "g")

    def status(a, b):
        sel = df[np.isclose(df["p0_y_m"], a[0]) & np.isclose(df["p0_z_m"], a[1])
                 & np.isclose(df["y_m"], b[0]) & np.isclose(df["z_m"], b[1])]
        return str(sel["status"].iloc[0]) if len(sel) else "not planned"

    assert status((3.0, -9.0), (1.0, -9.0)) == "excluded"
    assert status((3.0, -9.0), (4.0, -9.0)) == status((3.0, -9.0), (3.0, -8.0)) == "unreachable"
    assert status((3.0, -9.0), (-1.0, -9.0)) == "reachable"                 # over the pillar
    assert status((-1.0, -9.0), (-1.0, -8.0)) == "unreachable"
    assert status((-1.0, -9.0), (3.0, -9.0)) == "reachable"
    probed = {(r.y_m, r.z_m): r.probed for r in rep.per_node}
    assert probed[(3.0, -9.0)] >= 1 and probed[(-1.0, -9.0)] >= 1
