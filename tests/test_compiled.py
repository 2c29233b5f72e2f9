"""[ocp] compiled (clio_reach.jump.compiled): IPOPT's derivatives as compiled C, cached on disk:
the same plan as interpreted, compiled once per NLP (true) and loaded from the cache after (true
and the default "cached"; false stays interpreted), interpreted with a notice when no compiler
works; not in the dataset's hash; `clio-reach compile` fills the cache."""

from __future__ import annotations

import dataclasses
import json
import logging
import subprocess
from pathlib import Path

import numpy as np
import pytest

from clio_reach.config import load_config_text, make_planner

ROOT = Path(__file__).resolve().parents[1]
TARGET = np.array([1.0, 1.0, -10.0])


def _configs():
    text = (ROOT / "configs" / "paper.toml").read_text().replace("n_intervals = 30", "n_intervals = 6")
    cfg = load_config_text(text, "tiny")
    return (dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=False)),
            dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=True)))


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    folder = tmp_path_factory.mktemp("nlp-cache")
    mp.setenv("CLIO_REACH_CACHE", str(folder))
    cfg, ccfg = _configs()
    interpreted = make_planner(cfg).plan(cfg.p0_m, TARGET, 0.7)
    first = make_planner(ccfg).plan(cfg.p0_m, TARGET, 0.7)   # compiles
    yield folder, interpreted, first
    mp.undo()


def test_a_compiled_nlp_gives_the_interpreted_plan_and_is_cached(cache):
    folder, interpreted, first = cache
    assert interpreted.verified and first.verified
    assert first.iterations == interpreted.iterations
    assert np.allclose(first.fr_N, interpreted.fr_N, rtol=0, atol=1e-9)
    assert abs(first.tf_s - interpreted.tf_s) < 1e-12
    assert len(list(folder.glob("*.so"))) == 1


def test_a_cached_nlp_is_loaded_not_compiled_again(cache, monkeypatch):
    folder, interpreted, _ = cache
    cfg, ccfg = _configs()

    def no_compiling(*a, **k):
        raise AssertionError("compiled again")

    monkeypatch.setattr(subprocess, "run", no_compiling)   # compile_derivatives runs cc through it
    planner = make_planner(ccfg)
    plan = planner.plan(cfg.p0_m, TARGET, 0.7)
    assert plan.verified and plan.iterations == interpreted.iterations
    (d,) = [v for k, v in planner.solver._solvers.items() if k[0] == "derivatives"]
    assert d["hess_lag"].class_name() == "External"   # the cached library's, not the interpreter's
    assert len(list(folder.glob("*.so"))) == 1


def test_without_a_compiler_the_nlp_stays_interpreted_with_a_notice(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    cfg, ccfg = _configs()
    with caplog.at_level(logging.WARNING, logger="clio_reach.jump.compiled"):
        plan = make_planner(ccfg).plan(cfg.p0_m, TARGET, 0.7)
    assert plan.verified
    assert any("no C compiler" in r.getMessage() and "interpreted" in r.getMessage() for r in caplog.records)
    assert not list(tmp_path.glob("*.so"))


def test_compiled_is_not_in_the_result_hash_and_is_checked():
    from clio_reach.errors import InputError

    cfg, ccfg = _configs()
    assert cfg.result_hash() == ccfg.result_hash()
    paper = (ROOT / "configs" / "paper.toml").read_text()
    for bad in ("1", '"yes"'):
        with pytest.raises(InputError, match="ocp.compiled.*true or false or 'cached'"):
            load_config_text(paper.replace("[ocp]\n", f"[ocp]\ncompiled = {bad}\n", 1))
    assert load_config_text(paper).ocp.compiled == "cached"   # the default
    assert load_config_text(paper.replace("[ocp]\n", '[ocp]\ncompiled = "cached"\n', 1)).ocp.compiled == "cached"


def test_a_sweep_client_compiles_the_nlps_its_workers_solve_before_they_start(tmp_path, monkeypatch, caplog):
    """runner.compile_nlps: the fine and the screening NLP, near and far as the targets ask,
    compiled once, each with a line saying so; a second sweep finds them cached and says nothing."""
    from clio_reach.sweeps.runner import compile_nlps

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    _, ccfg = _configs()
    ccfg = dataclasses.replace(ccfg, sweep=dataclasses.replace(ccfg.sweep, screen_intervals=4))
    targets = [(1.0, 1.0, -10.0), (0.377, 0.0, -9.0)]
    with caplog.at_level(logging.WARNING, logger="clio_reach.jump.compiled"):
        n = compile_nlps(ccfg, targets)
    lines = [r.getMessage() for r in caplog.records]
    assert n == len(lines) == len(list(tmp_path.glob("*.so"))) >= 2
    assert all("compiling the NLP's derivatives" in x and str(tmp_path) in x for x in lines)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="clio_reach.jump.compiled"):
        assert compile_nlps(ccfg, targets) == 0
        plain = dataclasses.replace(ccfg, ocp=dataclasses.replace(ccfg.ocp, compiled=False))
        assert compile_nlps(plain, targets) == 0
    assert not caplog.records


def test_a_stamped_sweep_client_does_not_build_its_nlps_until_a_library_is_gone(tmp_path, monkeypatch):
    """Once every NLP of a sweep has its library, compile_nlps stamps them with the sweep (result
    hash, targets, code): the same sweep then builds no NLP; other targets, a library gone or a
    torn stamp file build them again (and compile what is missing)."""
    import clio_reach.config as config_mod
    from clio_reach.jump import compiled as compiled_mod
    from clio_reach.sweeps.runner import compile_nlps

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    _, ccfg = _configs()
    ccfg = dataclasses.replace(ccfg, sweep=dataclasses.replace(ccfg.sweep, screen_intervals=4))
    targets = [(1.0, 1.0, -10.0), (0.377, 0.0, -9.0)]
    assert compile_nlps(ccfg, targets) >= 2
    (stamp,) = (tmp_path / "stamps").glob("*.json")
    libraries = sorted(tmp_path.glob("*.so"))
    assert sorted(json.loads(stamp.read_text())["libraries"]) == [p.name for p in libraries]
    build = config_mod.make_planner

    def no_build(*a, **k):
        raise AssertionError("an NLP was built")

    monkeypatch.setattr(config_mod, "make_planner", no_build)
    assert compile_nlps(ccfg, targets) == 0  # the stamp
    with pytest.raises(AssertionError, match="an NLP was built"):
        compile_nlps(ccfg, targets[:1])  # other targets: no stamp
    stamp_text = stamp.read_text()
    stamp.write_text(stamp_text[:10])  # torn
    with pytest.raises(AssertionError, match="an NLP was built"):
        compile_nlps(ccfg, targets)
    stamp.write_text(stamp_text)
    assert compile_nlps(ccfg, targets) == 0
    libraries[0].unlink()
    assert not compiled_mod.stamped("anything")
    with pytest.raises(AssertionError, match="an NLP was built"):
        compile_nlps(ccfg, targets)
    monkeypatch.setattr(config_mod, "make_planner", build)
    assert compile_nlps(ccfg, targets) == 1  # the library gone, compiled again
    assert libraries[0].is_file()
    monkeypatch.setattr(config_mod, "make_planner", no_build)
    assert compile_nlps(ccfg, targets) == 0  # stamped again


def _derivatives(planner):
    (d,) = [v for k, v in planner.solver._solvers.items() if k[0] == "derivatives"]
    return d


def test_a_cached_library_serves_the_default_to_the_bit_and_false_stays_interpreted(cache, monkeypatch):
    """compiled = "cached" (the default) loads a library the cache holds and compiles none: the
    interpreted plan to the bit, with the compiled functions; compiled = false ignores it."""
    folder, interpreted, first = cache
    cfg, _ = _configs()
    default = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled="cached"))

    def no_compiling(*a, **k):
        raise AssertionError("compiled")

    monkeypatch.setattr(subprocess, "run", no_compiling)
    off = make_planner(cfg)
    assert off.plan(cfg.p0_m, TARGET, 0.7).iterations == interpreted.iterations
    assert _derivatives(off)["hess_lag"].class_name() == "SXFunction"
    planner = make_planner(default)
    plan = planner.plan(cfg.p0_m, TARGET, 0.7)
    assert _derivatives(planner)["hess_lag"].class_name() == "External"
    for p in (plan, first):
        assert p.iterations == interpreted.iterations and p.tf_s == interpreted.tf_s
        assert np.array_equal(p.fr_N, interpreted.fr_N) and np.array_equal(p.fun_N, interpreted.fun_N)
        assert p.replay.final_error_m == interpreted.replay.final_error_m


def _cli(args, cache_dir, **env):
    import os
    import sys

    return subprocess.run([sys.executable, "-m", "clio_reach.cli", *args], cwd=ROOT, capture_output=True,
                          text=True, env={**os.environ, "CLIO_REACH_CACHE": str(cache_dir), **env})


def test_clio_reach_compile_fills_the_cache_that_solve_then_loads(tmp_path):
    """`clio-reach compile --target`: the NLP of that solve, compiled once (a second call finds it);
    `clio-reach solve` then prints the plan of an empty cache, the solve time aside."""
    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text((ROOT / "configs" / "paper.toml").read_text().replace("n_intervals = 30", "n_intervals = 6"))
    target = [str(v) for v in TARGET]
    first = _cli(["compile", "--config", str(cfg_file), "--target", *target], tmp_path / "cache")
    assert first.returncode == 0, first.stderr
    assert first.stdout.startswith("1 NLP(s) compiled") and "compiling the NLP's derivatives" in first.stderr
    assert len(list((tmp_path / "cache").glob("*.so"))) == 1
    again = _cli(["compile", "--config", str(cfg_file), "--target", *target], tmp_path / "cache")
    assert again.returncode == 0 and again.stdout.startswith("0 NLP(s)") and not again.stderr
    solve = ["solve", "--config", str(cfg_file), "--target", *target, "--json"]
    cached, empty = _cli(solve, tmp_path / "cache"), _cli(solve, tmp_path / "empty")
    assert cached.returncode == empty.returncode == 0, cached.stderr + empty.stderr
    a, b = json.loads(cached.stdout), json.loads(empty.stdout)
    assert {k for k in a if a[k] != b[k]} <= {"solve_time_s"} and a["status"] == "verified"
    assert not (tmp_path / "empty").exists()   # the default, "cached", compiles nothing


def test_clio_reach_compile_of_a_config_compiles_its_sweep_and_experiments(tmp_path, monkeypatch):
    """Without --target: the NLPs of the config's sweep (fine and screening, near and far) and
    of its [[experiments]]; a sweep client then finds all of its NLPs cached."""
    from clio_reach.config import load_config
    from clio_reach.sweeps.runner import compile_nlps

    text = (ROOT / "configs" / "paper.toml").read_text().replace("n_intervals = 30", "n_intervals = 6")
    text = text.replace("[sweep]\n", "[sweep]\nscreen_intervals = 4\n", 1)
    text += '\n[[experiments]]\nname = "e1"\np0_m = [0.24, 0.0, -8.0]\ntarget_m = [1.0, 1.0, -10.0]\n'
    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(text)
    run = _cli(["compile", "--config", str(cfg_file)], tmp_path / "cache")
    assert run.returncode == 0, run.stderr
    n = int(run.stdout.split()[0])
    assert n == run.stderr.count("compiling the NLP's derivatives") == len(list((tmp_path / "cache").glob("*.so"))) >= 2
    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "cache"))
    cfg = load_config(cfg_file)
    ccfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=True))
    assert compile_nlps(ccfg) == 0


def test_clio_reach_compile_rejects_bad_input_in_one_line(tmp_path):
    cfg = str(ROOT / "configs" / "paper.toml")
    for args, env, words in (
            (["--from", "0.24", "0", "-8"], {}, ["--from", "only with --target"]),
            (["--target", "1", "1", "5"], {}, ["--target"]),
            (["--target", "1", "1", "-10"], {"CC": str(tmp_path / "no-such-cc")}, ["CC", "no-such-cc", "C compiler"])):
        run = _cli(["compile", "--config", cfg, *args], tmp_path / "cache", **env)
        assert run.returncode == 2, (args, run.stderr)
        lines = run.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("clio-reach: error:") and all(w in lines[0] for w in words)
    assert not (tmp_path / "cache").exists()


def test_a_library_another_process_is_compiling_is_not_counted_as_compiled(tmp_path, monkeypatch):
    """compile_nlps counts the libraries it compiled: one whose lock another process holds
    stays interpreted here and is not counted (`clio-reach compile` says how many it compiled)."""
    import fcntl

    from clio_reach.jump.compiled import derivatives_library
    from clio_reach.sweeps.runner import compile_nlps

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    _, ccfg = _configs()
    js = make_planner(ccfg).solver
    tmp_path.mkdir(exist_ok=True)
    locks = []
    for nlp in (js.tr.nlp, js.far_transcription().nlp):   # another process compiles both variants
        f = open(f"{derivatives_library(nlp)}.lock", "w")  # noqa: SIM115 - held for the test
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        locks.append(f)
    try:
        assert compile_nlps(ccfg, [tuple(TARGET)], intervals=(ccfg.ocp.n_intervals,)) == 0
        assert not list(tmp_path.glob("*.so"))
    finally:
        for f in locks:
            f.close()
    assert compile_nlps(ccfg, [tuple(TARGET)], intervals=(ccfg.ocp.n_intervals,)) == 1


def test_clio_reach_compile_of_a_study_compiles_every_value(tmp_path, monkeypatch):
    """A config with a [sweep.study]: `compile` compiles the NLPs of every value's sweep (each
    value is another NLP); each value's sweep client then finds all of its NLPs cached."""
    from clio_reach.config import load_config
    from clio_reach.sweeps.runner import compile_nlps
    from clio_reach.sweeps.study import variant_configs

    text = (ROOT / "configs" / "paper.toml").read_text().replace("n_intervals = 30", "n_intervals = 6")
    text = text.replace("[sweep]\n", "[sweep]\nscreen_intervals = 4\n", 1)
    text = text.replace("[sweep.grid]", '[sweep.study]\nparameter = "robot.fr_max_N"\nvalues = [150.0, 200.0]\n\n'
                        "[sweep.grid]", 1)
    cfg_file = tmp_path / "tiny-study.toml"
    cfg_file.write_text(text)
    run = _cli(["compile", "--config", str(cfg_file)], tmp_path / "cache")
    assert run.returncode == 0, run.stderr
    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "cache"))
    variants = [c for _, c in variant_configs(load_config(cfg_file))]
    assert len(variants) == 2 and int(run.stdout.split()[0]) == len(list((tmp_path / "cache").glob("*.so"))) >= 4
    for c in variants:
        assert compile_nlps(dataclasses.replace(c, ocp=dataclasses.replace(c.ocp, compiled=True))) == 0
