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

from .conftest import SMALL_SWEEP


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


def test_a_box_grid_area_is_that_of_the_projection_over_z():
    # Z = -10: reachable for X < 1.3 m; Z = -11: for X < 0.6 m: the top view is the union, X < 1.3 m
    inside = lambda x, y, z: x < (1.3 if z > -10.5 else 0.6)  # noqa: E731
    xs, ys = np.arange(0.0, 3.01, 1.0), np.arange(0.0, 2.01, 1.0)
    df = grid_frame(xs, ys, [-11.0, -10.0], lambda x, y, z: "reachable" if inside(x, y, z) else "unreachable")
    refined = bisect(df, inside, 8)
    assert set(refined["z_m"]) == {-10.0}            # the Z = -11 edges lie under the projection
    s = summarise(pd.concat([df, refined], ignore_index=True)).iloc[0]
    assert s.reachable_area_m2 == pytest.approx((1.3 + 0.5) * 3.0, abs=3.0 / 2 ** 8)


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


# --- a small real sweep (N = 12), refined -----------------------------------------------------

# the shared small sweep (tests/conftest.py) at N = 12 and one Z level
SMALL = (SMALL_SWEEP.format(extra="").replace('name = "small"', 'name = "refine-small"')
         .replace("n_intervals = 30", "n_intervals = 12").replace("z_m = [-14.0, -18.0]", "z_m = [-14.0]"))


@pytest.fixture(scope="module")
def refined_sweep(tmp_path_factory):
    import shutil

    from clio_reach.config import load_config_text
    from clio_reach.sweeps.refine import run_refine
    from clio_reach.sweeps.runner import run_sweep
    from clio_reach.sweeps.store import load_results

    cfg = load_config_text(SMALL, "refine-small")
    d = tmp_path_factory.mktemp("refine")
    out = d / "out"
    run_sweep(cfg, out, jobs=1, progress=False)
    shutil.copytree(out, d / "grid-only")
    grid = load_results(out)
    reps = [run_refine(cfg, out, k, jobs=1, progress=False)[0] for k in (1, 2, 2)]
    return cfg, d, grid, reps, load_results(out)


def _half(df):
    return df[~df["mirrored"].fillna(False).astype(bool)]


def test_refined_rows_sit_at_the_edge_midpoints_level_by_level(refined_sweep):
    cfg, _, grid, (r1, r2, r3), rows = refined_sweep
    g = fr.map_grid(_half(grid))
    es = fr.edges(g, projection_only=True)
    assert es and r1.edges == len(es) and r1.planned_now == len(es)
    ref = _half(rows)[fr.refine_levels(_half(rows)) > 0]
    lv1 = ref[ref["refine_level"] == 1]
    want = sorted(tuple(round(c, 6) for c in g.point(e.reach, e.axis, fr.midpoint(*fr.edge_ends(g, e)))) for e in es)
    got = sorted(zip(lv1["x_m"].round(6), lv1["y_m"].round(6), lv1["z_m"].round(6)))
    assert got == want
    # level 2: the midpoint of each bracket that level 1 moved (reachable -> lo, unreachable -> hi)
    lookup = fr.status_lookup(g, lv1)
    moved = [e for e in es if lookup(g.key(*g.point(e.reach, e.axis, fr.midpoint(*fr.edge_ends(g, e)))))
             in ("reachable", "unreachable")]
    assert r2.pending == len(moved) and r2.planned_now == len(moved)
    lv2 = ref[ref["refine_level"] == 2]
    want2 = sorted(tuple(round(c, 6) for c in g.point(e.reach, e.axis, fr.walk(g, e, lookup, 2).next)) for e in moved)
    assert sorted(zip(lv2["x_m"].round(6), lv2["y_m"].round(6), lv2["z_m"].round(6))) == want2
    # everything planned: a third run plans nothing
    assert r3.planned_now == 0 and r3.refined_rows == r2.refined_rows
    # mirrored like the grid rows
    m = rows[rows["mirrored"].fillna(False).astype(bool) & (fr.refine_levels(rows) > 0)]
    assert len(m) == int((ref["y_m"] > 0).sum())


def test_refined_rows_are_stored_like_any_row_and_the_area_uses_them(refined_sweep):
    from clio_reach.sweeps.store import load_warm_starts

    cfg, d, grid, (_, r2, _), rows = refined_sweep
    ref = _half(rows)[fr.refine_levels(_half(rows)) > 0]
    reach = ref[ref["status"] == "reachable"]
    assert len(reach) and np.all(reach["final_error_m"] <= cfg.checks.verify_tol_m)
    assert np.all(np.isfinite(reach["tf_s"])) and all(len(v) == 12 for v in reach["fr_N"])
    warm = load_warm_starts(d / "out", 0.7)
    assert all((round(x, 6), round(y, 6), round(z, 6)) in warm for x, y, z in zip(reach.x_m, reach.y_m, reach.z_m))
    unreach = ref[ref["status"] == "unreachable"]
    assert np.all(unreach["miss_distance_m"] > cfg.checks.verify_tol_m)
    s = summarise(rows).iloc[0]
    s_grid = summarise(grid).iloc[0]
    assert s.refined == r2.refined_rows == int((fr.refine_levels(rows) > 0).sum())
    assert (s.targets, s.reachable) == (s_grid.targets, s_grid.reachable)
    both, refined = fr.split_refined(rows)
    assert s.reachable_area_m2 == pytest.approx(fr.refined_area(fr.map_grid(both), refined))
    assert s.reachable_area_m2 != pytest.approx(s_grid.reachable_area_m2)


def test_a_refinement_cut_short_is_resumed(refined_sweep, monkeypatch):
    from clio_reach.sweeps.refine import run_refine
    from clio_reach.sweeps.store import load_results

    cfg, d, grid, _, rows = refined_sweep
    out = d / "grid-only"
    g = fr.map_grid(_half(grid))
    e = fr.edges(g, projection_only=True)[0]
    x, y, z = g.point(e.reach, e.axis, fr.midpoint(*fr.edge_ends(g, e)))
    monkeypatch.setenv("CLIO_REACH_FAULT", f"raise:{x},{y},{z}")
    first = run_refine(cfg, out, 1, jobs=1, progress=False)[0]
    lost = load_results(out)
    hit = lost[(lost.x_m.round(6) == round(x, 6)) & (lost.y_m.round(6) == round(y, 6))]
    assert list(hit["status"]) == ["error"] and first.planned_now == first.edges
    monkeypatch.delenv("CLIO_REACH_FAULT")
    again = run_refine(cfg, out, 1, jobs=1, progress=False)[0]
    assert (again.pending, again.planned_now) == (1, 1)       # only the lost midpoint
    done = load_results(out)
    assert done[(done.x_m.round(6) == round(x, 6)) & (done.y_m.round(6) == round(y, 6))]["status"].iloc[0] != "error"


def test_bad_refine_value_is_one_line_and_exit_2(tmp_path):
    from click.testing import CliRunner

    from clio_reach.cli import main

    cfg = tmp_path / "s.toml"
    cfg.write_text(SMALL)
    res = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(tmp_path / "o"), "--refine", "11"])
    assert res.exit_code == 2 and "--refine" in res.output and "0 to 10" in res.output
    assert not (tmp_path / "o").exists()


def test_refine_checks_its_jobs_before_anything_is_written(tmp_path):
    """run_refine called on its own (the Python API) refuses a worker count run_sweep would."""
    from clio_reach.config import load_config_text
    from clio_reach.errors import InputError
    from clio_reach.sweeps.refine import run_refine

    with pytest.raises(InputError, match="--jobs"):
        run_refine(load_config_text(SMALL, "refine-small"), tmp_path / "o", 1, jobs=10**6, progress=False)
    assert not (tmp_path / "o").exists()


def test_the_maps_draw_the_refined_frontier_and_only_grid_markers(refined_sweep):
    import matplotlib.pyplot as plt

    from clio_reach.report.plots import plot_map

    _, _, grid, _, rows = refined_sweep
    fig = plot_map(rows)
    lines = [ln for ax in fig.axes for ln in ax.get_lines() if (ln.get_gid() or "").startswith("refined_frontier")]
    assert lines
    # the frontier runs between the reachable and the unreachable grid targets of its rows
    g = fr.map_grid(fr.grid_rows(rows))
    xy = np.vstack([ln.get_xydata() for ln in lines])            # (Y, X)
    assert xy[:, 1].min() >= g.u.min() - 1e-9 and xy[:, 1].max() <= g.u.max() + 1e-9
    offsets = sum(len(c.get_offsets()) for ax in fig.axes for c in ax.collections)
    plt.close(fig)
    fig0 = plot_map(grid)
    assert offsets == sum(len(c.get_offsets()) for ax in fig0.axes for c in ax.collections)  # no extra markers
    assert not [ln for ax in fig0.axes for ln in ax.get_lines() if (ln.get_gid() or "").startswith("refined")]
    plt.close(fig0)


def test_a_study_refines_every_value_from_the_command_line(tmp_path):
    from click.testing import CliRunner

    from clio_reach.cli import main
    from clio_reach.sweeps.store import load_results

    cfg = tmp_path / "study.toml"
    cfg.write_text(SMALL.replace("[sweep.grid]", '[sweep.study]\nparameter = "robot.fr_max_N"\nvalues = [200.0, 150.0]\n'
                                 "[sweep.grid]").replace("step = 0.5", "step = 1.0"))
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(out), "--jobs", "1",
                                    "--no-progress", "--refine", "1"])
    assert res.exit_code == 0, res.output
    assert res.output.count("frontier refinement") == 2
    for folder in ("fr_max_N_200.0", "fr_max_N_150.0"):
        rows = load_results(out / folder)
        assert set(fr.refine_levels(rows)) == {0, 1}
