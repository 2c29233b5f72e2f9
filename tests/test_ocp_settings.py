"""The [ocp] settings as problem, method and solver; the removed keys; the parts of the NLP's
build (:mod:`clio_reach.jump.ocp`) each on its own."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from click.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]


def test_the_settings_are_problem_method_and_solver():
    from clio_reach.jump.ocp import OCPMethod, OCPProblem, OCPSettings, SolverSettings

    names = [f.name for f in dataclasses.fields(OCPSettings)]
    parts = [[f.name for f in dataclasses.fields(c)] for c in (OCPProblem, OCPMethod, SolverSettings)]
    assert sorted(names) == sorted(sum(parts, [])) and len(set(names)) == len(names)
    s = OCPSettings(n_intervals=12, impulse_model="box", tf_min_s=0.7, solver="fatrop", tol=1e-6)
    assert s.problem == OCPProblem(impulse_model="box", tf_min_s=0.7)
    assert s.method == OCPMethod(n_intervals=12)
    assert s.solver_settings == SolverSettings(solver="fatrop", tol=1e-6)
    assert OCPSettings.of(s.problem, s.method, s.solver_settings) == s
    assert dataclasses.replace(s, n_intervals=10).method.n_intervals == 10  # as chains and the runner do


def test_every_shipped_config_keeps_its_result_hash():
    from clio_reach.config import load_config
    from clio_reach.sweeps.study import variant_configs

    want = json.loads((ROOT / "tests" / "data" / "config_hashes.json").read_text())["hashes"]
    got = {}
    for p in sorted((ROOT / "configs").glob("*.toml")):
        c = load_config(p)
        got[p.name] = [c.result_hash(), c.legacy_result_hash()]
        for v, vc in (variant_configs(c) if c.study is not None else []):
            got[f"{p.name}[{v}]"] = [vc.result_hash(), vc.legacy_result_hash()]
    assert got == want


@pytest.mark.parametrize("key, value", [("terminal", "hard"), ("soft_delta_m2", 1e-4), ("warm_mu_init", 1e-3),
                                        ("warm_bound_push", 1e-6)])
def test_a_removed_key_at_its_one_value_plans_as_before(small_config, key, value):
    from clio_reach.config import load_config

    base = load_config(small_config())
    text = small_config().read_text().replace("[ocp]\n", f"[ocp]\n{key} = {value!r}\n".replace("'", '"'))
    given = small_config(name="given.toml")
    given.write_text(text)
    cfg = load_config(given)
    assert cfg.ocp == base.ocp and cfg.result_hash() == base.result_hash()


@pytest.mark.parametrize("key, value", [("terminal", '"soft"'), ("soft_delta_m2", "1e-3"), ("warm_mu_init", "1e-2"),
                                        ("warm_bound_push", "1e-9"), ("terminal", "1")])
def test_a_removed_key_at_another_value_is_bad_input_naming_it(small_config, key, value):
    from clio_reach.cli import main

    p = small_config()
    p.write_text(p.read_text().replace("[ocp]\n", f"[ocp]\n{key} = {value}\n"))
    result = CliRunner().invoke(main, ["solve", "--config", str(p), "--target", "0.754", "0.0", "-14.0"])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and f"ocp.{key}" in lines[0] and "removed" in lines[0], result.output
    assert "Traceback" not in result.output


def test_the_terminal_default_is_hard_and_soft_is_no_mode():
    from clio_reach.config import load_config, make_planner

    js = make_planner(load_config(ROOT / "configs" / "small.toml")).solver
    lbg, ubg = js.bounds_g("hard")
    assert np.all(lbg[js.tr.g_terminal] == 0.0) and np.all(ubg[js.tr.g_terminal] == 0.0)
    lbg, ubg = js.bounds_g("miss")
    assert np.all(np.isinf(lbg[js.tr.g_terminal])) and np.all(np.isinf(ubg[js.tr.g_terminal]))
    with pytest.raises(ValueError, match="mode"):
        js.solve(js.parameters(np.zeros(3), np.ones(3), 0.7, np.ones(3), np.ones(3), np.zeros(js.tr.n_surfaces),
                               "hard"), "soft", np.zeros(js.tr.n_w))


# --- the parts of the build ----------------------------------------------------------------------


def _small():
    from clio_reach.config import load_config, make_planner

    return make_planner(load_config(ROOT / "configs" / "small.toml"))


def test_the_parameter_layout_names_the_solvers_parameter_vector():
    planner = _small()
    js = planner.solver
    lay = js.tr.parameters
    p0, pf = np.array([0.24, 0.0, -8.0]), np.array([1.0, 0.5, -12.0])
    frame = planner.frame(p0)
    thr = planner.thresholds(p0, pf)
    pv = js.parameters(p0, pf, 0.7, frame.normal, frame.tangent, thr, "miss", cost_share=0.25)
    sl = lay.slices
    assert pv.size == lay.size == js.tr.n_p
    np.testing.assert_array_equal(pv[sl["p0"]], p0)
    np.testing.assert_array_equal(pv[sl["pf"]], pf)
    np.testing.assert_array_equal(pv[sl["normal"]], frame.normal)
    np.testing.assert_array_equal(pv[sl["tangent"]], frame.tangent)
    np.testing.assert_array_equal(pv[sl["thresholds"]], thr)
    assert (pv[sl["mu"]][0], pv[sl["a_cost"]][0], pv[sl["b_miss"]][0]) == (0.7, 0.25, 1.0)


def test_the_dynamics_are_the_models_and_the_push_profile_is_the_legs():
    from clio_reach.jump.ocp import Dynamics
    from clio_reach.physics.leg import pulse_profile, push_world
    from clio_reach.physics.model import RobotParams, cartesian_rhs

    params = RobotParams()
    comps = [120.0, -30.0]
    n, t = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    x = np.array([0.5, 0.3, -9.0, 0.4, -0.2, 0.1])
    for pulse in ("box", "gaussian", "gaussian_fraction"):
        dyn = Dynamics(params, pulse, comps, n, t)
        np.testing.assert_allclose(np.asarray(dyn.rhs(x, [-50.0], None, 0.0)).ravel(),
                                   cartesian_rhs(x, [-50.0], params), rtol=1e-12)
        # a thrust interval starting at 0.3 Tth (0.3 x 0.05 of tf for gaussian_fraction), half its length
        scale = 0.05 if pulse == "gaussian_fraction" else params.tth_s
        push = (0.3 * scale, 0.2 * scale)
        s = pulse_profile(pulse, 0.4 * scale, params.tth_s, 1.0)
        assert s > 0.0 and dyn.profile(push, 0.5) == pytest.approx(s, rel=1e-14)
        f_push = s * np.asarray(push_world(comps, x[0:3], params.push_frame, n, t, params.ropes[0].position_m))
        np.testing.assert_allclose(np.asarray(dyn.rhs(x, [-50.0], push, 0.5)).ravel(),
                                   cartesian_rhs(x, [-50.0], params, f_push), rtol=1e-12)


def test_the_interval_grid_spans_tf_and_the_push():
    from clio_reach.jump.ocp import OCPMethod, interval_grid

    method = OCPMethod(n_intervals=10, thrust_intervals=4)
    # the box pulse's push [0, Tth] is a control interval of its own (control 0): 11 controls
    for pulse, n_extra, n_controls in (("dirac", 0, 10), ("box", 4, 11), ("gaussian_fraction", 4, 10)):
        intervals, control_of = interval_grid(pulse, method, 0.05, 2.0, lambda k: [k])
        assert len(intervals) == 10 + n_extra and sorted(set(control_of)) == list(range(n_controls))
        assert sum(float(h) for h, *_ in intervals) == pytest.approx(2.0, rel=1e-12)
        pushed = [h for h, _, prof, _ in intervals if prof is not None]
        want = {"dirac": 0.0, "box": 0.05, "gaussian_fraction": 0.05 * 2.0}[pulse]
        assert sum(float(h) for h in pushed) == pytest.approx(want, rel=1e-12)
        if pulse == "box":
            assert [k for k, (*_, prof, _) in zip(control_of, intervals) if prof is not None] == [0] * 4
            flight = [float(h) for h, _, prof, _ in intervals if prof is None]
            assert len(flight) == 10 and flight == pytest.approx([1.95 / 10] * 10, rel=1e-12)


def test_the_path_rows_of_a_point():
    from clio_reach.config import load_config
    from clio_reach.jump.ocp import NLPBuffer, OCPProblem, PathRows

    cfg = load_config(ROOT / "configs" / "experiments.toml")  # the wall and the pillar
    scene, params = cfg.scene, cfg.robot
    assert len(scene.surfaces) == 2
    problem = OCPProblem(l_min_m=1.0, anchor_margin_m=0.01)
    thr = np.zeros(len(scene.surfaces))
    path = PathRows(scene, params, problem, ca.DM([0.5, 0.0, -14.0]), thr, False, 0.3)
    nb = NLPBuffer()
    pos = np.array([0.7, 0.2, -5.0])
    path.add(nb, ca.vertcat(pos, ca.DM.zeros(3)))
    values = [float(ca.evalf(v)) for v in nb.g]
    d = [s.signed_distance(pos) for s in scene.surfaces]
    assert values == pytest.approx(d + [pos[2], float(np.sum((pos - params.ropes[0].position_m) ** 2))])
    assert nb.ubg[len(d)] == pytest.approx(min(a.position_m[2] for a in params.ropes) - 0.01)
    assert nb.lbg[-1] == 1.0 and nb.not_far == []


def test_the_cost_of_a_landing():
    from clio_reach.jump.ocp import Weights, cost
    from clio_reach.physics.model import RobotParams

    params = RobotParams()
    x_end = ca.DM([1.0, 0.0, -12.0, 0.5, -1.0, 2.0])
    miss = ca.DM([0.3, 0.0, -0.4])
    w = Weights(w_t=1.0, w_E=0.01, w_Fr=0.0005)
    J, terms = cost(w, params, x_end, 2.0, 40.0, [15.0, 25.0], miss, 1.0, 0.0)
    k = 0.5 * params.mass_kg * 5.25
    assert float(ca.evalf(J)) == pytest.approx(2.0 + 0.01 * k + 0.0005 * 40.0)
    assert float(ca.evalf(sum(terms))) == pytest.approx(float(ca.evalf(J)))
    J, _ = cost(w, params, x_end, 2.0, 40.0, [40.0], miss, 1e-5, 1.0)  # the miss mode
    assert float(ca.evalf(J)) == pytest.approx(math.sqrt(0.25 + 1e-6) + 1e-5 * (2.0 + 0.01 * k + 0.02))


def test_the_controls_and_the_terminal_rows():
    from clio_reach.config import load_config
    from clio_reach.jump.ocp import NLPBuffer, OCPProblem, control_variables, terminal_rows

    cfg = load_config(ROOT / "configs" / "two-ropes.toml")
    params = cfg.robot
    nb = NLPBuffer()
    ctrl = control_variables(nb, params, OCPProblem(tf_min_s=1.5, tf_max_s=8.0), 5)
    K = len(params.ropes)
    assert K == 2 and nb.n_w == 1 + params.n_push + K * 5 and list(ctrl.i_tf) == [0]
    assert (ctrl.i_fub is None) == (params.n_push == 2) and len(ctrl.comps) == params.n_push
    assert (nb.lbw[0], nb.ubw[0]) == (1.5, 8.0) and (nb.lbw[1], nb.ubw[1]) == (0.0, 1.0)
    for k, a in enumerate(params.ropes):  # u in [-1, -Fr_min/Fr_max], scaled by Fr_max
        assert nb.lbw[ctrl.i_fr[k][0]] == -1.0 and nb.ubw[ctrl.i_fr[k][-1]] == pytest.approx(-a.fr_min_N / a.fr_max_N)
        assert float(ca.evalf(ca.substitute(ctrl.fr_of(2)[k], ctrl.fr_h[k][2], -0.5))) == pytest.approx(-0.5 * a.fr_max_N)
    x_end = ca.SX.sym("x", 6)
    land = ca.DM([0.24, 3.0, -5.0])
    miss_vec, first, i_sig = terminal_rows(nb, cfg.scene, None, x_end, land, None, None)
    assert first == 0 and i_sig is None and nb.n_g == 4
    assert nb.lbg == [0.0, 0.0, 0.0, -math.inf] and nb.ubg == [0.0, 0.0, 0.0, math.inf]
    f = ca.Function("t", [x_end], [ca.vertcat(*nb.g)])
    np.testing.assert_allclose(np.asarray(f([1.24, 3.0, -4.0, 0, 0, 0])).ravel(), [1.0, 0.0, 1.0, 2.0])


def test_a_fatrop_dataset_stored_while_the_solver_was_in_the_hash_resumes_under_it(tmp_path):
    """configs/friction-study.toml asked for fatrop when the solver was part of the result hash
    (3212294 stored it under f3c59d6e05d1a285): the store still resumes that dataset."""
    from clio_reach.config import load_config
    from clio_reach.sweeps.store import SweepStore, resolve_config_hash

    cfg = load_config(ROOT / "configs" / "friction-study.toml")
    assert {"f3c59d6e05d1a285", "99389a9192ed075d"} <= set(cfg.earlier_result_hashes())
    old = tmp_path / "friction"
    with SweepStore(old, "f3c59d6e05d1a285", cfg.source_text, cfg.name).lock():
        pass
    assert resolve_config_hash(old, cfg) == "f3c59d6e05d1a285"
    assert resolve_config_hash(tmp_path / "new", cfg) == cfg.result_hash()
