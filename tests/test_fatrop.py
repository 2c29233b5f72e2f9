"""``[ocp] solver = "fatrop"`` (issue 16): the jump NLP written stage by stage
(clio_reach.jump.stages), derived from any transcription; fatrop on it finds IPOPT's optimum and
multipliers; it solves the warm starts of a sweep, with the same verdicts as IPOPT; compiled, its
NLP and NLP functions compile once into a library that every option set's solver is built on."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from clio_reach.config import load_config, load_config_text, make_planner
from clio_reach.errors import InputError
from clio_reach.jump.ocp import n_controls
from clio_reach.jump.stages import NotStageWise, stage_layout

ROOT = Path(__file__).resolve().parents[1]
TARGET = np.array([1.0, 1.0, -10.0])
MU = 0.7


def _paper(n=6, **ocp):
    text = (ROOT / "configs" / "paper.toml").read_text().replace("n_intervals = 30", f"n_intervals = {n}")
    cfg = load_config_text(text, "tiny")
    return dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, **ocp))


def _same_nlp(tr, layout):
    """f and every row of g of the transcription and of its stage layout at a random point."""
    rng = np.random.default_rng(1)
    w, p = rng.random(tr.n_w), rng.random(tr.n_p)
    f_a, g_a = ca.Function("a", [tr.nlp["x"], tr.nlp["p"]], [tr.nlp["f"], tr.nlp["g"]])(w, p)
    z = layout.to_z(w)
    f_b, g_b = ca.Function("b", [layout.nlp["x"], layout.nlp["p"]], [layout.nlp["f"], layout.nlp["g"]])(z, p)
    g_a, g_b = np.asarray(g_a).ravel(), np.asarray(g_b).ravel()
    assert abs(float(f_a) - float(f_b)) <= 1e-12 * max(1.0, abs(float(f_a)))
    assert np.array_equal(layout.row_sign * g_b[layout.row_pos], g_a)
    carried = layout.nx[0] - tr.idx_states.shape[1]   # tf, and a patch's offsets
    others = np.delete(g_b, layout.row_pos)          # the rows c_{k+1} - c_k: 0 at a w's point
    assert len(others) == layout.N * carried and np.all(others == 0.0)
    assert np.array_equal(layout.to_w(z), w)
    assert sum(layout.nx) + sum(layout.nu) == len(z) == tr.n_w + layout.N * carried
    assert sum(layout.ng) + layout.N * layout.nx[0] == layout.n_gz


@pytest.mark.parametrize("name, ocp", [
    ("paper.toml", {}),
    ("paper.toml", {"transcription": "collocation", "n_intervals": 5}),
    ("paper.toml", {"impulse_model": "box", "tf_min_s": 0.75}),     # the push [0, Tth] its own stage
    ("two-ropes.toml", {"n_intervals": 8}),                          # two anchors, 3-D push, box pulse
    ("rock-wall-two-ropes.toml", {"n_intervals": 8}),                # height-map wall
])
def test_the_stage_layout_is_the_transcription_reordered(name, ocp):
    cfg = load_config(ROOT / "configs" / name)
    cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, **ocp))
    js = make_planner(cfg).solver
    for tr in (js.tr, js.far_transcription()):
        layout = stage_layout(tr)
        assert layout.N == n_controls(cfg.ocp.impulse_model, cfg.ocp.n_intervals)   # N + 1 for a box pulse
        _same_nlp(tr, layout)


def test_a_patch_layout_carries_the_offsets_along_like_tf():
    from .test_patches import _text

    js = make_planner(load_config_text(_text(0.5).replace("n_intervals = 12", "n_intervals = 6"), "p")).solver
    layout = stage_layout(js.tr)
    _same_nlp(js.tr, layout)
    assert layout.nx[0] == 6 + 1 + 3       # the offsets move every stage's landing rule: carried like tf
    assert list(layout.z_src[7:10]) == list(js.tr.idx_patch) and list(layout.w_pos[js.tr.idx_patch]) == [7, 8, 9]


def test_a_push_across_control_intervals_is_carried_and_a_coupling_row_is_refused():
    js = make_planner(_paper(30, impulse_model="gaussian_fraction")).solver   # push on [0, 0.05 tf]: 1.5 intervals
    layout = stage_layout(js.tr)
    _same_nlp(js.tr, layout)
    carried = set(layout.z_src[6:layout.nx[0]])   # tf and the push at least: both enter two stages' rows
    assert {js.tr.idx_tf, js.tr.idx_fun, js.tr.idx_fut} <= carried
    tr, w = js.tr, js.tr.nlp["x"]
    x0, x2 = tr.idx_states[tr.boundary_nodes[0], 0], tr.idx_states[tr.boundary_nodes[2], 0]
    bad = dataclasses.replace(tr, nlp={**tr.nlp, "g": ca.vertcat(tr.nlp["g"], w[int(x2)] - w[int(x0)])},
                              n_g=tr.n_g + 1)
    with pytest.raises(NotStageWise, match="couples the boundaries"):
        stage_layout(bad)
    with pytest.raises(InputError, match="ocp.solver"):
        load_config_text((ROOT / "configs" / "paper.toml").read_text().replace(
            "[ocp]\n", '[ocp]\nsolver = "snopt"\n'), "x")


def test_fatrop_is_the_default_solver_and_no_solver_changes_the_hash():
    """The default changed from IPOPT to fatrop (issue 32) with the same verdicts: a config's
    hash names no solver, so a dataset made with IPOPT resumes under the default (the hash of
    configs/paper.toml is the one it had)."""
    text = (ROOT / "configs" / "paper.toml").read_text()
    cfg = load_config_text(text, "a")
    assert cfg.ocp.solver == "fatrop" and cfg.ocp.compiled is True
    assert cfg.result_hash() == "331467130e151e17"   # main's, before the default changed
    for solver in ("ipopt", "fatrop"):
        assert load_config_text(text.replace("[ocp]\n", f'[ocp]\nsolver = "{solver}"\n'), "a").result_hash() \
            == cfg.result_hash()


@pytest.fixture(scope="module")
def jump():
    """A jump planned by IPOPT (configs/paper.toml at N = 12), its parameters and start."""
    cfg = _paper(12)
    planner = make_planner(cfg)
    js = planner.solver
    p0, pf = np.asarray(cfg.p0_m, float), TARGET
    frame = planner.frame(p0)
    pvec = js.parameters(p0, pf, MU, frame.normal, frame.tangent, planner.thresholds(p0, pf), "hard")
    w0 = dict(planner.cold_starts(p0, pf, frame, MU))["cold"]()
    return cfg, planner, pvec, w0, js.solve(pvec, "hard", w0)


def test_fatrop_finds_ipopts_optimum_and_multipliers(jump):
    cfg, planner, pvec, w0, ref = jump
    js = planner.solver
    assert ref.success
    far = not js.landing_needed(pvec)
    rows = js.tr.far_rows if far else slice(None)
    lbg, ubg = js.bounds_g("hard")
    w, lam_x, lam_g, f, ok, status, iters = js._solve_fatrop(
        far, dict(x0=w0, p=pvec, lbg=lbg[rows], ubg=ubg[rows]), "guess", None)
    assert ok and status == "Solve_Succeeded" and iters > 0
    assert abs(f - ref.objective) <= 1e-7 * abs(ref.objective)
    assert np.max(np.abs(w - ref.w)) < 1e-5
    scale = np.max(np.abs(ref.lam_g))
    assert np.max(np.abs(lam_g - ref.lam_g[rows])) <= 1e-5 * scale     # the gap rows' signs flipped back
    assert np.max(np.abs(lam_x - ref.lam_x)) <= 1e-5 * max(scale, 1.0)


def test_fatrop_solves_the_warm_starts_and_ipopt_the_cold_ones(jump):
    cfg, planner, pvec, w0, ref = jump
    fcfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver="fatrop"))
    fp = make_planner(fcfg)
    cold = fp.solver.solve(pvec, "hard", w0)
    assert cold.success and cold.iterations == ref.iterations          # IPOPT's: the same iterates
    assert not any(k[0] == "fatrop" for k in fp.solver._solvers if isinstance(k, tuple))
    p0 = np.asarray(cfg.p0_m, float)
    nb = TARGET + [0.0, 0.0, -0.377]                                   # a neighbour one grid step away
    frame = fp.frame(p0)
    pn = fp.solver.parameters(p0, nb, MU, frame.normal, frame.tangent, fp.thresholds(p0, nb), "hard")
    warm = fp.solver.solve(pn, "hard", ref.w, ref.lam_x, ref.lam_g, max_iter=40)
    assert warm.success and warm.solver_status == "Solve_Succeeded"
    assert any(k[0] == "fatrop" and k[1] and k[2] == 40 for k in fp.solver._solvers if isinstance(k, tuple))
    plan = fp.finish(p0, nb, MU, frame, fp.thresholds(p0, nb), warm, "hard", 0.0, warm.iterations, 1, "warm")
    assert plan.verified, plan.reason
    tangent = fp.solver.path_tangent(pvec, (ref.w, ref.lam_x, ref.lam_g), pn)  # a start on the solution path
    on_path = fp.solver.solve(pn, "hard", *tangent, max_iter=40, precise=True)
    assert on_path.success and abs(on_path.objective - warm.objective) <= 1e-6 * abs(warm.objective)
    assert not any(isinstance(k, tuple) and k[0] is True for k in fp.solver._solvers)    # no warm IPOPT built
    few = make_planner(dataclasses.replace(fcfg, ocp=dataclasses.replace(fcfg.ocp, max_iter=3))).solver
    capped = few.solve(pn, "hard", w0, ref.lam_x, ref.lam_g)
    assert not capped.success and capped.solver_status == "Maximum_Iterations_Exceeded"


def test_fatrop_solves_the_miss_distance_from_a_guess_and_ipopt_what_it_cannot(jump):
    cfg, planner, pvec, w0, ref = jump
    fcfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver="fatrop"))
    fp = make_planner(fcfg)
    p0 = np.asarray(cfg.p0_m, float)
    frame = fp.frame(p0)
    mpv = fp.solver.parameters(p0, TARGET, MU, frame.normal, frame.tangent, fp.thresholds(p0, TARGET), "miss")
    miss = fp.solver.solve(mpv, "miss", w0)
    built = [k for k in fp.solver._solvers if isinstance(k, tuple) and k[0] in ("fatrop", False, True)]
    assert miss.success and [k[1] for k in built] == ["guess"]          # fatrop's, no IPOPT built
    iref = planner.solver.solve(mpv, "miss", w0)                        # IPOPT's, the same optimum
    assert iref.success and abs(miss.objective - iref.objective) <= 1e-7      # within the tolerance
    assert fp.solver.miss_m(miss.w, TARGET) < 1e-3 and planner.solver.miss_m(iref.w, TARGET) < 1e-3
    # a guess fatrop cannot solve (here: within 3 iterations) is handed to IPOPT
    few = make_planner(dataclasses.replace(fcfg, ocp=dataclasses.replace(fcfg.ocp, max_iter=3))).solver
    failed = few.solve(mpv, "miss", w0)
    assert not failed.success and failed.solver_status == "Maximum_Iterations_Exceeded"
    assert (False, None, False, False) in few._solvers or (False, None, True, False) in few._solvers
    assert failed.iterations > 3                                         # fatrop's and IPOPT's


def test_a_sweep_with_fatrop_gives_ipopts_verdicts(tmp_path):
    from clio_reach.sweeps.runner import run_sweep
    from clio_reach.sweeps.store import load_results

    text = (ROOT / "configs" / "small.toml").read_text().replace("mu = [0.7, 1.0]", "mu = [0.3]")
    cfg = load_config_text(text, "small")
    verdicts = {}
    for solver in ("ipopt", "fatrop"):
        c = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver=solver))
        run_sweep(c, tmp_path / solver, jobs=1, progress=False, echo=lambda *a: None)
        df = load_results(tmp_path / solver)
        verdicts[solver] = {(r.x_m, r.y_m, r.z_m): r.status for r in df.itertuples()}
    assert verdicts["fatrop"] == verdicts["ipopt"]
    assert 0 < sum(v == "reachable" for v in verdicts["ipopt"].values()) < len(verdicts["ipopt"])


def _cold_to_target(planner, cfg):
    """(the hard-terminal parameters from cfg's lift-off point to TARGET at MU, the planner's
    "cold" start solved there), the solve asserted successful."""
    js = planner.solver
    p0 = np.asarray(cfg.p0_m, float)
    frame = planner.frame(p0)
    pvec = js.parameters(p0, TARGET, MU, frame.normal, frame.tangent, planner.thresholds(p0, TARGET), "hard")
    cold = js.solve(pvec, "hard", dict(planner.cold_starts(p0, TARGET, frame, MU))["cold"]())
    assert cold.success
    return pvec, cold


def _compiler_log(tmp_path):
    """A C compiler that logs its calls (cc behind a script)."""
    log = tmp_path / "calls.log"
    cc = tmp_path / "cc-logged"
    cc.write_text(f"#!/bin/sh\necho \"$@\" >> {log}\nexec cc \"$@\"\n")
    cc.chmod(0o755)
    return cc, log


def _compiles(log) -> int:
    """The compile calls (not ``cc --version``) in the log of :func:`_compiler_log`."""
    return sum(" -shared " in f" {line} " for line in log.read_text().splitlines())


@pytest.fixture
def compiling(monkeypatch):
    """Compiles allowed (the test run sets CLIO_REACH_NO_COMPILE=1), in the foreground."""
    from clio_reach.jump import compiled

    monkeypatch.delenv("CLIO_REACH_NO_COMPILE", raising=False)
    with compiled.foreground():
        yield


def test_compiled_fatrop_solvers_share_one_library_and_plan_as_interpreted(tmp_path, monkeypatch, compiling):
    cc, log = _compiler_log(tmp_path)
    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(cc))
    monkeypatch.chdir(tmp_path)
    small = _paper(4, solver="fatrop")   # N = 4: two smaller libraries compiled
    results = []
    for compiled in (False, True, True):
        planner = make_planner(dataclasses.replace(small, ocp=dataclasses.replace(small.ocp, compiled=compiled)))
        js = planner.solver
        pvec, cold = _cold_to_target(planner, small)
        for cap in (40, 18):   # two option sets of one NLP, both fatrop
            results.append(js.solve(pvec, "hard", cold.w, cold.lam_x, cold.lam_g, max_iter=cap))
        far = not js.landing_needed(pvec)
        nlp = js._solvers[("fatrop nlp", far)]
        assert isinstance(nlp, dict) != compiled    # compiled: the library, not the expressions
        assert all(js.fatrop_solver(s, cap, far)[0].get_function("nlp_hess_l").class_name() ==
                   ("External" if compiled else "SXFunction") for s, cap in (("warm", 40), ("seed", 18)))
    # one compile of IPOPT's derivatives and one of fatrop's library for the 2 compiled planners
    assert _compiles(log) == 2 and len(list((tmp_path / "cache").glob("*.fatrop.so"))) == 1
    assert [p.name for p in tmp_path.iterdir() if p.suffix in (".c", ".o", ".so")] == []   # nothing in the cwd
    # the library in the cache serves compiled = false too, and nothing more is compiled
    plain = make_planner(small).solver
    assert plain.fatrop_solver("warm", 40, far)[0].get_function("nlp_hess_l").class_name() == "External"
    assert _compiles(log) == 2
    assert all(r.success for r in results)
    for i, r in enumerate(results):   # compiled or not, the same iterates at each cap (its option set)
        same = results[i % 2]
        assert r.iterations == same.iterations and np.max(np.abs(r.w - same.w)) < 1e-9


def test_a_damaged_fatrop_library_is_removed_with_a_notice(tmp_path, monkeypatch, caplog, compiling):
    import logging

    from clio_reach.jump.compiled import fatrop_oracle

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "cache"))
    js = make_planner(_paper(3, solver="fatrop", compiled=True)).solver   # N = 3: the smallest library, twice
    L = js.layout(False)
    _, opts = js._fatrop_options("warm", 40, False)
    assert fatrop_oracle(L.nlp, opts).class_name() == "External"      # compiled into the cache
    (so,) = (tmp_path / "cache").glob("*.fatrop.so")
    so.write_bytes(b"not a library")
    with caplog.at_level(logging.WARNING, logger="clio_reach.jump.compiled"):
        assert fatrop_oracle(L.nlp, opts, compile=False) is None       # fatrop interpreted
    assert "removing the damaged compiled NLP" in caplog.text and not so.exists()
    assert fatrop_oracle(L.nlp, opts).class_name() == "External"      # compiled again


def test_a_task_re_run_after_its_worker_died_plans_with_ipopt_alone():
    """ipopt_only (a re-run after a worker death, clio_reach.sweeps.dispatch): every solve is
    IPOPT's, whatever [ocp] solver says; both variants stay built side by side in the worker."""
    from clio_reach.sweeps.chains import _PLANNERS, _planners

    text = (ROOT / "configs" / "paper.toml").read_text().replace("n_intervals = 30", "n_intervals = 6")
    text = text.replace("[ocp]\n", '[ocp]\nsolver = "fatrop"\n')
    usual = _planners(text, "tiny")
    again = _planners(text, "tiny", ipopt_only=True)
    assert usual[1].solver.settings.solver == "fatrop" and usual[2].solver.settings.solver == "fatrop"
    for planner in again[1:]:
        assert planner.solver.settings.solver == "ipopt"
        for warm, mode in ((True, "hard"), (True, "miss"), (False, "miss"), (False, "hard")):
            assert planner.solver.fatrop_start(mode, warm, None, False) is None
    assert usual[1].solver.fatrop_start("hard", True, None, False) == "warm"
    assert _planners(text, "tiny") is usual and len([k for k in _PLANNERS if k[1] == "tiny"]) == 2


def test_a_branch_steps_from_the_tangent_for_ipopt_and_from_the_plan_for_fatrop():
    """A chain step without a secant (a branch's first) starts on the tangent of the solution path
    where IPOPT solves it (it takes the tangent's duals too), and from the plan itself where
    fatrop does (it takes the primal alone and re-centres: the tangent costs its KKT solve for
    nothing); both reach the target."""
    from clio_reach.sweeps.chains import run_chain

    text = (ROOT / "configs" / "paper.toml").read_text().replace("n_intervals = 30", "n_intervals = 12")
    line = [np.array([0.754, 0.0, -12.0]), np.array([0.754, 0.25, -12.0])]
    labels = {}
    for solver in ("ipopt", "fatrop"):
        t = text.replace("[ocp]\n", f'[ocp]\nsolver = "{solver}"\n')
        out, _ = run_chain(t, "tiny", 0.7, line, [None, None])
        assert [r["status"] for r, _ in out] == ["reachable", "reachable"]
        labels[solver] = out[1][0]["warm_start"]
    assert labels == {"ipopt": "chain+tangent>chain+tangent", "fatrop": "chain>chain"}


def test_one_jump_outside_a_sweep_bounds_every_fatrop_solve(tmp_path):
    """`clio-reach solve` and plan_jump with [ocp] solver = "fatrop" use fatrop as a sweep does,
    each fatrop solve bounded by ocp.max_cpu_time_s of CPU in a child process
    (hard_limit.bounded): the miss-distance solve from a guess of this far target spins for
    minutes in libfatrop (measured: > 5 minutes at 100 % CPU); here a hang (injected, as the loop
    does) is ended at its 1 s limit, and `solve` of that target ends with its miss distance."""
    import json

    from click.testing import CliRunner

    import clio_reach
    from clio_reach.cli import main
    from clio_reach.jump import hard_limit

    small = _paper(6, solver="fatrop", max_cpu_time_s=1.0)
    far_target = [1.0, 4.0, -24.0]
    js = make_planner(small).solver
    p0 = np.asarray(small.p0_m, float)
    pvec = js.parameters(p0, np.asarray(far_target), MU, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]),
                         np.zeros(len(small.scene.surfaces)), "miss")
    far = not js.landing_needed(pvec)
    assert js.fatrop_start("miss", False, None, far) == "guess"
    assert not hard_limit.armed()
    lbg, ubg = js.bounds_g("miss")
    rows = js.tr.far_rows if far else slice(None)
    w0 = np.clip(np.zeros(js.tr.n_w), js.tr.lbw, js.tr.ubw)
    args = dict(x0=w0, p=pvec, lbx=js.tr.lbw, ubx=js.tr.ubw, lbg=lbg[rows], ubg=ubg[rows])
    hard_limit.inject_hang()   # as libfatrop's loop: the child spins until its CPU limit
    assert js._solve_fatrop(far, args, "guess", None) is None
    cfg_file = tmp_path / "tiny-fatrop.toml"
    cfg_file.write_text((ROOT / "configs" / "paper.toml").read_text().replace("n_intervals = 30", "n_intervals = 6")
                        .replace("[ocp]\n", '[ocp]\nsolver = "fatrop"\nmax_cpu_time_s = 1.0\n', 1))
    run = CliRunner().invoke(main, ["solve", "--config", str(cfg_file), "--target", *map(str, far_target), "--json"])
    assert run.exit_code == 1 and run.exception is None or isinstance(run.exception, SystemExit), run.output
    out = json.loads(run.output)
    # (fatrop from another guess finds a feasible landing that IPOPT's hard solves called
    # infeasible, on this 6-interval NLP whose replay does not verify: checked, g within 1e-12)
    assert out["status"] != "verified" and np.isfinite(out["miss_distance_m"])
    assert clio_reach.plan_jump(small, list(TARGET), MU).verified


def test_bounded_hands_back_values_and_errors():
    """hard_limit.bounded outside an armed task: the value of the call, its exception raised
    in the caller, and None when the child ends without a result."""
    import os

    from clio_reach.jump import hard_limit

    assert hard_limit.bounded(lambda: np.arange(3.0), 60.0).tolist() == [0.0, 1.0, 2.0]
    with pytest.raises(RuntimeError, match="bad bounds"):
        hard_limit.bounded(lambda: (_ for _ in ()).throw(RuntimeError("bad bounds")), 60.0)
    assert hard_limit.bounded(lambda: os._exit(3), 60.0) is None



def test_interpreted_fatrop_solvers_share_the_functions_they_derive_and_plan_as_built_alone():
    """Without a library, the first fatrop solver of an NLP derives its functions (Hessian,
    Jacobian, ...) and the solvers of the other option sets are built on the same function
    objects; each plans what a solver of its option set built alone plans, to the bit."""
    cfg = _paper(4, solver="fatrop", compiled=False)

    def solves(js, pvec, cold, order):
        return {cap: js.solve(pvec, "hard", cold.w, cold.lam_x, cold.lam_g, max_iter=cap) for cap in order}

    planner = make_planner(cfg)
    js = planner.solver
    pvec, cold = _cold_to_target(planner, cfg)
    shared = solves(js, pvec, cold, (40, 18))
    far = not js.landing_needed(pvec)
    hessians = {js.fatrop_solver(s, cap, far)[0].get_function("nlp_hess_l").__hash__()
                for s, cap in (("warm", 40), ("seed", 18))}
    assert len(hessians) == 1   # one function object for both option sets
    for cap in (40, 18):   # each option set's solver built first, alone, in a new JumpSolver
        alone = make_planner(cfg).solver
        a = solves(alone, pvec, cold, (cap,))[cap]
        assert a.iterations == shared[cap].iterations and np.array_equal(a.w, shared[cap].w)
        assert np.array_equal(a.lam_g, shared[cap].lam_g) and a.objective == shared[cap].objective
