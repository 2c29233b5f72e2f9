"""What the region figures must show, on synthetic sweeps: where the grid cuts the region off
(clio_reach.sweeps.grid_edges and the maps' marks), the crop, the log energy scale, anchor and p0 apart,
another sweep's frontier, the friction study's fixed-set energy and cone area, the miss-distance
map, the friction-threshold map, the reachable volume and the jump figure's panels."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import LogNorm, Normalize

from clio_reach.report import plots
from clio_reach.errors import InputError
from clio_reach.sweeps.grid_edges import edge_warning, touched_faces
from clio_reach.report.plot_fields import MISS_LEVELS_M, mu_threshold, plot_miss, plot_mu_threshold
from clio_reach.report.plot_study import common_energy, cone_area_m2
from clio_reach.report.plot_volume import plot_volume
from tests.test_plots import DX, DY, P0, XS, YS, by_gid, fake_store, gid_startswith, pillar_plan, run, sweep_rows  # noqa: F401


def _colorbar(fig):
    (cb,) = [ax for ax in fig.axes if ax.get_gid() == "colorbar"]
    return cb


# --- where the grid cuts the region off ------------------------------------------------------------


def test_touched_faces_names_the_grid_faces_with_reachable_targets():
    # mu = 0.9 reaches the largest X and the lowest Z; mu = 0.3 closes inside the grid
    df = sweep_rows(mus=(0.3, 0.9), zs=(-10.0, -12.0, -14.0),
                    reach=lambda mu, x, y, z: (mu > 0.5 and x >= XS[3] and abs(y) <= 0.5 and z <= -12.0)
                    or (x == XS[2] and y == 0.0 and z == -12.0))
    faces = touched_faces(df)
    assert faces[0.3] == []
    got = {f.name: f for f in faces[0.9]}
    assert set(got) == {"x_max", "z_min"}
    assert got["x_max"].at_m == XS[-1] and got["x_max"].reachable == 5 * 2   # 5 Y lines x 2 Z levels
    assert got["z_min"].at_m == -14.0 and got["x_max"].extendable and got["z_min"].extendable
    line = edge_warning(df)
    assert line.startswith("warning:") and "X = 2.262 m (mu = 0.9)" in line and "Z = -14 m (mu = 0.9)" in line
    assert "lower bounds" in line
    assert line.endswith("(one grid step more: sweep.grid x_m up to 2.639, z_m from -16)")
    assert got["x_max"].beyond_m == pytest.approx(XS[-1] + DX) and got["z_min"].beyond_m == -16.0
    assert edge_warning(df[df["mu"] == 0.3]) is None


def test_the_wall_side_and_the_mirror_plane_are_not_cuts():
    # reachable on the smallest X (next to the wall: the grid cannot grow beyond X = 0) and on
    # Y = 0 of a half grid (the mirror plane)
    df = sweep_rows(ys=tuple(y for y in YS if y >= 0.0),
                    reach=lambda mu, x, y, z: x == XS[0] and y <= 0.5)
    faces = {f.name: f for f in touched_faces(df)[0.7]}
    assert "y_min" not in faces
    assert not faces["x_min"].extendable
    assert edge_warning(df) is None


def test_map_marks_the_reachable_points_on_the_grid_edge_and_says_where():
    df = sweep_rows(zs=(-10.0, -12.0), reach=lambda mu, x, y, z: abs(y) <= 0.5 and x >= XS[2])
    fig = plots.plot_map(df, mu=0.7)
    (ring,) = by_gid(fig, "grid_edge_points:mu=0.7")
    ys_on_edge = sorted(round(float(h), 6) for h, _ in ring.get_offsets())
    assert ys_on_edge == [-0.5, -0.25, 0.0, 0.25, 0.5]
    assert {round(float(v), 6) for _, v in ring.get_offsets()} == {XS[-1]}
    (edge,) = by_gid(fig, "grid_edge")
    assert max(edge.get_ydata()) == XS[-1] and min(edge.get_xdata()) == YS[0]
    ax = ring.axes
    assert "cut off by the grid at X = 2.262 m, Z = −12, −10 m" in ax.get_title()
    # the whole tried grid (no marker cut in half at the panel's edge), not only the reachable points
    lo, hi = ax.get_xlim()
    assert lo < min(YS) and hi > max(YS)
    # a region inside the grid: no marks, no note
    closed = plots.plot_map(sweep_rows(reach=lambda mu, x, y, z: x == XS[2] and y == 0.0))
    assert not gid_startswith(closed, "grid_edge_points") and "cut off" not in closed.axes[0].get_title()


def _overlaps(a, b) -> bool:
    """Whether two display boxes share more than a pixel's sliver (touching is fine)."""
    return min(a.x1, b.x1) - max(a.x0, b.x0) > 1.0 and min(a.y1, b.y1) - max(a.y0, b.y0) > 1.0


def _assert_titles_clear(fig):
    """Every panel title lies inside the figure and meets no panel (axes box, tick labels, axis
    labels), no other title, the legend, the colour bar or the figure's title."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    page = fig.bbox
    panels = [ax for ax in fig.axes if ax.get_visible()]
    titles = [ax.title for ax in panels if ax.get_title()]
    assert titles
    others = [fig.legends[0].get_window_extent(r)] + ([fig._suptitle.get_window_extent(r)] if fig._suptitle else [])
    for ax in panels:
        others += [ax.get_window_extent(r), ax.xaxis.get_tightbbox(r), ax.yaxis.get_tightbbox(r)]
    others = [b for b in others if b is not None and b.width > 0]
    for t in titles:
        b = t.get_window_extent(r)
        assert page.x0 - 1 <= b.x0 and b.x1 <= page.x1 + 1 and b.y1 <= page.y1 + 1, (t.get_text(), b, page)
        for o in others + [u.get_window_extent(r) for u in titles if u is not t]:
            assert not _overlaps(b, o), (t.get_text(), b, o)
    for ax in panels:  # the axis labels (and a colour bar's) stay on the page too
        for label in (ax.yaxis.label, ax.xaxis.label):
            if label.get_text():
                b = label.get_window_extent(r)
                assert page.x0 - 1 <= b.x0 and b.x1 <= page.x1 + 1 and page.y0 - 1 <= b.y0 and b.y1 <= page.y1 + 1, \
                    (label.get_text(), b, page)


def test_grown_maps_titles_clear_of_the_panels_and_the_legend():
    # a grown grid (sweep --grow) cut on every face: a long note under each panel's title; a region
    # 32 m wide and 1 m deep makes the equal-scale panels thin strips; the title, the vertical axis'
    # label and the next row met (four mu, 2 x 2 panels), and one panel's note ran off the figure
    wide = sweep_rows(mus=(0.3, 0.5, 0.7, 0.9), xs=(0.377, 0.754, 1.131), zs=(-12.0, -8.0),
                      ys=tuple(float(y) for y in range(-16, 17)), reach=lambda mu, x, y, z: True)
    _assert_titles_clear(plots.plot_map(wide))
    grown = sweep_rows(xs=tuple(round(DX * k, 3) for k in range(1, 8)), zs=(-22.0, -2.0),
                       ys=tuple(round(DY * k, 3) for k in range(-6, 7)), reach=lambda mu, x, y, z: x > 1.0)
    fig = plots.plot_map(grown)
    _assert_titles_clear(fig)
    assert "Y = −1.5, 1.5 m" in fig.axes[0].get_title() and "Z = −22 m" in fig.axes[0].get_title()
    _assert_titles_clear(plots.plot_slices(grown, bands=2))
    _assert_titles_clear(plots.plot_side(wide, mu=[0.3, 0.5]))
    _assert_titles_clear(plots.plot_map(wide, overlay=True))


def test_side_view_rings_the_reachable_targets_on_the_lowest_and_highest_z():
    df = sweep_rows(zs=(-10.0, -12.0, -14.0), reach=lambda mu, x, y, z: abs(y) <= 0.5 and x == XS[2])
    fig = plots.plot_side(df)
    (ring,) = by_gid(fig, "grid_edge_points:mu=0.7")
    assert {round(float(v), 6) for _, v in ring.get_offsets()} == {-14.0, -10.0}   # Z faces, in Y-Z
    assert "Z = −14, −10 m" in ring.axes.get_title()
    (edge,) = by_gid(fig, "grid_edge")
    assert (min(edge.get_ydata()), max(edge.get_ydata())) == (-14.0, -10.0)


# --- maps: scale, markers, another sweep's frontier --------------------------------------------------


def test_energies_are_coloured_on_a_log_scale_by_default_and_said_so():
    df = sweep_rows()
    (sc,) = by_gid(plots.plot_map(df), "reachable:mu=0.7")
    assert isinstance(sc.norm, LogNorm)
    assert _colorbar(plots.plot_map(df)).get_xlabel() == "winch energy [J], log scale"
    lin = plots.plot_map(df, log=False)
    (sc,) = by_gid(lin, "reachable:mu=0.7")
    assert type(sc.norm) is Normalize and _colorbar(lin).get_xlabel() == "winch energy [J]"
    (sc,) = by_gid(plots.plot_map(df, color="tf_s"), "reachable:mu=0.7")   # not an energy: linear
    assert type(sc.norm) is Normalize


def test_anchor_and_p0_markers_do_not_overlap():
    fig = plots.plot_map(sweep_rows())
    fig.canvas.draw()
    (anchor,) = by_gid(fig, "anchor")
    (p0,) = by_gid(fig, "p0")
    a = anchor.get_transform().transform(anchor.get_xydata()[0])
    b = p0.get_transform().transform(p0.get_xydata()[0])
    gap_pt = float(np.hypot(*(a - b))) * 72.0 / fig.dpi
    assert gap_pt >= 0.5 * (anchor.get_markersize() + p0.get_markersize())
    # the star is where the anchor is (on the wall line), not offset from it
    assert a == pytest.approx(anchor.axes.transData.transform((0.0, 0.0)))


def test_compare_draws_the_other_sweeps_frontier_on_each_panel():
    df = sweep_rows(mus=(0.5, 0.9))
    other = sweep_rows(mus=(0.5, 0.9), reach=lambda mu, x, y, z: abs(y) <= 0.25 and XS[1] <= x <= XS[3])
    fig = plots.plot_map(df, compare=other, compare_label="authors")
    for mu in (0.5, 0.9):
        (line,) = by_gid(fig, f"compare_frontier:mu={mu:g}")
        path = line.get_path()
        assert path.contains_point((0.0, XS[2])) and not path.contains_point((1.0, XS[2]))
    legend = [t.get_text() for t in fig.legends[0].texts]
    assert "frontier of authors (μ = 0.5)" in legend


# --- friction study ----------------------------------------------------------------------------------


def test_friction_energy_is_over_the_targets_reachable_at_every_mu():
    df = sweep_rows(mus=(0.3, 0.6, 0.9))
    ce = common_energy(df)
    common = df[(df.mu == 0.3) & (df.status == "reachable")]
    assert ce["n"].tolist() == [len(common)] * 3
    assert ce["median"].tolist() == pytest.approx([float(np.median(common.winch_energy_J))] * 3)
    assert (ce["q25"] <= ce["median"]).all() and (ce["median"] <= ce["q75"]).all()
    summary = plots.friction_summary(df)
    fig = plots.plot_friction(summary, df)
    (energy,) = by_gid(fig, "energy")
    assert list(energy.get_ydata()) == pytest.approx(ce["median"].tolist())
    assert by_gid(fig, "energy_spread")
    assert energy.axes.get_ylim()[0] == 0.0           # from zero: noise does not read as a trend
    assert f"the {len(common)} targets reachable at every μ" in energy.axes.get_title()
    (cone,) = by_gid(fig, "cone_area")
    assert list(cone.get_ydata()) == pytest.approx([cone_area_m2(df, m) for m in (0.3, 0.6, 0.9)])
    assert all("[" in ax.get_ylabel() for ax in fig.axes)   # every axis has its unit
    assert fig.axes[-1].get_xlabel() == "friction coefficient μ [-]"


def test_cone_area_counts_the_cells_inside_the_wedge():
    df = sweep_rows()
    # p0 = (0.24, 0, -8), n = +X, t = +Y: the wedge |Y| <= mu (X - 0.24)
    want = sum(DX * DY for x in XS for y in YS if abs(y) <= 0.7 * (x - P0[0]) + 1e-9)
    assert cone_area_m2(df, 0.7) == pytest.approx(want)
    assert cone_area_m2(df, 0.3) < cone_area_m2(df, 0.7)


# --- miss-distance and friction-threshold maps, volume ---------------------------------------------


def test_miss_map_has_the_iso_lines_the_frontier_and_a_colour_bar_in_metres():
    df = sweep_rows(zs=(-10.0, -14.0))
    fig = plot_miss(df, mu=0.7)
    (iso,) = by_gid(fig, "miss_isolines")
    assert list(iso.levels) == list(MISS_LEVELS_M) == [0.05, 0.10, 0.25, 0.50]
    assert by_gid(fig, "frontier") and by_gid(fig, "reachable_region") and by_gid(fig, "friction_boundary")
    assert _colorbar(fig).get_xlabel() == "miss distance of the best plan [m]"
    ax = iso.axes
    assert ax.get_xlabel() == "Y [m]" and ax.get_ylabel().startswith("X [m]")
    with pytest.raises(InputError):
        plot_miss(sweep_rows(mus=(0.5, 0.9)))   # one mu at a time


def test_mu_threshold_is_the_smallest_mu_that_reaches_a_point():
    df = sweep_rows(mus=(0.3, 0.6, 0.9), zs=(-10.0, -12.0))
    th = mu_threshold(df).set_index(["x_m", "y_m"])
    for (x, y), r in th.iterrows():
        hits = [m for m in (0.3, 0.6, 0.9) if ((df.mu == m) & (df.x_m == x) & (df.y_m == y)
                                                & (df.status == "reachable")).any()]
        assert (r.mu_min == hits[0]) if hits else math.isnan(r.mu_min)
    assert not th["non_monotone"].any()
    # a point lost again at a larger mu is flagged
    lost = df.index[(df.mu == 0.9) & (df.x_m == XS[2]) & (df.y_m == 0.0)]
    df.loc[lost, "status"] = "unreachable"
    assert mu_threshold(df).set_index(["x_m", "y_m"]).loc[(XS[2], 0.0), "non_monotone"]
    fig = plot_mu_threshold(df)
    cb = _colorbar(fig)
    assert [t.get_text() for t in cb.get_xticklabels()] == ["0.3", "0.6", "0.9"]
    assert cb.get_xlabel() == "friction threshold μ_min [-]"
    assert by_gid(fig, "mu_threshold") and by_gid(fig, "non_monotone")
    assert len(gid_startswith(fig, "friction_boundary")) == 2


def test_volume_has_one_voxel_per_reachable_target():
    df = sweep_rows(zs=(-10.0, -12.0, -14.0, -16.0))
    fig = plot_volume(df, mu=0.7)
    ax = next(a for a in fig.axes if a.get_gid() == "volume")
    assert f"{int((df.status == 'reachable').sum())} voxels" in ax.get_title()
    assert ax.get_xlabel() == "X [m]" and ax.get_ylabel() == "Y [m]" and ax.get_zlabel().startswith("Z [m]")
    assert _colorbar(fig).get_xlabel() == "winch energy [J], log scale"
    assert by_gid(fig, "anchor") and by_gid(fig, "p0")


def test_cli_new_plots_write_files(fake_store, tmp_path):
    results, _ = fake_store
    for args, out in ((["miss", "--mu", "0.9"], "miss.png"), (["mu-threshold"], "th.png"),
                      (["volume", "--mu", "0.5"], "v.png"), (["map", "--compare", str(results)], "c.png"),
                      (["map", "--linear", "--mu", "0.5"], "l.png")):
        res = run(args + [str(results), "-o", str(tmp_path / out)])
        assert res.exit_code == 0, res.output
        assert (tmp_path / out).stat().st_size > 5000


# --- the jump figure -----------------------------------------------------------------------------------


def test_jump_figure_rope_panel_error_unit_and_3d_axes(pillar_plan):
    scene, plan = pillar_plan
    fig = plots.plot_jump(plan, scene=scene)
    (l_line,) = by_gid(fig, "rope_l")
    (ld_line,) = by_gid(fig, "rope_l_dot")
    t, lr = np.asarray(l_line.get_xdata()), np.asarray(l_line.get_ydata())
    assert lr[0] == pytest.approx(np.linalg.norm(plan["p0_m"]), abs=1e-6)
    assert lr[-1] == pytest.approx(np.linalg.norm(plan["target_m"]), abs=0.02)
    # l_dot is the derivative of l
    assert np.asarray(ld_line.get_ydata())[1:-1] == pytest.approx(np.gradient(lr, t)[1:-1], abs=0.05)
    assert "l [m]" in l_line.axes.get_ylabel() and "[m/s]" in ld_line.axes.get_ylabel()
    (err,) = by_gid(fig, "error_norm")
    assert err.axes.get_yscale() == "log" and "[mm]" in err.axes.get_ylabel()
    ax3 = next(a for a in fig.axes if a.get_gid() == "trajectory")
    assert not ax3.computed_zorder
    (path,) = by_gid(fig, "planned_path")
    assert all(path.get_zorder() > o.get_zorder() for o in gid_startswith(fig, "obstacle:"))
    # Z is compressed here (a 6 m deep jump, 2 m wide): the label says by how much
    zl = ax3.get_zlabel()
    assert zl.startswith("Z [m]")
    z_span, xy_span = np.ptp(ax3.get_zlim()), max(np.ptp(ax3.get_xlim()), np.ptp(ax3.get_ylim()))
    assert ("compressed ×" in zl) == (z_span > 1.5 * xy_span * 1.05)
    if "compressed ×" in zl:
        assert float(zl.split("×")[1]) == pytest.approx(z_span / (1.5 * xy_span), abs=0.06)
    # no tick label at the bottom corner where X's upper end meets Y's lower end (they collided)
    (x0, x1), (y0, y1) = ax3.get_xlim(), ax3.get_ylim()
    xt, yt = ax3.xaxis.get_majorticklocs(), ax3.yaxis.get_majorticklocs()
    assert len(xt) >= 2 and len(yt) >= 2
    assert max(xt) < x1 - 0.1 * (x1 - x0) and min(yt) > y0 + 0.1 * (y1 - y0)
    assert all(x0 <= v <= x1 for v in xt) and all(y0 <= v <= y1 for v in yt)


def _last_sweep_line(tmp_path, name: str, toml: str) -> str:
    """The last output line of ``clio-reach sweep`` (one job, N = 12, mu = 0.7, p0 = (0.24, 0, -8) m)
    on a config of ``toml`` (its [sweep] options and grid table)."""
    from click.testing import CliRunner

    from clio_reach.cli import main

    cfg = tmp_path / f"{name}.toml"
    cfg.write_text(f'name = "{name}"\n[ocp]\nn_intervals = 12\n[jump]\np0_m = [0.24, 0.0, -8.0]\n'
                   f'[sweep]\nmu = [0.7]\n{toml}')
    res = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(tmp_path / name), "--no-progress",
                                    "--jobs", "1"])
    assert res.exit_code == 0, res.output
    return res.output.strip().splitlines()[-1]


def test_sweep_warns_in_its_last_line_when_the_region_touches_the_grid_edge(tmp_path):
    last = _last_sweep_line(tmp_path, "edge", "[sweep.grid]\nx_m = [0.754, 1.131]\ny_m = [0.0, 0.25]\nz_m = [-14.0, -13.0]\n")
    # every target of this small grid is reachable: the region goes on beyond every face, also
    # X = 0.754 m (the grid could grow one step, 0.377 m, towards the wall)
    assert last.startswith("warning: reachable targets lie on the grid's edge at X = 0.754 m"), last
    for face in ("X = 1.131 m", "Y = -0.25 m", "Y = 0.25 m", "Z = -14 m", "Z = -13 m", "lower bounds"):
        assert face in last, (face, last)
    # the fields to widen: the config's half grid Y >= 0 grows at its +Y end only (it said
    # "y_m from -0.5", a value the config's half axis cannot hold)
    assert last.endswith("(one grid step more: sweep.grid x_m from 0.377, x_m up to 1.508, "
                         "y_m up to 0.5 (mirrored to -Y), z_m from -15, z_m up to -12)"), last
    # targets on the (plane) wall: the axes are those of [sweep.surface_grid]; the rows alone
    # (one X line) look like a box grid's, the sweep passes its config's table
    last = _last_sweep_line(tmp_path, "edge-wall", 'mirror = "no"\n[sweep.surface_grid]\ny_m = [0.5, 1.0]\n'
                            'z_m = [-10.0, -9.0]\n')
    assert "(one grid step more: sweep.surface_grid z_m from -11, z_m up to -8" in last, last
    assert "sweep.grid " not in last, last


def test_grid_edge_warning_names_the_table_of_the_grid():
    from clio_reach.config import load_config
    from clio_reach.sweeps.grid_edges import grid_table

    assert grid_table(load_config("configs/rock-wall.toml")) == "sweep.surface_grid"
    assert grid_table(load_config("configs/one-vs-two-ropes.toml")) == "sweep.surface_grid"  # a plane wall
    assert grid_table(load_config("configs/paper.toml")) == "sweep.grid"
    # targets on a height map (X follows the rock, one X per (Y, Z)): known from the rows alone
    ys, zs = np.meshgrid([-1.0, 0.0, 1.0], [-12.0, -10.0, -8.0])
    ys, zs = ys.ravel(), zs.ravel()
    rock = pd.DataFrame({"mu": 0.7, "x_m": 0.24 + 0.1 * np.sin(3 * ys + zs), "y_m": ys, "z_m": zs,
                         "status": "reachable", "mirrored": False})
    assert edge_warning(rock).endswith("(one grid step more: sweep.surface_grid y_m from -2, y_m up to 2, "
                                       "z_m from -14, z_m up to -6)")
    plane = rock.assign(x_m=0.24)
    assert "(one grid step more: sweep.grid y_m" in edge_warning(plane)
    assert "(one grid step more: sweep.surface_grid y_m" in edge_warning(plane, "sweep.surface_grid")
