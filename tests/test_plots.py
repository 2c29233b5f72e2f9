"""Figures of sweeps and plans (clio_reach.report.plots) and the ``plot`` CLI group."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PathCollection
from matplotlib.lines import Line2D

from clio_reach.cli import plot as cli_plot
from clio_reach.report import plots
from clio_reach.errors import InputError
from clio_reach.physics.scene import HalfCone, Scene

P0 = (0.24, 0.0, -8.0)
DX, DY = 0.377, 0.25
XS = tuple(round(DX * k, 3) for k in range(1, 7))
YS = tuple(round(DY * k, 3) for k in range(-8, 13))


def energy(x, y, z):
    return 10.0 + 7.0 * abs(y) + 1.5 * (-z) + 3.0 * x


def sweep_rows(mus=(0.7,), zs=(-12.0,), xs=XS, ys=YS, reach=None):
    """Synthetic sweep rows with the store's columns.  ``reach(mu, x, y, z)`` decides the
    reachable targets (default: inside the friction wedge from p0, widened with depth); the
    others cycle through solver_failed/unreachable/error, and targets close to the wall far on +Y are
    excluded."""
    if reach is None:
        def reach(mu, x, y, z):
            return abs(y) <= mu * (x - P0[0]) + 0.05 * (-z - 10.0) + 0.3
    rows = []
    k = 0
    for mu in mus:
        for z in zs:
            for x in xs:
                for y in ys:
                    row = dict(mu=mu, x_m=x, y_m=y, z_m=z, p0_m=list(P0), normal=[1.0, 0.0, 0.0],
                               tangent=[0.0, 1.0, 0.0], mirrored=y < 0, reason="", config_hash="h",
                               winch_energy_J=math.nan, kf_J=math.nan, tf_s=math.nan,
                               miss_distance_m=math.nan, fr_N=None)
                    if x < 0.5 and y > 2.0:
                        row.update(status="excluded", reason="inside obstacle 'pillar'", p0_m=list(P0),
                                   normal=None, tangent=None)
                    elif reach(mu, x, y, z):
                        row.update(status="reachable", winch_energy_J=energy(x, y, z), kf_J=100.0 + x - z,
                                   tf_s=1.0 + 0.1 * abs(y), miss_distance_m=0.0, fr_N=[-10.0] * 12)
                    else:
                        row.update(status=("solver_failed", "unreachable", "error")[k % 3],
                                   miss_distance_m=0.1 * abs(y) + 0.01 * x + 0.001 * (-z))
                        k += 1
                    rows.append(row)
    return pd.DataFrame(rows)


def by_gid(fig, gid):
    found = []
    for ax in fig.axes:
        found += [a for a in ax.get_children() if a.get_gid() == gid]
    return found


def gid_startswith(fig, prefix):
    found = []
    for ax in fig.axes:
        found += [a for a in ax.get_children() if str(a.get_gid() or "").startswith(prefix)]
    return found


def offsets(sc: PathCollection) -> set:
    return {(round(float(h), 6), round(float(v), 6)) for h, v in np.asarray(sc.get_offsets())}


# --------------------------------------------------------------------------------------------
# map
# --------------------------------------------------------------------------------------------


def test_map_artists_and_one_marker_per_reachable_row():
    df = sweep_rows()
    fig = plots.plot_map(df, mu=0.7)
    assert isinstance(fig.canvas, FigureCanvasAgg)
    reach = df[df.status == "reachable"]
    (sc,) = by_gid(fig, "reachable:mu=0.7")
    assert len(sc.get_offsets()) == len(reach) > 10
    # top view: horizontal Y, vertical X
    assert offsets(sc) == {(round(y, 6), round(x, 6)) for x, y in zip(reach.x_m, reach.y_m)}
    # one Z level: the colours are the row values themselves
    got = dict(zip(map(tuple, np.round(np.asarray(sc.get_offsets()), 6)), sc.get_array()))
    for x, y, e in zip(reach.x_m, reach.y_m, reach.winch_energy_J):
        assert got[(round(y, 6), round(x, 6))] == pytest.approx(e)
    # faint markers: one collection per status, one marker per row
    for st in ("solver_failed", "unreachable", "error", "excluded"):
        (faint,) = by_gid(fig, f"{st}:mu=0.7")
        assert len(faint.get_offsets()) == (df.status == st).sum() > 0
    # anchor, p0, wall
    (anchor,) = by_gid(fig, "anchor")
    assert anchor.get_marker() == "*" and list(anchor.get_xydata()[0]) == [0.0, 0.0]
    (p0,) = by_gid(fig, "p0")
    assert tuple(p0.get_xydata()[0]) == (P0[1], P0[0])
    (wall,) = by_gid(fig, "wall")
    assert set(wall.get_ydata()) == {0.0}
    # colour bar with its label and unit
    (cb,) = [ax for ax in fig.axes if ax.get_gid() == "colorbar"]
    assert cb.get_xlabel() == "winch energy [J], log scale"   # energies: log by default, said on the bar
    assert "lowest over Z" in fig.get_suptitle()


def test_friction_boundary_is_n_plus_minus_mu_t_from_p0():
    for mu in (0.3, 0.7):
        fig = plots.plot_map(sweep_rows(mus=(mu,)), mu=mu)
        (line,) = by_gid(fig, "friction_boundary")
        assert isinstance(line, Line2D) and line.get_color() == "red"
        h, v = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
        assert (h[1], v[1]) == (P0[1], P0[0])  # drawn from p0
        for i, sign in ((0, 1.0), (2, -1.0)):
            dy, dx = h[i] - h[1], v[i] - v[1]
            assert dx > 0  # out of the wall, along n
            assert dy / dx == pytest.approx(sign * mu)  # n + sign mu t with n = +X, t = +Y


def test_friction_boundary_follows_a_slanted_lift_off_frame():
    # lift-off from the pillar's flank: n has a Z part and points away from the cone axis
    n = np.array([0.6, 0.78, 0.17])
    n /= np.linalg.norm(n)
    t = np.cross([0.0, 0.0, 1.0], n)
    t /= np.linalg.norm(t)
    df = sweep_rows()
    df["normal"] = [list(n)] * len(df)
    df["tangent"] = [list(t)] * len(df)
    (line,) = by_gid(plots.plot_map(df), "friction_boundary")
    h, v = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    for i, sign in ((0, 1.0), (2, -1.0)):
        d = n + sign * 0.7 * t
        expect = np.array([d[1], d[0]]) / math.hypot(d[0], d[1])
        got = np.array([h[i] - h[1], v[i] - v[1]])
        assert got / np.linalg.norm(got) == pytest.approx(expect)


def test_several_z_levels_are_combined_by_the_lowest_value():
    zs = (-10.0, -14.0, -18.0)
    df = sweep_rows(zs=zs)
    reach = df[df.status == "reachable"]
    expect = reach.groupby(["x_m", "y_m"])["winch_energy_J"].min()
    assert len(reach) > len(expect) > 10  # several levels do project onto one point
    fig = plots.plot_map(df)
    (sc,) = by_gid(fig, "reachable:mu=0.7")
    assert len(sc.get_offsets()) == len(expect)
    got = dict(zip(map(tuple, np.round(np.asarray(sc.get_offsets()), 6)), sc.get_array()))
    for (x, y), e in expect.items():
        assert got[(round(y, 6), round(x, 6))] == pytest.approx(e)
    assert "lowest over Z (−18…−10 m, 3 levels)" in fig.get_suptitle()
    # a point reachable at any Z is one reachable marker, never also a faint one
    faint = set().union(*(offsets(s) for s in gid_startswith(fig, "unreachable") + gid_startswith(fig, "solver_failed")
                          + gid_startswith(fig, "error") + gid_startswith(fig, "excluded")))
    assert not faint & offsets(sc)
    assert len(faint) + len(expect) == df.groupby(["x_m", "y_m"]).ngroups
    # another aggregate, another title
    fig = plots.plot_map(df, combine="max")
    (sc,) = by_gid(fig, "reachable:mu=0.7")
    assert sorted(sc.get_array()) == pytest.approx(sorted(reach.groupby(["x_m", "y_m"])["winch_energy_J"].max()))
    assert "highest over Z" in fig.get_suptitle()


def test_combine_points_keeps_the_best_status_of_a_point():
    df = pd.DataFrame(dict(mu=0.7, x_m=[1.0, 1.0, 1.0, 2.0, 2.0, 3.0], y_m=0.5, z_m=[-9.0, -10.0, -11.0, -9.0, -10.0, -9.0],
                           status=["unreachable", "reachable", "excluded", "unreachable", "solver_failed", "excluded"],
                           winch_energy_J=[math.nan, 42.0, math.nan, math.nan, math.nan, math.nan],
                           miss_distance_m=[0.7, 0.0, math.nan, 0.4, 0.2, math.nan]))
    pts = plots.combine_points(df).set_index("x_m")
    assert list(pts.status) == ["reachable", "unreachable", "excluded"]
    assert list(pts.n_rows) == [3, 2, 1] and list(pts.n_reachable) == [1, 0, 0]
    assert pts.value[1.0] == 42.0 and np.isnan(pts.value[2.0])
    miss = plots.combine_points(df, color="miss_distance_m").set_index("x_m")
    assert np.isnan(miss.value[1.0])  # reachable: not coloured by a miss
    assert miss.value[2.0] == pytest.approx(0.2)  # the closest miss over Z


def test_small_multiples_share_axes_and_one_colour_scale():
    df = sweep_rows(mus=(0.4, 0.7, 1.0), zs=(-10.0, -16.0))
    fig = plots.plot_map(df)
    scs = [by_gid(fig, f"reachable:mu={m:g}")[0] for m in (0.4, 0.7, 1.0)]
    assert len({id(s.axes) for s in scs}) == 3
    assert len([ax for ax in fig.axes if ax.get_gid() == "colorbar"]) == 1
    allv = np.concatenate([s.get_array() for s in scs])
    for s in scs:
        assert (s.norm.vmin, s.norm.vmax) == pytest.approx((allv.min(), allv.max()))
    assert scs[0].axes.get_shared_x_axes().joined(scs[0].axes, scs[2].axes)
    assert [s.axes.get_title().split("\n")[0] for s in scs] == ["μ = 0.4", "μ = 0.7", "μ = 1"]
    # more friction, more reachable points on this synthetic wedge
    assert len(scs[0].get_offsets()) < len(scs[1].get_offsets()) < len(scs[2].get_offsets())
    assert len(gid_startswith(fig, "friction_boundary")) == 3


def test_overlay_draws_smooth_frontiers_coloured_by_mu_with_a_colour_bar():
    reach = {0.5: {(XS[2], 0.0)}, 0.7: {(XS[2], 0.0), (XS[2], DY)}, 0.9: {(XS[2], 0.0), (XS[2], DY), (XS[3], 0.0)}}
    df = sweep_rows(mus=(0.5, 0.7, 0.9), reach=lambda mu, x, y, z: (x, y) in reach[mu])
    fig = plots.plot_map(df, overlay=True)
    for mu, cells in reach.items():
        lines = by_gid(fig, f"outline:mu={mu:g}")
        assert len(lines) == 1 and isinstance(lines[0], Line2D)
        yx = np.column_stack([lines[0].get_xdata(), lines[0].get_ydata()])
        assert len(yx) > 12                        # a smooth curve, not the four sides of a cell
        assert np.allclose(yx[0], yx[-1])          # closed: the region lies inside the grid
        path = lines[0].get_path()
        for x, y in cells:                        # every reachable point inside its frontier,
            assert path.contains_point((y, x))
        for x, y in ((XS[0], 0.0), (XS[5], 0.0), (XS[2], -3 * DY)):  # far points outside
            assert not path.contains_point((y, x))
    # one colour per mu, the same on the colour bar, whose ticks carry the areas
    (cb,) = [ax for ax in fig.axes if ax.get_gid() == "colorbar"]
    labels = [t.get_text() for t in cb.get_yticklabels()]
    assert labels == [f"0.5: {DX * DY:.3g} m²", f"0.7: {2 * DX * DY:.3g} m²", f"0.9: {3 * DX * DY:.3g} m²"]
    colours = [by_gid(fig, f"outline:mu={m:g}")[0].get_color() for m in (0.5, 0.7, 0.9)]
    assert len({tuple(np.round(c, 3)) for c in colours}) == 3
    # no legend entry per mu, and friction boundaries for the smallest and the largest mu only
    assert not any("μ = 0.7" in t.get_text() for t in fig.legends[0].texts)
    assert len(gid_startswith(fig, "friction_boundary")) == 2
    assert by_gid(fig, "friction_boundary:mu=0.5") and by_gid(fig, "friction_boundary:mu=0.9")


def test_cell_outline_of_the_reachable_points():
    reach = {0.5: {(XS[2], 0.0)}, 0.9: {(XS[2], 0.0), (XS[2], DY)}}
    df = sweep_rows(mus=(0.5, 0.9), reach=lambda mu, x, y, z: (x, y) in reach[mu])
    pts = plots.combine_points(df, ("x_m", "y_m"))
    for mu, n_segments, perimeter in ((0.5, 4, 2 * (DX + DY)), (0.9, 6, 2 * (DX + 2 * DY))):
        segs = plots.reachable_outline(pts[pts["mu"] == mu], df["x_m"], df["y_m"])
        assert len(segs) == n_segments
        assert sum(np.linalg.norm(s[1] - s[0]) for s in segs) == pytest.approx(perimeter)
    # the single cell of mu = 0.5 is centred on its grid point
    corners = np.concatenate(plots.reachable_outline(pts[pts["mu"] == 0.5], df["x_m"], df["y_m"]))
    assert corners.mean(axis=0) == pytest.approx([0.0, XS[2]])


def test_miss_distance_colours_the_targets_not_reached():
    df = sweep_rows(zs=(-10.0, -14.0))
    fig = plots.plot_map(df, color="miss_distance_m")
    pts = plots.combine_points(df, color="miss_distance_m")
    missed = gid_startswith(fig, "missed:")
    assert sum(len(s.get_offsets()) for s in missed) == pts.status.isin(["solver_failed", "unreachable", "error"]).sum() > 0
    got = np.sort(np.concatenate([s.get_array() for s in missed]))
    want = np.sort(pts[pts.status.isin(["solver_failed", "unreachable", "error"])].value.to_numpy())
    assert list(got) == pytest.approx(list(want))
    (reach,) = by_gid(fig, "reachable:mu=0.7")
    assert reach.get_array() is None  # plain markers, not on the colour scale
    assert len(reach.get_offsets()) == (pts.status == "reachable").sum()
    (cb,) = [ax for ax in fig.axes if ax.get_gid() == "colorbar"]
    assert cb.get_xlabel() == "miss distance [m]"
    (reach,) = by_gid(plots.plot_map(df, color="kf_J", log=True), "reachable:mu=0.7")
    assert type(reach.norm).__name__ == "LogNorm"


def test_obstacle_section_is_drawn_when_the_scene_is_given():
    df = sweep_rows(zs=(-12.0, -20.0))
    assert not gid_startswith(plots.plot_map(df), "obstacle:")
    (patch,) = by_gid(plots.plot_map(df, scene=Scene(obstacles=(HalfCone(),))), "obstacle:pillar")
    xy = patch.get_xy()  # (Y, X): the half disc at the lowest Z, radius k * 20 m about Y = 1.5
    r = np.hypot(xy[:, 0] - 1.5, xy[:, 1])
    assert r == pytest.approx(np.full(len(r), 0.1411 * 20.0))
    assert xy[:, 1].min() >= -1e-12


# --------------------------------------------------------------------------------------------
# side view, slices
# --------------------------------------------------------------------------------------------


def test_side_view_combines_over_x():
    df = sweep_rows(zs=(-10.0, -14.0, -18.0))
    fig = plots.plot_side(df, scene=Scene(obstacles=(HalfCone(),)))
    reach = df[df.status == "reachable"]
    expect = reach.groupby(["y_m", "z_m"])["winch_energy_J"].min()
    (sc,) = by_gid(fig, "reachable:mu=0.7")
    assert offsets(sc) == {(round(y, 6), round(z, 6)) for y, z in expect.index}
    got = dict(zip(map(tuple, np.round(np.asarray(sc.get_offsets()), 6)), sc.get_array()))
    for (y, z), e in expect.items():
        assert got[(round(y, 6), round(z, 6))] == pytest.approx(e)
    assert "lowest over X" in fig.get_suptitle()
    assert by_gid(fig, "obstacle:pillar") and by_gid(fig, "anchor") and by_gid(fig, "p0")
    ax = sc.axes
    assert ax.get_aspect() == 1.0 and ax.get_ylim()[0] < ax.get_ylim()[1]  # Z up


def test_slices_one_panel_per_z_band():
    zs = (-9.0, -11.0, -13.0, -15.0)
    df = sweep_rows(mus=(0.5, 0.8), zs=zs)
    assert plots.z_bands(zs, 2) == [[-9.0, -11.0], [-13.0, -15.0]]
    with pytest.raises(InputError) as exc:
        plots.plot_slices(df)
    assert exc.value.field == "--mu"
    fig = plots.plot_slices(df, mu=0.8, bands=2)
    scs = gid_startswith(fig, "reachable:")
    assert len(scs) == 2
    rows = df[(df.mu == 0.8) & (df.status == "reachable")]
    for sc, band in zip(scs, ([-9.0, -11.0], [-13.0, -15.0])):
        sub = rows[rows.z_m.isin(band)]
        assert len(sc.get_offsets()) == sub.groupby(["x_m", "y_m"]).ngroups
        assert sc.axes.get_title().startswith(f"Z ∈ [{band[1]:g}".replace("-", "−"))
    assert len(plots.plot_slices(df, mu=0.5).axes) == 4 + 1  # default: one band per level (+ colour bar)


# --------------------------------------------------------------------------------------------
# friction study
# --------------------------------------------------------------------------------------------


def test_grid_widths_are_voronoi_cells():
    assert plots.grid_widths([0.0, 1.0, 3.0, 1.0]) == {0.0: 1.0, 1.0: 1.5, 3.0: 2.0}
    assert np.isnan(plots.grid_widths([2.0])[2.0])


def test_friction_summary_counts_share_area_and_energy():
    zs = (-10.0, -14.0)
    df = sweep_rows(mus=(0.3, 0.6, 0.9), zs=zs)
    s = plots.friction_summary(df).set_index("mu")
    for mu in (0.3, 0.6, 0.9):
        rows = df[df.mu == mu]
        reach = rows[rows.status == "reachable"]
        cells = reach.groupby(["x_m", "y_m"]).ngroups
        assert s.targets[mu] == len(rows)
        assert s.admissible[mu] == (rows.status != "excluded").sum()
        assert s.reachable_share[mu] == pytest.approx(len(reach) / s.admissible[mu])
        assert s.reachable_cells[mu] == cells
        assert s.reachable_area_m2[mu] == pytest.approx(cells * DX * DY)  # uniform grid
        assert s.median_winch_energy_J[mu] == pytest.approx(reach.winch_energy_J.median())
    assert s.reachable_area_m2.is_monotonic_increasing
    md = plots.summary_markdown(s.reset_index())
    assert md.count("\n|") == 1 + 3 and f"| {s.reachable_area_m2[0.6]:.3g} |" in md
    fig = plots.plot_friction(s.reset_index())
    (share,) = by_gid(fig, "share")
    assert list(share.get_ydata()) == pytest.approx(list(100.0 * s.reachable_share))
    (area,) = by_gid(fig, "area")
    assert list(area.get_xdata()) == [0.3, 0.6, 0.9]


# --------------------------------------------------------------------------------------------
# files: formats, determinism, bad input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("ext,magic", [("png", b"\x89PNG"), ("pdf", b"%PDF"), ("svg", b"<?xml")])
def test_same_data_same_bytes(tmp_path, ext, magic):
    df = sweep_rows(zs=(-10.0, -14.0))
    a = plots.save_figure(plots.plot_map(df, scene=Scene(obstacles=(HalfCone(),))), tmp_path / f"a.{ext}")
    b = plots.save_figure(plots.plot_map(df.sample(frac=1.0, random_state=3), scene=Scene(obstacles=(HalfCone(),))),
                          tmp_path / f"b.{ext}")
    assert a.read_bytes()[:len(magic)] == magic
    assert len(a.read_bytes()) > 5000
    assert a.read_bytes() == b.read_bytes()  # row order does not matter either
    # ... and the comparison does see a change of one value
    df2 = df.copy()
    i = df2.index[df2.status == "reachable"][0]
    df2.loc[i, "winch_energy_J"] += 25.0
    c = plots.save_figure(plots.plot_map(df2, scene=Scene(obstacles=(HalfCone(),))), tmp_path / f"c.{ext}")
    assert c.read_bytes() != a.read_bytes()


def test_bad_input_raises_input_error(tmp_path):
    df = sweep_rows()
    cases = [
        (lambda: plots.plot_map(df, color="bogus_J"), "--color"),
        (lambda: plots.plot_map(df, mu=0.35), "--mu"),
        (lambda: plots.plot_map(df, combine="sum"), "--combine"),
        (lambda: plots.plot_map(df.drop(columns=["z_m"])), "results"),
        (lambda: plots.plot_map(df.iloc[0:0]), "results"),
        (lambda: plots.plot_map(df.assign(status="maybe")), "status"),
        (lambda: plots.plot_slices(df, bands=0), "--bands"),
        (lambda: plots.plot_map(df.assign(fut_N=np.where(df.status == "reachable", -5.0, np.nan)), color="fut_N",
                                log=True), "--log"),
        (lambda: plots.save_figure(plots.plot_friction(plots.friction_summary(df)), tmp_path / "f.jpg"), "-o"),
        (lambda: plots.plot_jump({"p0_m": [0, 0, -1]}), "plan"),
    ]
    for call, field in cases:
        with pytest.raises(InputError) as exc:
            call()
        assert exc.value.field == field
    with pytest.raises(InputError) as exc:
        plots.plot_map(df, mu=0.35)
    assert "0.7" in exc.value.allowed


def test_no_pyplot_state():
    code = ("import sys, clio_reach.report.plots, clio_reach.cli.plot; "
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


# --------------------------------------------------------------------------------------------
# one jump
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pillar_plan():
    from clio_reach.jump.ocp import OCPSettings
    from clio_reach.jump.planner import Planner

    scene = Scene(obstacles=(HalfCone(),))
    plan = Planner(scene, settings=OCPSettings(n_intervals=12)).plan([0.24, 0.0, -8.0], [2.0, 0.5, -14.0], 0.7)
    assert plan.verified, plan.reason
    return scene, plan.as_dict()


def test_jump_figure_path_force_and_validation(pillar_plan):
    scene, plan = pillar_plan
    fig = plots.plot_jump(plan, scene=scene)
    for gid in ("planned_path", "replay_path", "anchor", "p0", "pf", "friction_wedge", "obstacle:pillar", "wall"):
        assert by_gid(fig, gid), gid
    (fr,) = by_gid(fig, "fr")
    values, edges, _ = fr.get_data()
    assert list(values) == plan["fr_N"]
    assert edges == pytest.approx(np.linspace(0.0, plan["tf_s"], len(plan["fr_N"]) + 1))
    # the validation error of a verified plan is small, and zero at lift-off
    t, e = plots.validation_error(plan, plots.replay_for_plot(plan, scene)[0])
    assert t[0] == 0.0 and np.linalg.norm(e[0]) < 1e-12
    assert len(t) == len(plan["path_t_s"])
    assert np.linalg.norm(e, axis=1).max() < 0.01
    (norm_line,) = by_gid(fig, "error_norm")
    assert len(norm_line.get_xdata()) == len(t)
    legend = " ".join(t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts)
    assert "friction wedge n ± μt (μ = 0.7)" in legend


def test_validation_error_sees_a_plan_that_does_not_match_its_replay(pillar_plan):
    scene, plan = pillar_plan
    bad = dict(plan, fr_N=[f - 30.0 if f > -170.0 else f for f in plan["fr_N"]])
    t, e = plots.validation_error(bad, plots.replay_for_plot(bad, scene)[0])
    assert np.linalg.norm(e, axis=1).max() > 0.1


def test_jump_scene_must_match_the_plan(pillar_plan):
    _, plan = pillar_plan
    with pytest.raises(InputError) as exc:
        plots.plot_jump(plan, scene=Scene())  # the plan has a threshold for the pillar too
    assert exc.value.field == "--config"
    fig = plots.plot_jump(plan)  # no scene: the wall only, and the title says so
    assert not gid_startswith(fig, "obstacle:")
    assert "no scene" in fig.axes[0].get_title()


# --------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------

PILLAR_TOML = """
name = "plot-test"
[[scene.obstacles]]
kind = "half_cone"
name = "pillar"
apex_m = [0.0, 1.5, 0.0]
radius_per_depth = 0.1411
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.5, 0.9]
"""


def run(args):
    """The ``plot`` group under the project's main group (which reports InputError)."""
    from clio_reach.cli import Main

    return CliRunner().invoke(Main(name="clio-reach", commands={"plot": cli_plot.plot}), ["plot", *args])


@pytest.fixture
def fake_store(monkeypatch, tmp_path):
    """The CLI on a synthetic sweep, without the Parquet store."""
    df = sweep_rows(mus=(0.5, 0.9), zs=(-10.0, -14.0))
    results = tmp_path / "paper"
    results.mkdir()
    monkeypatch.setattr(cli_plot, "load_dataset", lambda path: df)
    from clio_reach.config import load_config_text

    monkeypatch.setattr(cli_plot, "dataset_config", lambda path, config: load_config_text(PILLAR_TOML))
    return results, df


def test_cli_map_side_slices_write_files(fake_store, tmp_path):
    results, _ = fake_store
    for args, out in ((["map", "--mu", "0.9"], "m.svg"), (["map", "--mu", "0.5,0.9", "--overlay"], "o.pdf"),
                      (["map", "--color", "miss_distance_m", "--mu", "0.5"], "x.png"),
                      (["side", "--mu", "0.5", "--mu", "0.9"], "s.png"), (["slices", "--mu", "0.9"], "z.png")):
        res = run(args + [str(results), "-o", str(tmp_path / out)])
        assert res.exit_code == 0, res.output
        assert (tmp_path / out).stat().st_size > 5000
        assert f"wrote {tmp_path / out}" in res.output


def test_cli_friction_writes_figure_csv_and_markdown(fake_store, tmp_path):
    results, df = fake_store
    res = run(["friction", str(results), "-o", str(tmp_path / "fig" / "friction.png")])
    assert res.exit_code == 0, res.output
    csv = pd.read_csv(tmp_path / "fig" / "friction.csv")
    want = plots.friction_summary(df)
    assert list(csv.mu) == [0.5, 0.9]
    assert csv.reachable_area_m2.to_numpy() == pytest.approx(want.reachable_area_m2.to_numpy(), rel=1e-5)
    assert csv.reachable.tolist() == want.reachable.tolist()
    assert "reachable area [m²]" in (tmp_path / "fig" / "friction.md").read_text(encoding="utf-8")
    assert (tmp_path / "fig" / "friction.png").stat().st_size > 5000


def test_cli_on_a_stored_sweep_draws_the_scene_of_its_config(tmp_path):
    from clio_reach.config import load_config_text
    from clio_reach.sweeps.store import SweepStore

    h = load_config_text(PILLAR_TOML).result_hash()
    df = sweep_rows(mus=(0.5, 0.9), zs=(-10.0, -14.0)).assign(config_hash=h)
    root = tmp_path / "plot-test"
    with SweepStore(root, h, PILLAR_TOML, "plot-test").lock() as store:
        store.append(df.to_dict("records"))
    stored = cli_plot.load_dataset(root)
    assert len(stored) == len(df)
    assert cli_plot.dataset_scene(root, None).obstacles == (HalfCone(),)
    res = run(["map", str(root), "--mu", "0.9", "-o", str(tmp_path / "map.png")])
    assert res.exit_code == 0, res.output
    ref = plots.save_figure(plots.plot_map(df, mu=0.9, scene=Scene(obstacles=(HalfCone(),))), tmp_path / "ref.png")
    assert (tmp_path / "map.png").read_bytes() == ref.read_bytes()  # same data, scene from the stored config


def test_cli_jump(pillar_plan, tmp_path):
    _, plan = pillar_plan
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan))
    (tmp_path / "pillar.toml").write_text(PILLAR_TOML)
    res = run(["jump", str(path), "--config", str(tmp_path / "pillar.toml"), "-o", str(tmp_path / "jump.png")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "jump.png").stat().st_size > 10000
    res = run(["jump", str(path), "-o", str(tmp_path / "bare.png")])  # no config: wall only
    assert res.exit_code == 0, res.output
    assert (tmp_path / "bare.png").read_bytes() != (tmp_path / "jump.png").read_bytes()


def test_cli_bad_input_exits_2_with_the_message(fake_store, tmp_path):
    results, _ = fake_store
    cases = [
        (["map", str(results), "--mu", "0.33"], "--mu: got 0.33"),
        (["map", str(results), "--mu", "abc"], "--mu: got 'abc'"),
        (["map", str(results), "--color", "nope"], "Invalid value for '--color': 'nope' is not one of"),  # a click.Choice
        (["map", str(results), "-o", str(tmp_path / "m.gif")], "-o: got"),
        (["slices", str(results)], "one friction coefficient"),
        (["jump", str(tmp_path / "missing.json")], "PLAN.json: got"),
    ]
    for args, msg in cases:
        res = run(args)
        assert res.exit_code == 2, (args, res.output)
        assert msg in res.output, (args, res.output)
    (tmp_path / "bad.json").write_text("{not json")
    res = run(["jump", str(tmp_path / "bad.json")])
    assert res.exit_code == 2 and "a JSON plan" in res.output


def test_cli_missing_results_directory(tmp_path):
    res = run(["map", str(tmp_path / "nothing"), "-o", str(tmp_path / "m.png")])
    assert res.exit_code == 2
    assert "PATH: got" in res.output and not (tmp_path / "m.png").exists()
