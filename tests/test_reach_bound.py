"""The ballistic + winch envelope (clio_reach.physics.reach_bound): a certified lower bound of
every plan's miss, checked against closed forms, brute force and real solves."""

import math

import numpy as np
import pytest

from clio_reach.config import load_config_text
from clio_reach.physics import reach_bound
from clio_reach.physics.model import Anchor, RobotParams
from clio_reach.status import REACHABLE, UNREACHABLE
from clio_reach.sweeps import chains

# a weak robot on short jumps: an envelope a few metres wide, so that a small grid straddles it
TIGHT = """
name = "tight"
[robot]
fu_max_N = 150.0
fr_max_N = 40.0
[ocp]
n_intervals = 12
transcription = "shooting"
tf_max_s = 1.0
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
screen_intervals = 8
[sweep.grid]
x_m = [0.5]
y_m = [0.0, 1.0, 2.0, 3.0]
z_m = [-8.0, -9.0, -11.0]
"""


def brute_force_min_m(env, p0, pf, n=200001):
    """min over a fine grid of T of max(0, f(T)) (an upper estimate of the bound's minimum)."""
    T = np.linspace(env.tf_min_s, env.tf_max_s, n)
    d = np.asarray(pf, float) - np.asarray(p0, float)
    vals = [env.f_and_slope(d, t * t)[0] for t in T]
    return max(0.0, float(np.min(vals)))


@pytest.mark.parametrize("pulse", ["dirac", "gaussian", "gaussian_fraction", "box"])
@pytest.mark.parametrize("cap", [0.0, 2.0])
def test_the_bound_is_the_minimum_of_the_envelope_gap(pulse, cap):
    params = RobotParams(fu_max_N=150.0, fr_max_N=40.0, impulse_max_Ns=cap,
                         anchors=(Anchor((0, 0, 0), 0.0, 25.0), Anchor((0, 3, 0), 5.0, 15.0)))
    env = reach_bound.Envelope.of(params, pulse, 0.3, 1.2)
    rng = np.random.default_rng(1)
    p0 = np.array([0.24, 0.0, -8.0])
    for _ in range(25):
        pf = p0 + rng.uniform([-1, -12, -14], [6, 12, 6])
        b = reach_bound.miss_lower_bound_m(env, p0, pf)
        brute = brute_force_min_m(env, p0, pf, 4001)
        assert b <= brute + 1e-12                 # a lower bound of the sampled minimum ...
        assert b >= brute - 1e-6                  # ... and a tight one


def test_the_dirac_envelope_in_closed_form():
    # no gravity, no rope: the landing point is p0 + v T with |v| <= Fu_max Tth / m, so the miss
    # of a target at distance L is at least L - v tf_max
    params = RobotParams(g_mps2=0.0, anchors=(Anchor((0, 0, 0), 0.0, 0.0),))
    env = reach_bound.Envelope.of(params, "dirac", 0.3, 2.0)
    v = params.fu_max_N * params.tth_s / params.mass_kg
    for L in (3.0, 10.0, 25.0):
        pf = (0.24 + L, 0.0, -8.0)
        assert reach_bound.miss_lower_bound_m(env, (0.24, 0.0, -8.0), pf) == pytest.approx(max(0.0, L - 2.0 * v))


def test_no_simulated_plan_lands_inside_the_excluded_distance():
    # random controls within the bounds, integrated: every landing point is at least the bound
    # away from any target (the bound is a property of the dynamics, not of the solver)
    from clio_reach.jump.simulate import rollout

    params = RobotParams(fu_max_N=150.0, fr_max_N=40.0)
    env = reach_bound.Envelope.of(params, "dirac", 0.3, 1.0)
    rng = np.random.default_rng(2)
    p0 = np.array([0.24, 0.0, -8.0])
    targets = p0 + rng.uniform([-2, -6, -8], [6, 6, 2], size=(40, 3))
    bounds = np.array([reach_bound.miss_lower_bound_m(env, p0, pf) for pf in targets])
    assert (bounds > 0).sum() >= 10
    for _ in range(30):
        direction = rng.normal(size=3)
        push = params.fu_max_N * rng.uniform(0.2, 1.0) * direction / np.linalg.norm(direction)
        fr = -rng.uniform(0.0, params.fr_max_N, 12)
        tf = rng.uniform(0.3, 1.0)
        _, y, _ = rollout(p0, push, fr, tf, params, stop_at_wall=False)
        miss = np.linalg.norm(targets - y[-1, 0:3], axis=1)
        assert np.all(miss >= bounds - 1e-9)


def test_every_target_the_bound_excludes_is_unreachable_by_real_solves():
    import dataclasses

    from clio_reach.jump.pipeline import Strategy, beyond_envelope_m

    cfg = load_config_text(TIGHT, "tight.toml")
    _, fine, screen = chains._planners(TIGHT, "tight.toml")
    p0 = np.asarray(cfg.p0_m, float)
    targets = [np.array([x, y, z]) for x in cfg.sweep.grid.x_m for y in cfg.sweep.grid.y_m
               for z in cfg.sweep.grid.z_m]
    bounds = {tuple(pf): beyond_envelope_m(fine, p0, pf) for pf in targets}
    excluded = [pf for pf in targets if bounds[tuple(pf)] is not None]
    assert 0 < len(excluded) < len(targets)
    # the hook: an excluded target is stored as unreachable without a solve
    r = chains.plan_target(cfg, fine, screen, p0, excluded[0], 0.7)
    assert r.row["status"] == UNREACHABLE and r.row["iterations"] == 0
    assert r.row["miss_source"] == "bound" and r.row["miss_distance_m"] == bounds[tuple(excluded[0])]
    # the real solves, bound off
    unbounded = dataclasses.replace(chains.target_rules(cfg), strategy=Strategy(reach_bound=False))
    statuses = {}
    for pf in targets:
        row = chains.plan_target(cfg, fine, screen, p0, pf, 0.7, rules=unbounded).row
        statuses[tuple(pf)] = row["status"]
        b = bounds[tuple(pf)]
        if b is not None:
            assert row["status"] != REACHABLE, pf
            miss = row.get("miss_distance_m", math.nan)
            if math.isfinite(miss):   # the solver's miss (a local optimum) is never below the bound
                assert miss >= b - 1e-6, (pf, miss, b)
    assert REACHABLE in statuses.values()
