"""Landing patches (issue 11): a square of side s around each target on a surface, the foot
within foot_tol_m of the surface; a patch is reachable when some landing point inside it is."""

import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from clio_reach.config import load_config_text, make_planner  # noqa: E402
from clio_reach.errors import InputError  # noqa: E402
from clio_reach.jump.planner import Planner  # noqa: E402
from clio_reach.jump.simulate import replay_plan, verify  # noqa: E402
from clio_reach.physics.targets import Patch, target_point  # noqa: E402

from .conftest import ROOT

P0 = (0.24, 2.5, -6.0)


def _text(patch_m=None, grid="y_m = [6.0, 7.0]\nz_m = [-3.0, -2.0]", extra=""):
    """configs/two-ropes.toml at N = 12 with targets on the wall (a surface grid), a patch of
    side ``patch_m`` (None: the key left out)."""
    text = (ROOT / "configs" / "two-ropes.toml").read_text()
    patch = "" if patch_m is None else f"patch_m = {patch_m}\n"
    surface = f"[sweep.surface_grid]\n{grid}\nstandoff_m = 0.24\n{patch}{extra}\n"
    text = re.sub(r"\[sweep.grid\].*?(?=\[\[experiments\]\])", surface, text, flags=re.S)
    return text.replace("n_intervals = 30", "n_intervals = 12")


@pytest.fixture(scope="module")
def cfg():
    return load_config_text(_text(0.5), "patches")


@pytest.fixture(scope="module")
def planners(cfg):
    """(point, patch of side 0, patch of side 0.5 m) planners of the same robot and wall."""
    args = (cfg.scene, cfg.robot, cfg.ocp, cfg.weights, cfg.checks)
    return Planner(*args), Planner(*args, patch=Patch(0.0)), make_planner(cfg)


def _miss(planner, pf):
    """One miss-distance solve from the cold pendulum guess: the Solution."""
    frame = planner.frame(P0)
    thr = planner.thresholds(P0, pf)
    pv = planner.solver.parameters(P0, pf, 0.8, frame.normal, frame.tangent, thr, "miss")
    _, make = next(planner.cold_starts(P0, pf, frame, 0.8))
    sol = planner.solver.solve(pv, "miss", make())
    assert sol.success, sol.solver_status
    return sol


def test_a_patch_of_side_0_is_the_point_target(cfg, planners):
    point, zero, _ = planners
    assert zero.solver.tr.n_w == point.solver.tr.n_w + 3  # the offsets, fixed at 0
    pf = target_point(cfg, 0.24, 6.0, -3.0)
    a, b = point.plan(P0, pf, 0.8), zero.plan(P0, pf, 0.8)
    assert a.status == b.status == "verified" and a.iterations == b.iterations
    assert np.array_equal(a.solution.w, b.solution.w[:point.solver.tr.n_w])
    assert b.solution.w[zero.solver.tr.idx_patch].tolist() == [0.0, 0.0, 0.0]
    assert np.array_equal(b.as_dict()["landing_m"], pf)
    pf = target_point(cfg, 0.24, 7.0, -2.0)  # out of reach: the miss-distance OCP
    a, b = _miss(point, pf), _miss(zero, pf)
    assert a.iterations == b.iterations and np.array_equal(a.w, b.w[:point.solver.tr.n_w])
    assert point.solver.miss_m(a.w, pf) == zero.solver.miss_m(b.w, pf) > 0.1


def test_a_patch_is_reached_where_the_point_is_not_and_the_replay_lands_in_it(cfg, planners):
    point, _, patch = planners
    pf = target_point(cfg, 0.24, 7.0, -3.0)
    assert point.solver.miss_m(_miss(point, pf).w, pf) > 0.1  # the point is out of reach
    plan = patch.plan(P0, pf, 0.8)
    assert plan.status == "verified", plan.reason
    land = plan.as_dict()["land_m"]
    tol = cfg.checks.verify_tol_m
    assert abs(land[1] - 7.0) <= 0.25 + tol and abs(land[2] + 3.0) <= 0.25 + tol
    assert abs(land[0] - 0.24) <= 0.02 + tol  # the foot (0.24 m behind) within 2 cm of the wall
    assert np.linalg.norm(land - pf) > 0.1  # a landing off the patch's centre...
    # ... that the point target's check rejects: the verification is the patch's
    rep = replay_plan(plan.as_dict(), cfg.scene, cfg.robot, plan.thresholds_m,
                      landing_radius_m=cfg.checks.landing_radius_m)
    assert not verify(rep, tol)[0]
    assert plan.replay.final_error_m == pytest.approx(cfg.sweep.grid.patch().distance_m(cfg.scene, pf, land))


def test_an_unreachable_patch_misses_by_the_distance_from_its_best_landing(cfg, planners):
    point, _, patch = planners
    pf = target_point(cfg, 0.24, 7.0, -2.0)
    far = _miss(patch, pf)
    land = patch.solver.unpack(far.w)["x_nodes"][-1, 0:3]  # the best landing point
    miss = patch.solver.miss_m(far.w, pf)
    spec = cfg.sweep.grid.patch()
    assert miss == pytest.approx(spec.distance_m(cfg.scene, pf, land), abs=1e-6)
    assert spec.distance_m(cfg.scene, pf, spec.nearest(cfg.scene, pf, land)) == 0.0
    assert 0.1 < miss < point.solver.miss_m(_miss(point, pf).w, pf)


def test_patch_fields_are_parsed_checked_and_hashed():
    with_zero, without = load_config_text(_text(0.0), "a"), load_config_text(_text(None), "a")
    assert with_zero.result_hash() == without.result_hash()  # point targets keep their hash
    half = load_config_text(_text(0.5), "a")
    assert (half.sweep.grid.patch_m, half.sweep.grid.foot_tol_m) == (0.5, 0.02)
    assert half.result_hash() != without.result_hash()
    assert half.result_hash() != load_config_text(_text(0.5, extra="foot_tol_m = 0.05"), "a").result_hash()
    for bad, field in (("patch_m = -1.0", "sweep.surface_grid.patch_m"),
                       ("patch_m = 0.5\nfoot_tol_m = 0.0", "sweep.surface_grid.foot_tol_m"),
                       ("patch_m = 'big'", "sweep.surface_grid.patch_m")):
        with pytest.raises(InputError) as exc:
            load_config_text(_text(None, extra=bad), "a")
        assert exc.value.field == field


def test_a_patch_sweep_stores_where_it_lands_and_the_map_draws_squares(cfg, tmp_path):
    from matplotlib.collections import PatchCollection

    from clio_reach.report.wall_maps import plot_wall
    from clio_reach.sweeps.runner import run_sweep
    from clio_reach.sweeps.store import load_results

    run_sweep(cfg, tmp_path / "out", jobs=1, progress=False)
    df = load_results(tmp_path / "out")
    assert len(df) == 8 and (df["patch_m"] == 0.5).all()
    reach = df[df["status"] == "reachable"]
    assert len(reach) >= 3  # (6, -3), (6, -2) and (7, -3); (7, -3) is out of reach as a point
    assert ((reach["land_y_m"] - reach["y_m"]).abs() <= 0.25 + 0.01).all()
    assert ((reach["land_z_m"] - reach["z_m"]).abs() <= 0.25 + 0.01).all()
    assert ((reach["land_x_m"] - 0.24).abs() <= 0.02 + 0.01).all()
    assert (reach["final_error_m"] <= 0.01).all()  # the replayed landing's distance to the patch
    fig = plot_wall(df, cfg.scene, anchors=[a.position_m for a in cfg.robot.ropes])
    ax = fig.axes[0]
    squares = [c for c in ax.collections if isinstance(c, PatchCollection) and c.get_gid() == "reachable"]
    assert len(squares) == 1 and len(squares[0].get_paths()) == len(reach)
    assert "landing patches of side 0.5 m" in ax.get_title()


def test_the_reach_bound_skips_a_patch_only_when_all_of_it_is_out_of_reach(cfg):
    from clio_reach.physics import reach_bound
    from clio_reach.physics.heightmap import HeightMap
    from clio_reach.physics.scene import Scene
    from clio_reach.config import make_planner
    from clio_reach.jump.pipeline import beyond_envelope_m

    spec = cfg.sweep.grid.patch()
    assert spec.reach_radius_m(cfg.scene) == pytest.approx(0.25 * np.sqrt(2.0) + 0.02)
    y, z = np.linspace(-2, 2, 5), np.linspace(-12, -2, 6)
    rough = Scene(wall=HeightMap(y, z, 0.1 * np.sin(y)[:, None] + np.zeros((5, 6))))
    assert spec.reach_radius_m(rough) is None  # a curved surface: no certified radius
    env = reach_bound.Envelope.of(cfg.robot, cfg.ocp.impulse_model, cfg.ocp.tf_min_s, cfg.ocp.tf_max_s)
    p0, tol = np.asarray(P0), cfg.checks.verify_tol_m

    def bound(y):
        return reach_bound.miss_lower_bound_m(env, p0, target_point(cfg, 0.24, y, -6.0))

    lo, hi = 10.0, 990.0  # the envelope of an 8 s jump is hundreds of metres wide
    assert bound(lo) == 0.0 and bound(hi) > 1.0
    while hi - lo > 1e-3:  # the first Y where the envelope excludes the point target
        lo, hi = (lo, (lo + hi) / 2) if bound((lo + hi) / 2) > tol else ((lo + hi) / 2, hi)
    y_far, b = hi, bound(hi)
    pf = target_point(cfg, 0.24, y_far, -6.0)
    assert b > tol and reach_bound.out_of_reach(env, p0, pf, tol) is not None
    assert b - spec.reach_radius_m(cfg.scene) <= cfg.checks.verify_tol_m  # some of its patch may be reached
    planner = make_planner(cfg)   # the grid's patch
    assert beyond_envelope_m(planner, p0, pf) is None
    far = target_point(cfg, 0.24, y_far + 2.0, -6.0)
    assert beyond_envelope_m(planner, p0, far) == pytest.approx(
        reach_bound.miss_lower_bound_m(env, p0, far) - spec.reach_radius_m(cfg.scene))
