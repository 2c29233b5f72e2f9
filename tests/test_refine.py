"""Frontier refinement (sweep --refine K, issue 16): which edges are bisected, the midpoints, the
refine_level flag, resume, the area from the refined frontier -- first on synthetic rows (the
bisection driven by a known region, no solver), then on a small real sweep (N = 12)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from clio_reach.sweeps import frontier as fr
from clio_reach.sweeps.grid_edges import touched_faces
from clio_reach.sweeps.summary import summarise


def grid_frame(xs, ys, zs, status_of, mu=0.7) -> pd.DataFrame:
    rows = [{"mu": mu, "x_m": x, "y_m": y, "z_m": z, "status": status_of(x, y, z), "refine_level": 0}
            for x in xs for y in ys for z in zs]
    return pd.DataFrame(rows)


def bisect(df: pd.DataFrame, inside, levels: int, mu=0.7) -> pd.DataFrame:
    """The refined rows the refinement would store for the region ``inside(x, y, z)`` (every
    midpoint's verdict known exactly), level by level through :func:`frontier.walk`."""
    grid = fr.grid_rows(df)
    g = fr.map_grid(grid)
    refined = pd.DataFrame(columns=["mu", "x_m", "y_m", "z_m", "status", "refine_level"])
    for level in range(1, levels + 1):
        lookup = fr.status_lookup(g, refined)
        new = []
        for e in fr.edges(g, projection_only=True):
            b = fr.walk(g, e, lookup, level)
            if b.next is None:
                continue
            assert b.level == level
            u, v, s = g.point(e.reach, e.axis, b.next)
            new.append({"mu": mu, "x_m": u, "y_m": v, "z_m": s, "status": "reachable" if inside(u, v, s)
                        else "unreachable", "refine_level": level})
        refined = pd.concat([refined, pd.DataFrame(new)], ignore_index=True)
    return refined


def test_edges_join_reachable_targets_to_unreachable_neighbours_only():
    # one line of X at one Z: r r u, and a Y neighbour of each kind
    status = {(0, 0): "reachable", (1, 0): "reachable", (2, 0): "unreachable",
              (0, 1): "solver_failed", (1, 1): "timeout", (2, 1): "excluded"}
    df = grid_frame([0.0, 1.0, 2.0], [0.0, 1.0], [-10.0], lambda x, y, z: status[(int(x), int(y))])
    g = fr.map_grid(df)
    es = fr.edges(g)
    # only (1, 0) -> (2, 0): solver_failed, timeout and excluded neighbours prove no frontier
    assert [(e.axis, e.reach, e.other) for e in es] == [(0, (1, 0, 0), (2, 0, 0))]
    assert fr.edge_ends(g, es[0]) == (1.0, 2.0)


def test_projection_only_skips_edges_covered_by_another_z_level():
    # column (1, 0) is unreachable at Z = -10 but reachable at Z = -11: the projection covers the edge
    st = {(0, -10): "reachable", (1, -10): "unreachable", (0, -11): "reachable", (1, -11): "reachable",
          (2, -10): "unreachable", (2, -11): "unreachable"}
    df = grid_frame([0.0, 1.0, 2.0], [0.0], [-11.0, -10.0], lambda x, y, z: st[(int(x), int(z))])
    g = fr.map_grid(df)
    assert [(e.reach, e.other) for e in fr.edges(g)] == [((0, 0, 1), (1, 0, 1)), ((1, 0, 0), (2, 0, 0))]
    only = fr.edges(g, projection_only=True)
    assert [(e.reach, e.other) for e in only] == [((1, 0, 0), (2, 0, 0))]


def test_walk_bisects_moves_the_bracket_by_the_verdicts_and_resumes():
    df = grid_frame([0.0, 1.0], [0.0], [-10.0], lambda x, y, z: "reachable" if x < 0.5 else "unreachable")
    g = fr.map_grid(df)
    (e,) = fr.edges(g)
    stored = {}
    b = fr.walk(g, e, stored.get, 3)
    assert (b.lo, b.hi, b.next, b.level) == (0.0, 1.0, 0.5, 1) and b.frontier == 0.5
    stored[g.key(0.5, 0.0, -10.0)] = "unreachable"
    b = fr.walk(g, e, stored.get, 3)
    assert (b.lo, b.hi, b.next, b.level) == (0.0, 0.5, 0.25, 2)
    stored[g.key(0.25, 0.0, -10.0)] = "reachable"
    b = fr.walk(g, e, stored.get, 3)
    assert (b.lo, b.hi, b.next, b.level, b.los) == (0.25, 0.5, 0.375, 3, (0.0, 0.25))
    stored[g.key(0.375, 0.0, -10.0)] = "timeout"          # never final: planned again
    assert fr.walk(g, e, stored.get, 3).next == 0.375
    stored[g.key(0.375, 0.0, -10.0)] = "solver_failed"    # proves nothing: the edge ends, bracket kept
    b = fr.walk(g, e, stored.get, 3)
    assert (b.lo, b.hi, b.next) == (0.25, 0.5, None) and b.frontier == pytest.approx(0.375)
    assert fr.walk(g, e, stored.get, 2).next is None       # K = 2: done


def test_area_without_refined_rows_is_the_grid_area_and_refined_rows_are_not_targets():
    xs, ys = np.arange(0.5, 3.01, 0.5), np.arange(0.0, 3.01, 0.5)
    inside = lambda x, y, z: x + y < 2.6  # noqa: E731 - a slanted frontier
    df = grid_frame(xs, ys, [-10.0], lambda x, y, z: "reachable" if inside(x, y, z) else "unreachable")
    s0 = summarise(df).iloc[0]
    g = fr.map_grid(df)
    assert s0.reachable_area_m2 == pytest.approx(0.25 * s0.reachable) and s0.refined == 0  # the grid's cells
    refined = bisect(df, inside, 2)
    assert set(refined["refine_level"]) == {1, 2}
    s = summarise(pd.concat([df, refined], ignore_index=True)).iloc[0]
    # the counts are the grid's, the area is the refined one
    assert (s.targets, s.reachable, s.unreachable, s.refined) == (s0.targets, s0.reachable, s0.unreachable,
                                                                   len(refined))
    assert s.reachable_area_m2 == pytest.approx(fr.refined_area(g, refined))
    assert s.reachable_area_m2 != pytest.approx(s0.reachable_area_m2)
    # refined rows are not grid lines: the faces the region touches are the grid's
    both = touched_faces(pd.concat([df, refined], ignore_index=True))
    assert both == touched_faces(df)


def test_the_refined_area_converges_to_the_region_area_as_k_grows():
    # a disk of radius 1.7 m around (1.6, 1.6), on a 0.2 m grid: its area is known
    c, r, h = 1.6, 1.7, 0.2
    inside = lambda x, y, z: (x - c) ** 2 + (y - c) ** 2 < r * r  # noqa: E731
    xs = ys = np.round(np.arange(c - r - h, c + r + 1.01 * h, h), 6)
    df = grid_frame(xs, ys, [-10.0], lambda x, y, z: "reachable" if inside(x, y, z) else "unreachable")
    true = math.pi * r * r
    g = fr.map_grid(df)
    grid_error = abs(summarise(df).iloc[0].reachable_area_m2 - true) / true
    errors = [abs(fr.refined_area(g, bisect(df, inside, k)) - true) / true for k in (0, 2, 4, 6)]
    assert grid_error > 0.02 and errors[0] > 0.02           # measured: 4.8 %, 5.1 %
    assert errors == sorted(errors, reverse=True)            # 5.1, 1.6, 0.61, 0.28 %
    assert errors[-1] < 0.1 * grid_error and errors[-1] < 0.004
    # the edges bisected: one per chord end, so the cost grows with the frontier, not the area
    n_edges = len(fr.edges(g, projection_only=True))
    assert len(bisect(df, inside, 3)) <= 3 * n_edges


def test_the_outline_passes_through_the_refined_crossings():
    xs, ys = np.arange(0.0, 3.01, 1.0), np.arange(0.0, 3.01, 1.0)
    inside = lambda x, y, z: x < 1.3  # noqa: E731 - a straight frontier at X = 1.3 m
    df = grid_frame(xs, ys, [-10.0], lambda x, y, z: "reachable" if inside(x, y, z) else "unreachable")
    g = fr.map_grid(df)
    (line,) = fr.frontier_polylines(g, bisect(df, inside, 6))
    assert np.allclose(line[:, 0], 1.3, atol=1.0 / 2 ** 7)      # u = X, within h / 2^(K+1)
    assert sorted(line[:, 1]) == [0.0, 1.0, 2.0, 3.0]
    (line0,) = fr.frontier_polylines(g, df.iloc[:0])
    assert np.allclose(line0[:, 0], 1.5)                         # unrefined: half-way


def test_a_surface_grid_maps_y_and_z():
    rows = [{"mu": 0.7, "x_m": 0.24 + 0.01 * y * z, "y_m": y, "z_m": z,
             "status": "reachable" if y < 1.2 else "unreachable"} for y in (0.0, 1.0, 2.0) for z in (-3.0, -2.0)]
    df = pd.DataFrame(rows)
    assert fr.is_surface(df)
    g = fr.map_grid(df)
    assert g.axes == ("y_m", "z_m") and g.stack is None
    es = fr.edges(g)
    assert len(es) == 2 and {e.axis for e in es} == {0}
    # a refined row at the midpoint (its X on the surface, not the midpoint's): found by (Y, Z)
    refined = pd.DataFrame([{"mu": 0.7, "x_m": 0.5, "y_m": 1.5, "z_m": -3.0, "status": "unreachable",
                             "refine_level": 1}])
    b = fr.walk(g, es[0], fr.status_lookup(g, refined), 2)
    assert (b.lo, b.hi, b.next) == (1.0, 1.5, 1.25)
