"""The authors' model (configs/experiments-authors.toml) reproduces Table III.

Planned from the pendulum guess with tf free, every jump lands on Table III's tf (from the
authors' solver files, tests/data/authors_table_III.toml) to 1 % and its peak push to 2 %.
The config's impulse cap (25 N s) is inactive at all four, and without it the optimum near
Table III's tf is the same plan: Table III is a (local) optimum of the authors' own problem.
(Without the cap, IPOPT from the pendulum guess goes to other optima at tf ~ 4.2 s with a 3x
larger impulse; the benchmark prints both, see the README's "Two models of the push".)"""

import dataclasses
import tomllib

import numpy as np
import pytest

from clio_reach.config import load_config, make_planner
from clio_reach.physics.leg import com_from_foot, pulse_profile, push_world
from clio_reach.jump.simulate import plan_push, rollout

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
    planner = make_planner(cfg)
    return {e.name: planner.plan(e.p0_m, e.target_m, 0.7) for e in cfg.experiments}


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
    assert r.impulse_max_Ns == 25.0


@pytest.mark.parametrize("name", ["exp1", "exp3"])
def test_table_III_is_an_optimum_of_the_uncapped_problem(cfg, plans, name):
    """The cap is inactive at Table III's jumps, and the uncapped problem's optimum near Table
    III's tf is the same plan."""
    from clio_reach.jump.simulate import plan_impulse_N_s

    plan = plans[name]
    assert np.linalg.norm(plan_impulse_N_s(plan.as_dict(), cfg.robot)) < 25.0 - 0.5
    free = dataclasses.replace(cfg, robot=dataclasses.replace(cfg.robot, impulse_max_Ns=0.0))
    e = {x.name: x for x in cfg.experiments}[name]
    other = local_planner(free, EXPS[name]["tf_s"]).plan(e.p0_m, e.target_m, 0.7)
    assert other.status == "verified"
    assert other.tf_s == pytest.approx(plan.tf_s, rel=1e-4)
    assert other.fun_N == pytest.approx(plan.fun_N, rel=1e-3)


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



def test_an_impulse_cap_bounds_the_pulse_that_grows_with_tf(cfg):
    """robot.impulse_max_Ns caps |F| T (T = 0.0209 tf for gaussian_fraction): exp1 pushes 24.3 N s
    under the config's 25 N s; with 15 N s the plan keeps to 15 N s."""
    from clio_reach.jump.simulate import plan_impulse_N_s

    capped = dataclasses.replace(cfg, robot=dataclasses.replace(cfg.robot, impulse_max_Ns=15.0))
    e = cfg.experiments[0]  # exp1
    plan = make_planner(capped).plan(e.p0_m, e.target_m, 0.7)
    assert plan.status == "verified", plan.reason
    impulse = np.linalg.norm(plan_impulse_N_s(plan.as_dict(), capped.robot))
    assert 15.0 - 1e-3 <= impulse <= 15.0 + 1e-5  # the cap binds


def test_a_sweep_with_a_foot_offset_plans_the_centres_of_mass_of_its_foot_targets(tmp_path):
    """The sweep engine plans the same problem as ``solve``: with a foot offset the grid's
    targets (and p0) are foot points, and the OCP's are their centres of mass.  The stored row
    keeps the foot target as its key; the plan it stores lands on the CoM of that foot target."""
    from clio_reach.config import load_config_text
    from clio_reach.sweeps.runner import run_sweep
    from clio_reach.sweeps.store import load_results, load_warm_starts

    text = (ROOT / "configs" / "experiments-authors.toml").read_text()
    text = text.replace("[sweep]\nmu = [0.7]\n", "[sweep]\nmu = [0.7]\nmirror = \"no\"\n[sweep.grid]\n"
                        "x_m = [0.55]\ny_m = [-0.8, -0.6]\nz_m = [-17.76]\n")
    cfg = load_config_text(text, name="authors-small")
    assert cfg.robot.foot_offset_m == 0.32 and len(cfg.sweep.grid) == 2
    run_sweep(cfg, tmp_path / "out", jobs=1, progress=False, echo=lambda *a: None)
    df = load_results(tmp_path / "out")
    ok = df[df.status == "reachable"]
    assert len(ok) >= 1, df[["y_m", "status", "reason"]]
    planner = make_planner(cfg)
    plans = load_warm_starts(tmp_path / "out", 0.7)
    for _, r in ok.iterrows():
        foot = np.array([r.x_m, r.y_m, r.z_m])
        w = plans[(round(r.x_m, 6), round(r.y_m, 6), round(r.z_m, 6))][0]
        landing = planner.solver.unpack(w)["x_nodes"][-1, 0:3]
        com = com_from_foot(foot, (0.0, 0.0, 0.0), cfg.robot.foot_offset_m)
        assert np.linalg.norm(com - foot) > 0.3                 # the offset matters here
        assert np.linalg.norm(landing - com) < 0.01, (foot, landing, com)
