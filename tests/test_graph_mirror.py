"""A jump graph's mirrored lift-off nodes (clio_reach.sweeps.graph_mirror): which nodes are mirror
images; and on a symmetric lattice, that every mirrored row is its canonical row mirrored, that
its mirrored plan meets the mirrored NLP's rows and replays from the mirrored lift-off point to
the mirrored target with the same energy, that the graph planned without mirroring verifies the
same edges, and that a resume plans nothing and keeps the rows."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from clio_reach.config import load_config, load_config_text, to_toml

from .test_graph import TINY

# test_graph.py's tiny graph (n_intervals = 20), on a lattice symmetric about Y = 0 whose nodes on
# Y = 0 reach sideways (downward jumps near the anchor)
SYM = TINY.split("[graph]")[0] + 'mirror = "{mirror}"\n[graph]\ny_m = [-1.0, 0.0, 1.0]\nz_m = [-4.0, -2.0]\n'
KEYS = ["p0_y_m", "p0_z_m", "y_m", "z_m"]


def _pairs(graph: dict, robot: dict | None = None, mirror: str = "auto", plane: bool = False):
    """mirror_pairs (or with ``plane``, plane_nodes) of a graph config on the plane wall."""
    from clio_reach.sweeps.graph_mirror import mirror_pairs, plane_nodes

    data = {"name": "m", "jump": {"p0_m": [0.24, 0.0, -8.0]}, "sweep": {"mu": [0.7], "mirror": mirror},
            "graph": graph}
    if robot:
        data["robot"] = robot
    cfg = load_config_text(to_toml(data), "m")
    lifts = [(iy, iz) for iy, iz, _, _ in cfg.graph.nodes() if np.isfinite(cfg.graph.costs()[iz, iy])]
    return plane_nodes(cfg, lifts) if plane else mirror_pairs(cfg, lifts)


def test_the_nodes_at_negative_y_mirror_those_at_positive_y_where_everything_is_symmetric():
    ys, zs = [-2.0, -1.0, 0.0, 1.0, 2.0], [-9.0, -8.0]
    assert _pairs({"y_m": ys, "z_m": zs}) == {(0, 0): (4, 0), (1, 0): (3, 0), (0, 1): (4, 1), (1, 1): (3, 1)}
    assert _pairs({"y_m": ys, "z_m": zs}, mirror="no") == {}
    assert _pairs({"y_m": [-1.0, 0.0, 1.0, 2.0], "z_m": zs}) == {}       # the lattice is not symmetric
    # a forbidden node is no lift-off node: its mirror image is planned, not mirrored
    cost = [[0.0, 0.0, 0.0, 0.0, float("inf")], [0.0] * 5]
    assert _pairs({"y_m": ys, "z_m": zs, "cost": cost}) == {(1, 0): (3, 0), (0, 1): (4, 1), (1, 1): (3, 1)}
    # two anchors off the plane Y = 0: the robot is not symmetric
    two = {"anchors": [{"position_m": [0.0, -2.0, 0.0]}, {"position_m": [0.0, 2.0, 0.0]}]}
    assert _pairs({"y_m": ys, "z_m": zs}, robot=two) == {}
    # the nodes on Y = 0, each its own mirror image, plan their half (none where nothing mirrors)
    assert _pairs({"y_m": ys, "z_m": zs}, plane=True) == {(2, 0), (2, 1)}
    assert _pairs({"y_m": ys, "z_m": zs}, robot=two, plane=True) == set()


@pytest.fixture(scope="module")
def graphs(tmp_path_factory):
    from clio_reach.sweeps.graph import build_graph

    d = tmp_path_factory.mktemp("mirror")
    out = {}
    for mirror in ("auto", "no"):
        (d / f"{mirror}.toml").write_text(SYM.format(mirror=mirror))
        cfg = load_config(d / f"{mirror}.toml")
        out[mirror] = (cfg, d / mirror, build_graph(cfg, d / mirror, jobs=1))
    return out


def test_a_mirrored_node_holds_its_canonical_nodes_rows_mirrored(graphs):
    cfg, path, rep = graphs["auto"]
    assert rep.mirrored == 2 and rep.lift_offs == 6
    assert {(r.y_m, r.z_m) for r in rep.per_node if r.mirrored_from} == {(-1.0, -4.0), (-1.0, -2.0)}
    df = pd.read_parquet(path)
    flag = df["mirrored"].fillna(False).astype(bool)
    mine, canon = df[flag], df[~flag]
    # the nodes at Y = -1 hold mirror images alone; the nodes on Y = 0 their targets at Y < 0 (but
    # the excluded rows, which every node stores for itself); no other row is a mirror image
    assert flag[df["p0_y_m"] == -1.0].all()
    assert (flag | (df["status"] == "excluded"))[(df["p0_y_m"] == 0.0) & (df["y_m"] < 0)].all()
    assert not flag[(df["p0_y_m"] > 0) | ((df["p0_y_m"] == 0.0) & (df["y_m"] >= 0))].any()
    assert set(mine["p0_y_m"]) == {-1.0, 0.0}
    image = mine.assign(p0_y_m=-mine["p0_y_m"] + 0.0, y_m=-mine["y_m"] + 0.0)
    both = image.merge(canon, on=KEYS, suffixes=("", "_c"))
    assert len(both) == len(mine) > 0
    for col in ("status", "winch_energy_J", "tf_s", "fun_N", "final_error_m", "miss_distance_m", "iterations"):
        a, b = both[col], both[col + "_c"]
        assert (a.eq(b) | (a.isna() & b.isna())).all(), col
    ok = both["fut_N"].notna()
    assert np.array_equal(both["fut_N"][ok], -both["fut_N_c"][ok])
    assert np.array_equal(both["land_y_m"][ok], -both["land_y_m_c"][ok])
    for r in both.itertuples():
        assert np.allclose(r.p0_m, [r.p0_x_m, -r.p0_y_m + 0.0, r.p0_z_m])
    assert rep.edges == int((df["status"] == "reachable").sum())


@pytest.mark.parametrize("y0", [-1.0, 0.0])
def test_a_mirrored_plan_replays_from_the_mirrored_lift_off_point(graphs, y0):
    """The mirrored rows' stored plans are the mirrored jumps' plans: unpacked and replayed from
    their own lift-off point, each verifies at its own target with its canonical plan's energy
    (a node at Y = -1, and a node on Y = 0 for its targets at Y < 0)."""
    from clio_reach.jump.solver import Solution
    from clio_reach.sweeps.chains import target_planners
    from clio_reach.sweeps.dataset import load_warm_starts
    from clio_reach.sweeps.graph import graph_config, node_config, node_dir_name

    cfg, path, _ = graphs["auto"]
    gcfg = graph_config(cfg)
    fine, _ = target_planners(gcfg)
    df = pd.read_parquet(path)
    p0 = np.array([0.24, y0, -2.0])
    ncfg, _ = node_config(gcfg, p0)
    plans = load_warm_starts(path / node_dir_name(y0, -2.0), 0.7, ncfg.result_hash())
    rows = df[(df["p0_y_m"] == y0) & (df["p0_z_m"] == -2.0) & (df["status"] == "reachable")
              & df["mirrored"].fillna(False).astype(bool)]
    assert len(rows) > 0 and all((r.x_m, r.y_m, r.z_m) in plans for r in rows.itertuples())
    c0 = fine.centre_of_mass(p0)
    frame = fine.frame(c0)
    for r in rows.itertuples():
        w, lam_x, lam_g = plans[(r.x_m, r.y_m, r.z_m)]
        assert lam_x is None and lam_g is None      # a mirrored plan carries no multipliers
        cf = fine.centre_of_mass(np.array([r.x_m, r.y_m, r.z_m]))
        thr = fine.thresholds(c0, cf)
        pvec = fine.solver.parameters(c0, cf, 0.7, frame.normal, frame.tangent, thr, "hard")
        assert fine.solver.row_violation(pvec, "hard", w) < 1e-6   # its states too: a feasible start
        sol = Solution(w, np.zeros_like(w), np.zeros(fine.solver.tr.n_g), True, "mirrored", 0, 0.0, 0.0)
        plan = fine.finish(c0, cf, 0.7, frame, thr, sol, "hard", 0.0, 0, 1, "mirrored")
        assert plan.verified, (r.y_m, r.z_m, plan.reason)
        assert plan.replay.winch_energy_J == pytest.approx(r.winch_energy_J, rel=1e-9, abs=1e-9)
        assert plan.fut_N == pytest.approx(r.fut_N, rel=1e-12, abs=1e-9)


def test_the_graph_planned_without_mirroring_verifies_the_same_edges(graphs):
    a = pd.read_parquet(graphs["auto"][1])
    b = pd.read_parquet(graphs["no"][1])
    assert not b["mirrored"].fillna(False).astype(bool).any() and graphs["no"][2].mirrored == 0
    edges = [set(map(tuple, d[d["status"] == "reachable"][KEYS].to_numpy())) for d in (a, b)]
    assert edges[0] == edges[1] and len(edges[0]) > 0


def test_a_resumed_mirrored_graph_plans_nothing_and_keeps_its_rows(graphs, tmp_path):
    import shutil

    from clio_reach.sweeps.graph import build_graph

    cfg, path, _ = graphs["auto"]
    copy = tmp_path / "g"
    shutil.copytree(path, copy)
    before = pd.read_parquet(copy).sort_values(KEYS).reset_index(drop=True)
    rep = build_graph(cfg, copy, jobs=1)
    after = pd.read_parquet(copy).sort_values(KEYS).reset_index(drop=True)
    assert rep.planned == 0 and rep.mirrored == 2
    cols = [*KEYS, "status", "winch_energy_J", "mirrored"]
    assert before[cols].equals(after[cols])


def test_a_route_through_a_mirrored_node_replays_certified(graphs):
    """The best route from (-1, -2) m leaves from a mirrored node; replayed end to end (the first
    jump re-planned from its mirrored plan), every jump verifies."""
    import clio_reach
    from clio_reach.sweeps.route_replay import replay_route

    cfg, path, _ = graphs["auto"]
    best = None
    for goal in [(y, z) for y in cfg.graph.y_m for z in cfg.graph.z_m if (y, z) != (-1.0, -2.0)]:
        r = clio_reach.route(path, (-1.0, -2.0), goal)
        if r.found and (best is None or len(r.jumps) > len(best.jumps)):
            best = r
    assert best is not None and best.jumps[0]["from_m"] == [-1.0, -2.0]
    rep = replay_route(path, best)
    assert rep.certified, rep.as_dict()


def test_a_graph_planned_without_mirroring_and_resumed_with_it_keeps_the_rows_it_planned(graphs, tmp_path):
    """No row a node planned itself is replaced by a mirror image (no silently changed verdict)."""
    import shutil

    from clio_reach.sweeps.graph import build_graph

    cfg, _, _ = graphs["auto"]
    copy = tmp_path / "g"
    shutil.copytree(graphs["no"][1], copy)
    before = pd.read_parquet(copy).sort_values(KEYS).reset_index(drop=True)
    rep = build_graph(cfg, copy, jobs=1)
    after = pd.read_parquet(copy).sort_values(KEYS).reset_index(drop=True)
    assert rep.planned == 0 and rep.mirrored == 2
    cols = [*KEYS, "status", "winch_energy_J", "tf_s"]
    assert before[cols].equals(after[cols]) and not after["mirrored"].fillna(False).astype(bool).any()
