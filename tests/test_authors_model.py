"""The authors' model (configs/experiments-authors.toml) reproduces Table III.

Table III (tests/data/authors_table_III.toml, from the authors' solver files) is a local optimum
of the authors' problem: solved within +-10 % of its tf, every jump lands on Table III's tf to
1 % and its peak push to 2 %.  (From the pendulum guess alone, IPOPT goes to another optimum at
tf ~ 4.2 s with a 3x larger impulse: cheaper for exp1, dearer for exp2-4; the benchmark prints
both, see the README's "Two models of the push".)"""

import dataclasses
import tomllib

import numpy as np
import pytest

from clio_reach.config import load_config, make_planner
from clio_reach.leg import com_from_foot, pulse_profile, push_world
from clio_reach.simulate import plan_push, rollout

from .conftest import ROOT

FACTS = tomllib.loads((ROOT / "tests" / "data" / "authors_table_III.toml").read_text())
EXPS = {e["name"]: e for e in FACTS["exp"]}


@pytest.fixture(scope="module")
def cfg():
    return load_config(ROOT / "configs" / "experiments-authors.toml")


def local_planner(cfg, tf_s, share=0.1):
    """The config's planner with tf restricted to tf_s (1 +- share): the optimum near tf_s."""
    return make_planner(dataclasses.replace(cfg, ocp=dataclasses.replace(
        cfg.ocp, tf_min_s=(1 - share) * tf_s, tf_max_s=(1 + share) * tf_s)))


@pytest.fixture(scope="module")
def plans(cfg):
    out = {}
    for e in cfg.experiments:
        out[e.name] = local_planner(cfg, EXPS[e.name]["tf_s"]).plan(e.p0_m, e.target_m, 0.7)
    return out


@pytest.mark.parametrize("name", sorted(EXPS))
def test_foot_points_become_the_solvers_centres_of_mass(name):
    e = EXPS[name]
    for foot, com in (("foot_p0_m", "com_p0_m"), ("foot_pf_m", "com_pf_m")):
        got = com_from_foot(e[foot], (0.0, 0.0, 0.0), FACTS["r_leg_m"])
        assert got == pytest.approx(e[com], abs=1e-4), (name, foot)


def test_the_config_is_the_authors_model(cfg):
    r = cfg.robot
    assert (r.mass_kg, r.push_frame, r.foot_offset_m, cfg.ocp.impulse_model) == (5.0, "rope", 0.32, "gaussian_fraction")
    assert [(a.fr_min_N, a.fr_max_N) for a in r.ropes] == [(0.0, 200.0)]
    assert (cfg.weights.kinetic, cfg.weights.effort_time) == ("authors", "normalised")
    assert [e.name for e in cfg.experiments] == ["exp1", "exp2", "exp3", "exp4"]


@pytest.mark.parametrize("name", sorted(EXPS))
def test_table_III_tf_and_peak_push(plans, name):
    plan, ref = plans[name], EXPS[name]
    assert plan.status == "verified", plan.reason
    assert plan.tf_s == pytest.approx(ref["tf_s"], rel=0.01)
    assert plan.fun_N == pytest.approx(ref["fun_peak_N"], rel=0.02)
    # Fut of exp2 is 5.1 N: 2 % of the push's peak norm
    assert plan.fut_N == pytest.approx(ref["fut_peak_N"], abs=0.02 * np.hypot(ref["fun_peak_N"], ref["fut_peak_N"]))
    assert plan.replay.kf_J == pytest.approx(ref["kf_J"], rel=0.01)
    assert plan.p0_m == pytest.approx(ref["com_p0_m"], abs=1e-4)


def test_the_rotating_cone_exceeds_mu_in_the_wall_frame(plans, cfg):
    """exp1: |Fut| <= 0.7 Fun in the rope frame, but the impulse's tangential/normal ratio in
    the wall frame is 0.863 (the authors' files), above mu."""
    plan = plans["exp1"]
    d = plan.as_dict()
    assert abs(plan.fut_N) <= 0.7 * plan.fun_N + 1e-6
    t, y, _ = rollout(plan.p0_m, plan_push(d, cfg.robot), plan.fr_N, plan.tf_s, cfg.robot,
                      "gaussian_fraction", t_eval_per_step=400, stop_at_wall=False)
    s = pulse_profile("gaussian_fraction", t, cfg.robot.tth_s, plan.tf_s)
    f = np.array([push_world((plan.fun_N, plan.fut_N), p, "rope", None, None, (0.0, 0.0, 0.0)) for p in y[:, 0:3]])
    impulse = np.trapezoid(s[:, None] * f, t, axis=0)
    ratio = np.hypot(impulse[1], impulse[2]) / impulse[0]
    assert ratio == pytest.approx(EXPS["exp1"]["wall_ratio"], abs=0.02)
    assert ratio > 0.7
