"""What a reviewer checks on every kind of figure, measured with the renderer's extents: every
anchor drawn inside its panel, legends inside the figure and off the panels (or, inside a
panel, off its data), tick labels that do not overlap, log colour bars with enough labels,
"μ" and never "mu" in the text."""

from __future__ import annotations

import re
from itertools import combinations

import numpy as np
import pandas as pd
import pytest
from matplotlib.text import Text

from clio_reach.physics.scene import HalfCone, Scene
from clio_reach.report import plots
from clio_reach.report.plot_volume import plot_volume
from tests.test_plots import P0, XS, YS, sweep_rows

TWO_ANCHORS = ((0.0, 0.0, 0.0), (0.0, 3.0, 0.0))


def _renderer(fig):
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def _shown(ax) -> bool:
    """Whether an axes shows its axes (a 3-D one keeps that in ``_axis3don``)."""
    return ax.get_visible() and (ax.axison or getattr(ax, "_axis3don", False))


def _axes_of(ax):
    return [ax.xaxis, ax.yaxis] + ([ax.zaxis] if hasattr(ax, "zaxis") else [])


def check_tick_labels_apart(fig) -> int:
    """No two tick labels of one axis overlap; returns how many labels were checked."""
    r = _renderer(fig)
    n = 0
    for ax in fig.axes:
        if not _shown(ax):
            continue
        for axis in _axes_of(ax):
            boxes = [t.get_window_extent(r) for t in axis.get_ticklabels() if t.get_visible() and t.get_text()]
            n += len(boxes)
            for a, b in combinations(boxes, 2):
                assert not a.overlaps(b), f"tick labels overlap on {ax.get_gid() or ax}: {a} / {b}"
    return n


def _panels(fig):
    """The axes that show data (not colour bars, not an axes that only holds a legend)."""
    return [ax for ax in fig.axes if _shown(ax) and ax.get_gid() != "colorbar"]


def check_legends_clear(fig) -> int:
    """Every legend lies inside the figure; a figure legend overlaps no panel and no title; a
    legend inside a panel covers none of its data points.  Returns the number of legends."""
    r = _renderer(fig)
    page = fig.bbox
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    titles = [ax.title for ax in fig.axes] + ([fig._suptitle] if fig._suptitle is not None else [])
    for lg in legends:
        e = lg.get_window_extent(r)
        assert e.x0 >= page.x0 - 1 and e.x1 <= page.x1 + 1 and e.y0 >= page.y0 - 1 and e.y1 <= page.y1 + 1, \
            f"legend {e} runs off the figure {page}"
        for t in titles:
            if t.get_text():
                assert not e.overlaps(t.get_window_extent(r)), f"legend over the title {t.get_text()!r}"
        owner = lg.axes if lg not in fig.legends else None
        for ax in _panels(fig):
            if owner is None:
                assert not e.overlaps(ax.bbox), f"figure legend over the panel {ax.get_gid()}"
            elif ax is owner:
                for line in ax.get_lines():
                    xy = line.get_transform().transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
                    xy = xy[np.all(np.isfinite(xy), axis=1)]
                    inside = (xy[:, 0] > e.x0) & (xy[:, 0] < e.x1) & (xy[:, 1] > e.y0) & (xy[:, 1] < e.y1)
                    assert not inside.any(), f"legend of {ax.get_gid()} over the data of {line.get_label()}"
    return len(legends)


def check_says_mu_as_symbol(fig) -> None:
    for t in fig.findobj(Text):
        assert not re.search(r"\bmu\b", t.get_text()), f"'mu' in {t.get_text()!r} (the figures say μ)"


def check_all(fig) -> None:
    assert check_tick_labels_apart(fig) > 0
    assert check_legends_clear(fig) >= 1
    check_says_mu_as_symbol(fig)


def _anchor_points_inside(fig, gid="anchor") -> list:
    """The display points of the anchor marker(s) that lie inside their panel."""
    r = _renderer(fig)
    del r
    points = []
    for ax in fig.axes:
        for line in ax.get_lines():
            if line.get_gid() == gid:
                xy = line.get_transform().transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
                points += [p for p in xy if ax.bbox.contains(*p)]
    return points


def two_rope_rows(mus=(0.7,), zs=(-12.0,)):
    return sweep_rows(mus=mus, zs=zs)


# --- the maps ------------------------------------------------------------------------------


def test_top_view_map_draws_every_anchor_the_whole_grid_and_a_clear_legend():
    df = two_rope_rows()
    fig = plots.plot_map(df, mu=0.7, scene=Scene(obstacles=(HalfCone(),)), anchors=TWO_ANCHORS)
    check_all(fig)
    assert len(_anchor_points_inside(fig)) == 2
    ax = next(a for a in fig.axes if a.get_gid() != "colorbar")
    lo, hi = sorted(ax.get_xlim())
    assert lo < min(YS) and hi > max(YS)   # the whole grid: no marker cut in half at the edge
    assert "top view" in fig._suptitle.get_text()
    # the friction cone's fill has its legend entry, and the legend says what the cone bounds
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("friction cone" in t and "push directions" in t for t in labels)


def test_log_colour_bars_get_at_least_four_labels_even_within_a_decade():
    df = sweep_rows()
    reach = df["status"] == "reachable"
    df.loc[reach, "winch_energy_J"] = np.linspace(150.0, 400.0, int(reach.sum()))
    for fig in (plots.plot_map(df, mu=0.7), plot_volume(sweep_rows(zs=(-10.0, -12.0)).assign(
            winch_energy_J=lambda d: np.where(d["status"] == "reachable", 150.0 + d["x_m"] * 100.0, np.nan)))):
        _renderer(fig)
        cb = next(a for a in fig.axes if a.get_gid() == "colorbar")
        shown = [t.get_text() for t in cb.xaxis.get_ticklabels() if t.get_text()]
        assert len(shown) >= 4, shown
        check_tick_labels_apart(fig)


def test_side_view_ends_at_the_targets_and_points_to_the_anchor_above():
    df = sweep_rows(zs=(-20.0, -16.0, -12.0))
    fig = plots.plot_side(df, mu=0.7, anchors=TWO_ANCHORS)
    check_all(fig)
    ax = next(a for a in fig.axes if a.get_gid() != "colorbar")
    assert max(ax.get_ylim()) < -6.0          # not up to the anchor at Z = 0: no metres of empty panel
    arrows = [ln for ln in ax.get_lines() if ln.get_gid() == "anchor_above"]
    assert len(arrows) == 1 and len(arrows[0].get_xdata()) == 2
    assert all("anchor above" in t.get_text() for t in fig.legends[0].get_texts() if "anchor" in t.get_text())


def test_slices_and_small_multiples_keep_their_labels_apart():
    df = sweep_rows(mus=(0.5, 0.9), zs=(-10.0, -14.0))
    for fig in (plots.plot_slices(df, mu=0.9), plots.plot_map(df), plots.plot_map(df, overlay=True,
                                                                                  anchors=TWO_ANCHORS)):
        check_all(fig)


def test_miss_map_draws_every_anchor():
    from clio_reach.report.plot_fields import plot_miss

    fig = plot_miss(sweep_rows(), mu=0.7, anchors=TWO_ANCHORS)
    check_all(fig)
    assert len(_anchor_points_inside(fig)) == 2


# --- the wall maps -------------------------------------------------------------------------


def wall_rows(xs=(0.24,)):
    """Targets on the plane wall: a (Y, Z) grid at the standoff (several X: a box grid)."""
    rows = []
    for x in xs:
        for y in np.arange(-3.0, 3.01, 0.5):
            for z in np.arange(-16.0, -3.9, 1.0):
                ok = abs(y) <= 0.1 * (-z) + 0.3 - 0.2 * (x - xs[0])
                rows.append(dict(mu=0.8, x_m=x, y_m=float(y), z_m=float(z), p0_m=[0.24, 0.0, -8.0],
                                 status="reachable" if ok else "unreachable",
                                 winch_energy_J=10.0 + abs(y) * 5 - z if ok else np.nan,
                                 miss_distance_m=0.0 if ok else 0.05 * abs(y), refine_level=0))
    return pd.DataFrame(rows)


def test_wall_map_draws_every_anchor_its_grid_cut_and_clear_colour_bars():
    from clio_reach.report.wall_maps import plot_wall

    fig = plot_wall(wall_rows(), Scene(), misses=True, anchors=TWO_ANCHORS)
    check_all(fig)
    assert len(_anchor_points_inside(fig)) == 2
    gids = {a.get_gid() for ax in fig.axes for a in ax.get_children()}
    assert {"outline", "grid_cut", "p0", "reachable", "missed"} <= gids   # Z = -16 m: reachable on the edge
    bars = [a for a in fig.axes if a.get_gid() == "colorbar"]
    assert len(bars) == 2
    r = _renderer(fig)
    widths = {round(b.get_window_extent(r).width) for b in bars}
    assert len(widths) == 1                                   # one width, under the map
    map_ax = next(a for a in fig.axes if a.get_gid() == "wall_front")
    assert all(b.get_window_extent(r).y1 <= map_ax.get_window_extent(r).y0 for b in bars)


def test_wall_map_of_a_box_grid_shows_the_layer_nearest_the_wall_and_says_so():
    from clio_reach.report.wall_maps import plot_wall

    df = wall_rows(xs=(0.5, 1.0, 1.5))
    fig = plot_wall(df, Scene())
    ax = next(a for a in fig.axes if a.get_gid() == "wall_front")
    assert "X = 0.5 m only: the layer nearest the wall, of 3" in ax.get_title()
    reach = next(c for c in ax.collections if c.get_gid() == "reachable")
    assert len(reach.get_offsets()) == int(((df["x_m"] == 0.5) & (df["status"] == "reachable")).sum())


def test_wall_3d_figure_labels_upright_legend_under_the_axes_every_anchor():
    from clio_reach.report.wall_maps import plot_wall_3d

    s = np.linspace(0.0, 1.0, 40)[:, None]
    path = (1 - s) * np.array([0.24, 0.0, -8.0]) + s * np.array([0.3, 1.5, -14.0]) + np.c_[0.8 * np.sin(np.pi * s),
                                                                                           0 * s, 0 * s]
    fig = plot_wall_3d(Scene(), path, (0.24, 0.0, -8.0), (0.3, 1.5, -14.0), anchors=TWO_ANCHORS, title="a jump")
    check_all(fig)
    ax = next(a for a in fig.axes if a.get_gid() == "wall_3d")
    assert ax.zaxis.label.get_rotation() == 90      # read upwards, never upside down
    anchor = next(ln for ln in ax.get_lines() if ln.get_gid() == "anchor")
    assert len(anchor.get_data_3d()[0]) == 2


# --- 3-D volume, the jump and the targets figure -------------------------------------------


def test_volume_draws_the_voxels_apart_every_anchor_and_a_clear_legend():
    df = sweep_rows(zs=(-10.0, -12.0, -14.0))
    fig = plot_volume(df, mu=0.7, anchors=TWO_ANCHORS)
    check_all(fig)
    ax = next(a for a in fig.axes if a.get_gid() == "volume")
    anchor = next(ln for ln in ax.get_lines() if ln.get_gid() == "anchor")
    assert len(anchor.get_data_3d()[0]) == 2
    voxels = [c for c in ax.collections if c.get_gid() == "voxel"]
    assert len(voxels) == int((df["status"] == "reachable").sum())   # one voxel per reachable target


@pytest.fixture(scope="module")
def plan():
    from clio_reach.jump.ocp import OCPSettings
    from clio_reach.jump.planner import Planner

    p = Planner(Scene(obstacles=(HalfCone(),)), settings=OCPSettings(n_intervals=12)).plan(
        [0.24, 0.0, -8.0], [2.0, 0.5, -14.0], 0.7)
    assert p.verified, p.reason
    return p


def test_jump_figure_and_the_plotting_api(plan):
    import clio_reach
    from clio_reach.config import load_config_text

    cfg = load_config_text('[jump]\np0_m = [0.24, 0.0, -8.0]\n[[scene.obstacles]]\nkind = "half_cone"\nname = "pillar"\napex_m = [0.0, 1.5, 0.0]\n'
                           'radius_per_depth = 0.1411\n')
    fig = clio_reach.plot_plan(plan, cfg)       # a Plan, as plan_jump returns it
    check_all(fig)
    assert "trajectory" in {ax.get_gid() for ax in fig.axes}
    same = clio_reach.plot_plan(plan.as_dict(), cfg)    # or its dict (solve --json)
    assert [ax.get_gid() for ax in same.axes] == [ax.get_gid() for ax in fig.axes]


def test_targets_figure_keeps_labels_apart():
    from clio_reach.report.paper_figures import plot_targets
    from tests.test_paper_figures import _plan

    wall = (0.24, 0.0, -8.0)
    fig = plot_targets([("exp1", _plan(wall, (2.6, 2.73, -20.46))), ("exp3", _plan(wall, (0.55, -0.8, -17.76)))])
    check_all(fig)


def test_the_api_exports_the_figures_the_cli_draws():
    import clio_reach
    from clio_reach.report import plot_fields, wall_maps

    assert clio_reach.plot_map is plots.plot_map and clio_reach.plot_side is plots.plot_side
    assert clio_reach.plot_slices is plots.plot_slices and clio_reach.plot_miss is plot_fields.plot_miss
    assert clio_reach.plot_volume is plot_volume and clio_reach.plot_wall is wall_maps.plot_wall
    df = sweep_rows()
    fig = clio_reach.plot_map(df, mu=0.7)
    assert type(fig).__name__ == "Figure" and P0[2] == -8.0 and len(XS) == 6


def test_friction_figure_legends_cover_no_data():
    df = sweep_rows(mus=(0.5, 0.7, 0.9), zs=(-10.0, -14.0))
    fig = plots.plot_friction(plots.friction_summary(df), df)
    check_all(fig)


def test_the_checks_see_a_crowded_axis_and_a_legend_over_the_data():
    """The checks above can fail: overlapping tick labels and a legend on the data are caught."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1.0, 1.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(np.linspace(0, 1, 50), np.linspace(0, 1, 50), label="a line under the legend")
    ax.set_xticks(np.linspace(0, 1, 30))
    with pytest.raises(AssertionError, match="tick labels overlap"):
        check_tick_labels_apart(fig)
    ax.set_xticks([0, 1])
    fig.set_size_inches(3.0, 3.0)
    ax.legend(loc="center")
    with pytest.raises(AssertionError, match="over the data"):
        check_legends_clear(fig)
    ax.set_title("mu = 0.7")
    with pytest.raises(AssertionError, match="'mu'"):
        check_says_mu_as_symbol(fig)
