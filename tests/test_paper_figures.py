"""The targets figure (several plans around the pillar), on synthetic plans: what is drawn, and
the command's output and errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from clio_reach.config import load_config_text
from clio_reach.errors import InputError
from clio_reach.cli import main
from clio_reach.report.paper_figures import plot_targets

SCENE = """
[jump]
p0_m = [0.24, 0.0, -8.0]
[[scene.obstacles]]
kind = "half_cone"
name = "pillar"
apex_m = [0.0, 1.5, 0.0]
radius_per_depth = 0.1411
"""


def _plan(p0, pf, normal=(1.0, 0.0, 0.0), tangent=(0.0, 1.0, 0.0), mu=0.7):
    s = np.linspace(0.0, 1.0, 20)[:, None]
    path = (1 - s) * np.asarray(p0) + s * np.asarray(pf) + np.c_[0.5 * np.sin(np.pi * s), 0 * s, 0 * s]
    return {"p0_m": list(p0), "target_m": list(pf), "normal": list(normal), "tangent": list(tangent), "mu": mu,
            "path_m": path.tolist()}


@pytest.fixture
def plans():
    wall = (0.24, 0.0, -8.0)
    return [("exp1", _plan(wall, (2.6, 2.73, -20.46))), ("exp2", _plan(wall, (2.5, 0.05, -20.46))),
            ("exp3", _plan(wall, (0.55, -0.8, -17.76))),
            ("exp4", _plan((0.63, 2.35, -7.5), (1.73, 3.8, -20.46), normal=(0.97, 0.24, 0.0),
                           tangent=(-0.24, 0.97, 0.0)))]


def _gids(fig):
    return [a.get_gid() for ax in fig.axes for a in ax.get_children() if a.get_gid()]


def test_targets_figure_draws_every_plan_the_pillar_and_one_wedge_per_lift_off_point(plans):
    scene = load_config_text(SCENE).scene
    fig = plot_targets(plans, scene)
    gids = _gids(fig)
    for name, _ in plans:
        assert f"path:{name}" in gids and f"path_top:{name}" in gids
    # the pillar: outlined along Z in 3-D; in the top view its sections at several Z, from the
    # lowest target up, labelled with their Z, so that a path is read against its own height
    assert gids.count("obstacle:pillar") >= 6
    rings = sorted(float(g.split("z=")[1]) for g in gids if g.startswith("obstacle:pillar:z="))
    assert len(rings) >= 3 and rings[0] == pytest.approx(-20.46) and rings[-1] < 0.0
    top_texts = {t.get_text() for t in next(ax for ax in fig.axes if ax.get_gid() == "targets_top").texts}
    assert "\u221220.46" in top_texts
    # the friction wedges lie inside the 3-D axes on the page (they ran off them)
    ax3 = next(ax for ax in fig.axes if ax.get_gid() == "targets_3d")
    fig.canvas.draw()
    wedges = [a for a in ax3.get_children() if a.get_gid() == "friction_wedge"]
    assert len(wedges) == 2
    for wedge in wedges:
        corners = np.vstack([wedge.get_transform().transform(p.vertices) for p in wedge.get_paths()])
        assert len(corners) >= 3
        assert all(ax3.bbox.contains(float(x), float(y)) for x, y in corners)
    # the friction boundaries in the top view open at atan(mu) on each side of the normal
    top = next(ax for ax in fig.axes if ax.get_gid() == "targets_top")
    fl = next(a for a in top.get_lines() if a.get_gid() == "friction_boundary")
    (y_a, y0, y_b), (x_a, x0, x_b) = fl.get_xdata(), fl.get_ydata()
    assert (y0, x0) == pytest.approx((0.0, 0.24))
    for y_end, x_end in ((y_a, x_a), (y_b, x_b)):
        assert abs(y_end - y0) / (x_end - x0) == pytest.approx(0.7)
    # every axis label carries its unit
    for ax in (ax3, next(ax for ax in fig.axes if ax.get_gid() == "targets_top")):
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            assert "[m]" in label
    assert gids.count("friction_wedge") == 2 and gids.count("friction_boundary") == 2  # two distinct p0
    top = next(ax for ax in fig.axes if ax.get_gid() == "targets_top")
    pf = next(a for a in top.get_lines() if a.get_gid() == "pf")
    assert np.allclose(pf.get_xdata(), [p["target_m"][1] for _, p in plans])  # Y to the right
    assert np.allclose(pf.get_ydata(), [p["target_m"][0] for _, p in plans])  # X downwards
    assert top.get_ylim()[0] > top.get_ylim()[1]  # the wall at the top
    # without a scene there is no pillar
    assert "obstacle:pillar" not in _gids(plot_targets(plans))


def test_targets_command_writes_the_figure_and_rejects_bad_input(plans, tmp_path):
    files = []
    for name, p in plans:
        f = tmp_path / f"{name}.json"
        f.write_text(json.dumps(p))
        files.append(str(f))
    cfg = tmp_path / "scene.toml"
    cfg.write_text(SCENE)
    out = tmp_path / "targets.png"
    res = CliRunner().invoke(main, ["plot", "targets", *files, "--config", str(cfg), "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000
    res = CliRunner().invoke(main, ["plot", "targets", *files, "-o", str(tmp_path / "t.jpg")])
    assert res.exit_code == 2 and "-o" in res.output
    res = CliRunner().invoke(main, ["plot", "targets", str(tmp_path / "missing.json"), "-o", str(out)])
    assert res.exit_code == 2 and "missing.json" in res.output
    with pytest.raises(InputError):
        plot_targets([("x", {"p0_m": [0, 0, 0]})])
    with pytest.raises(InputError):
        plot_targets([])
