"""The joint multi-jump NLP of issue 35's check (:mod:`clio_reach.sweeps.joint_route`): the
forbidden regions as rows (the smoothed outside row, the merged cells of forbidden nodes), a
solution that keeps its landing out of a forbidden region, the relief and an obstacle posed as
functions of the free landing point, bad input.

The graphs here are written by the graph's own :func:`write_graph_meta` without edges (the joint
NLP needs no edge unless started from the graph's route; the test of that start, on a built
graph, is in tests/test_graph.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clio_reach.errors import InputError

# the paper's single rope on a small generated relief with a pillar beside the lattice, a
# forbidden rectangle round the middle node (0, -8)
RELIEF = """
name = "joint-relief"
[ocp]
n_intervals = 20
[checks]
landing_tol_m = 0.2
obstacle_clearance_m = 0.0
[scene.wall]
kind = "heightmap"
[scene.wall.generate]
y_range_m = [-3.0, 3.0]
z_range_m = [-11.0, -6.0]
spacing_m = 0.25
depth_m = 0.3
roughness_m = 0.02
ridges = 1
bulges = 2
seed = 3
[[scene.obstacles]]
kind = "half_cone"
name = "pillar"
apex_m = [0.0, 3.2, 0.0]
radius_per_depth = 0.1411
[jump]
p0_on_wall = { y_m = 0.0, z_m = -8.0, standoff_m = 0.24 }
[sweep]
mu = [0.7]
[graph]
objective = "energy"
y_m = [-1.0, 0.0, 1.0]
z_m = [-9.0, -8.0]
forbidden = [{ y_m = [-0.3, 0.3], z_m = [-8.3, -7.7] }]
"""

PLANE = """
name = "joint-plane"
[ocp]
n_intervals = 20
[checks]
landing_tol_m = 0.2
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
[graph]
objective = "energy"
y_m = [-1.0, 0.0, 1.0]
z_m = [-9.0, -8.0, -7.0]
cost = [[0.0, 0.0, 0.0], [0.0, inf, inf], [0.0, 0.0, 0.0]]
forbidden = [{ polygon_m = [[-0.7, -9.1], [-0.3, -9.1], [-0.3, -8.7]] }]
"""


def _meta_only(tmp_path, text, name):
    """A graph folder with its meta (nodes, points, exclusions) and no edge."""
    from clio_reach.config import load_config
    from clio_reach.sweeps.graph import graph_config, node_exclusions, node_points, write_graph_meta

    (tmp_path / f"{name}.toml").write_text(text)
    cfg = load_config(tmp_path / f"{name}.toml")
    gcfg = graph_config(cfg)
    points = node_points(gcfg)
    write_graph_meta(cfg, tmp_path / name, points, node_exclusions(gcfg, points))
    return cfg, tmp_path / name


def test_the_forbidden_cells_merge_into_rectangles_and_the_outside_row_never_admits_a_point_inside(tmp_path):
    import casadi as ca

    from clio_reach.sweeps.graph import read_graph_meta
    from clio_reach.sweeps.joint_route import OUTSIDE_MARGIN_M, forbidden_regions, outside_row

    cfg, out = _meta_only(tmp_path, PLANE, "plane")
    regions = forbidden_regions(cfg.graph, read_graph_meta(out))
    assert len(regions) == 2   # the triangle, and the two forbidden nodes' cells as one rectangle
    cells = regions[1]
    assert "Y -0.5 .. 1.5, Z -8.5 .. -7.5" in cells.name
    q = ca.SX.sym("q", 2)
    rows = [ca.Function("r", [q], [outside_row(r, q)]) for r in regions]
    rng = np.random.default_rng(1)
    pts = rng.uniform([-1.5, -9.5], [1.5, -6.5], size=(2000, 2))
    for k, (reg, fn) in enumerate(zip(regions, rows)):
        vals = np.array([float(fn(p)) for p in pts])
        s = pts @ reg.normals.T - reg.offsets   # the exact outside test: max s_i >= 0
        exact = s.max(axis=1)
        assert np.all(exact[vals >= 0.0] >= 0.0), reg.name           # the row admits no point inside
        assert np.all(vals[exact >= OUTSIDE_MARGIN_M] >= 0.0), reg.name  # and every point that far out
        assert (vals < 0.0).any() and (vals >= 0.0).any()
    # the same regions as the graph's own test: a point in the triangle is in a forbidden region
    assert cfg.graph.in_forbidden_region(-0.4, -9.0) and not cfg.graph.in_forbidden_region(-0.6, -8.8)


def test_a_non_convex_forbidden_polygon_is_refused_in_one_line():
    from clio_reach.sweeps.joint_route import convex_region

    with pytest.raises(InputError, match=r"^graph.forbidden\[0\]: .*convex") as e:
        convex_region([[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]], "graph.forbidden[0]")
    assert "\n" not in str(e.value)


def test_the_joint_solution_lands_outside_a_forbidden_region_on_a_relief_beside_an_obstacle(tmp_path):
    """From (-1, -8) to (1, -8) in two jumps, started on the segment: its middle landing starts
    at the forbidden node (0, -8) and must leave the forbidden rectangle; the landing points lie
    on the relief (X = s(Y, Z) + standoff), the pillar is a surface of every jump's path rows,
    every jump verified on its own."""
    from clio_reach.physics.targets import surface_front_x
    from clio_reach.sweeps.graph import read_graph_meta
    from clio_reach.sweeps.joint_route import forbidden_regions, joint_route

    cfg, out = _meta_only(tmp_path, RELIEF, "relief")
    meta = read_graph_meta(out)
    assert next(n for n in meta["nodes"] if n["y_m"] == 0.0 and n["z_m"] == -8.0)["forbidden"]
    assert len(forbidden_regions(cfg.graph, meta)) == 2   # the rectangle and its node's cell
    (res,) = joint_route(out, (-1.0, -8.0), (1.0, -8.0), 2, starts=("line",), landing="surface")
    assert res.success, res.solver_status
    y, z = res.points_m[1]
    assert not cfg.graph.in_forbidden_region(y, z) and res.forbidden == [""]
    assert abs(y) > 0.3 or abs(z + 8.0) > 0.3
    assert res.statuses == ["verified", "verified"], res.statuses
    assert res.winch_energy_J == pytest.approx(sum(res.energies_J)) and math.isfinite(res.winch_energy_J)
    from clio_reach.sweeps.joint_route import _energy_config, surface_functions

    gcfg, _, _ = _energy_config(out)
    point = surface_functions(gcfg.scene, gcfg.scene.wall, 0.24, [0.0, 0.0])[0]
    p = np.asarray(point([y, z])).ravel()
    assert p[0] == pytest.approx(surface_front_x(gcfg.scene.wall, y, z) + 0.24, abs=1e-9)
    assert abs(p[0] - 0.24) > 1e-3   # on the relief, not on the plane X = 0.24


@pytest.mark.parametrize("kw, field", [
    ({"start": (0.5, -8.0)}, "start"),          # off the lattice
    ({"goal": (0.0, -8.0)}, "goal"),            # forbidden
    ({"n_jumps": 1}, "n_jumps"),
    ({"n_jumps": 2.0}, "n_jumps"),
    ({"starts": ("sideways",)}, "starts"),
    ({"mu": 0.3}, "mu"),                         # not the graph's mu
    ({"landing": "anywhere"}, "landing"),
])
def test_bad_input_gets_one_line_naming_its_field(tmp_path, kw, field):
    from clio_reach.sweeps.joint_route import joint_route

    _, out = _meta_only(tmp_path, PLANE, "plane")
    args = {"start": (-1.0, -9.0), "goal": (1.0, -7.0), "n_jumps": 2, "starts": ("line",), **kw}
    with pytest.raises(InputError, match=f"^{field}: ") as e:
        joint_route(out, args["start"], args["goal"], args["n_jumps"], starts=args["starts"], mu=kw.get("mu"),
                    landing=kw.get("landing", "patch"))
    assert "\n" not in str(e.value)


def test_patch_landings_are_held_in_an_allowed_node_s_patch(tmp_path):
    """``landing = "patch"`` (issue 35's "inside allowed patches"): each intermediate landing in
    the patch of the allowed node nearest the start's point (never a forbidden or excluded node,
    nor the route's start or goal); with ``patch_m = 0`` the node's point itself, so the joint
    solution from the segment lands exactly on that node."""
    from clio_reach.sweeps.graph import read_graph_meta
    from clio_reach.sweeps.joint_route import joint_route, patch_nodes

    _, out = _meta_only(tmp_path, PLANE, "plane")
    meta = read_graph_meta(out)
    # the segment's middle (0, -8) is forbidden, so is (1, -8): the nearest allowed, ties in (Y, Z) order
    assert patch_nodes(meta, [(-1.0, -9.0), (0.0, -8.0), (1.0, -7.0)]) == [(-1.0, -8.0)]
    assert patch_nodes(meta, [(-1.0, -9.0), (-1.0, -9.0), (-1.0, -9.0), (1.0, -7.0)]) == [(-1.0, -8.0), (0.0, -9.0)]
    (res,) = joint_route(out, (-1.0, -7.0), (-1.0, -9.0), 2, starts=("line",))
    assert res.success, res.solver_status
    assert res.points_m[1] == pytest.approx([-1.0, -8.0], abs=1e-9)   # the node's point (patch_m = 0)
    assert res.verified and res.winch_energy_J == pytest.approx(sum(res.energies_J))
