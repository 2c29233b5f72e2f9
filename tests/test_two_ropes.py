"""K anchors as data: the two-rope robot (configs/two-ropes.toml), its 3-D push and its checks."""

import dataclasses
import math

import numpy as np
import pytest

from clio_reach.config import load_config, make_planner
from clio_reach.physics.model import Anchor
from clio_reach.physics.scene import Scene
from clio_reach.jump.simulate import replay_plan

from .conftest import ROOT


@pytest.fixture(scope="module")
def cfg():
    return load_config(ROOT / "configs" / "two-ropes.toml")


def small(cfg, **robot):
    """The config at N = 12 (tf >= 12 Tth = 0.6 s for the box pulse) with robot fields changed."""
    return dataclasses.replace(cfg, robot=dataclasses.replace(cfg.robot, **robot),
                               ocp=dataclasses.replace(cfg.ocp, n_intervals=12, tf_min_s=0.6))


def test_the_config_is_the_authors_two_rope_robot(cfg):
    r = cfg.robot
    assert [a.position_m for a in r.ropes] == [(0.0, 0.0, 0.0), (0.0, 5.0, 0.0)]
    assert [(a.fr_min_N, a.fr_max_N) for a in r.ropes] == [(10.0, 90.0)] * 2
    assert (r.mass_kg, r.fu_max_N, r.tth_s, r.push, cfg.ocp.impulse_model) == (10.08, 600.0, 0.05, "3d", "box")
    assert (cfg.sweep.mu, cfg.ocp.n_intervals, cfg.p0_m[1:]) == ((0.8,), 30, (2.5, -6.0))


def test_the_authors_example_jump_is_verified_by_replay(cfg):
    planner = make_planner(cfg)
    e = cfg.experiments[0]
    plan = planner.plan(e.p0_m, e.target_m, 0.8)
    assert plan.status == "verified", plan.reason
    assert plan.replay.final_error_m <= 1e-3
    assert plan.fr_N.shape == (2, 31)   # the push [0, Tth] and N = 30 intervals of [Tth, tf]
    assert np.all(plan.fr_N <= -10.0 + 1e-9) and np.all(plan.fr_N >= -90.0 - 1e-9)
    d = plan.as_dict()
    # an independent replay of the stored plan lands at (wall + 0.24, 4, -4)
    rep = replay_plan(d, cfg.scene, cfg.robot, plan.thresholds_m)
    assert np.linalg.norm(rep.x[-1, 0:3] - [0.24, 4.0, -4.0]) <= 1e-3
    assert len(d["fr_ropes_N"]) == 2 and d["fr_N"] == d["fr_ropes_N"][0]
    assert sum(d["winch_energy_ropes_J"]) == pytest.approx(d["winch_energy_J"])
    assert min(d["winch_energy_ropes_J"]) > 0  # both winches work


def test_two_coincident_anchors_plan_as_one_rope_with_both_bounds(cfg):
    two = small(cfg, anchors=(Anchor((0.0, 0.0, 0.0), 10.0, 90.0), Anchor((0.0, 0.0, 0.0), 10.0, 90.0)))
    one = small(cfg, anchors=(Anchor((0.0, 0.0, 0.0), 20.0, 180.0),))
    p0 = (0.24, 0.0, -8.0)
    p2, p1 = make_planner(two), make_planner(one)
    for pf in [(0.8, 1.0, -11.0), (1.0, -1.0, -12.0), (0.754, 0.5, -12.0)]:
        a, b = p2.plan(p0, pf, 0.8), p1.plan(p0, pf, 0.8)
        assert a.status == b.status == "verified", (pf, a.reason, b.reason)
        assert a.tf_s == pytest.approx(b.tf_s, rel=1e-4, abs=1e-5), pf
        for k in ("fun_N", "fut_N", "fub_N"):
            assert getattr(a, k) == pytest.approx(getattr(b, k), abs=1e-2), (pf, k)
        assert a.fr_N.sum(axis=0) == pytest.approx(b.fr_N[0], abs=2e-2), pf
        assert a.replay.winch_energy_J == pytest.approx(b.replay.winch_energy_J, rel=1e-3, abs=1e-3), pf
        assert a.replay.winch_effort == pytest.approx(b.replay.winch_effort, rel=1e-3), pf


@pytest.mark.parametrize("pulse", ["dirac", "box"])
def test_work_energy_balance_with_two_ropes(cfg, pulse):
    """K(tf) = W_push + m g (Z0 - Zf) + sum_k (E_motor,k - E_brake,k) for any controls."""
    rng = np.random.default_rng(5)
    prm = cfg.robot
    n, t = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    f = np.array([250.0, 80.0, -60.0])  # (Fun, Fut, Fub) [N]
    fr = -rng.uniform(10, 90, (2, 10))
    plan = {"p0_m": [0.24, 2.5, -6.0], "target_m": [1.0, 3.0, -9.0], "normal": n, "tangent": t,
            "fun_N": f[0], "fut_N": f[1], "fub_N": f[2], "tf_s": 1.8, "fr_N": list(fr[0]),
            "fr_ropes_N": [list(r) for r in fr], "impulse_model": pulse}
    rep = replay_plan(plan, Scene(), prm)
    if pulse == "dirac":
        v0 = (f[0] * n + f[1] * t + f[2] * np.cross(n, t)) * prm.tth_s / prm.mass_kg
        w_push = 0.5 * prm.mass_kg * v0 @ v0
    else:  # the constant push's work: F . (p(Tth) - p0), from the replay's own samples
        i = int(np.argmin(abs(rep.t_s - prm.tth_s)))
        assert rep.t_s[i] == pytest.approx(prm.tth_s)
        w_push = (f[0] * n + f[1] * t + f[2] * np.cross(n, t)) @ (rep.x[i, 0:3] - rep.x[0, 0:3])
    dz = -6.0 - rep.x[-1, 2]
    balance = w_push + prm.mass_kg * prm.g_mps2 * dz + rep.winch_motor_J - rep.winch_brake_J
    assert np.all(rep.winch_motor_ropes_J > 0) and np.all(rep.winch_brake_ropes_J > 0)
    # the energy quadratures are integrated to ~1e-4 J (simulate.ATOL)
    assert rep.kf_J == pytest.approx(balance, rel=1e-6, abs=2e-4)
    assert rep.winch_motor_J == pytest.approx(rep.winch_motor_ropes_J.sum())
    # the total effort is that of the total power: at most twice the sum of the ropes' efforts
    assert 0 < rep.winch_effort <= 2 * rep.winch_effort_ropes.sum() + 1e-9


@pytest.mark.parametrize("mu", [0.8, 0.2])
def test_the_3d_push_stays_in_its_friction_cone(cfg, mu):
    c = small(cfg)
    planner = make_planner(c)
    on_cone = 0
    for pf in [(0.24, 4.0, -4.0), (0.24, 0.5, -7.0), (1.5, 3.5, -9.0)]:
        plan = planner.plan(c.p0_m, pf, mu)
        if plan.status != "verified":
            continue
        tang = math.hypot(plan.fut_N, plan.fub_N)
        assert plan.fun_N >= 0.0
        assert tang <= mu * plan.fun_N + 1e-6, pf
        assert math.sqrt(plan.fun_N**2 + tang**2) <= c.robot.fu_max_N + 1e-6
        on_cone += tang >= mu * plan.fun_N - 1e-3
    assert mu == 0.8 or on_cone >= 1  # at mu = 0.2 the cone binds


def test_the_2d_push_is_the_3d_push_without_its_b_component(cfg):
    c2, c3 = small(cfg, push="2d"), small(cfg)
    p2, p3 = make_planner(c2), make_planner(c3)
    assert p3.solver.tr.n_w == p2.solver.tr.n_w + 1
    plan = p2.plan(c2.p0_m, (0.24, 4.0, -4.0), 0.8)
    assert plan.status == "verified" and plan.fub_N == 0.0
    assert abs(plan.fut_N) <= 0.8 * plan.fun_N + 1e-6


def test_a_sweep_is_mirrored_only_when_every_anchor_is_on_y0(cfg):
    from clio_reach.sweeps.grid_chains import sweep_axes

    on_y0 = dataclasses.replace(cfg, p0_m=(0.24, 0.0, -6.0), sweep=dataclasses.replace(cfg.sweep, mirror="auto"))
    assert sweep_axes(on_y0)[3] is False  # the second anchor at Y = 5 m breaks the symmetry
    one = dataclasses.replace(on_y0, robot=dataclasses.replace(cfg.robot, anchors=cfg.robot.anchors[:1]))
    assert sweep_axes(one)[3] is True
