"""[ocp] compiled (clio_reach.jump.compiled): IPOPT's derivatives as compiled C, cached on disk:
the same plan as interpreted, compiled once per NLP (true, the default) and loaded from the cache
after (true and "cached"; false stays interpreted), interpreted with a notice when no compiler
works or the cache folder cannot be used; not in the dataset's hash; `clio-reach compile` fills
the cache; a damaged library is removed, not loaded; a compile in the background is loaded by
the next task; a crashed or concurrent compile leaves no broken library.

The tests here compile in the foreground (compiled.foreground), as `clio-reach compile` does,
unless they test the background; their configs solve with IPOPT (fatrop's libraries: test_fatrop.py)."""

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
TARGET = np.array([1.0, 0.5, -10.0])


@pytest.fixture(autouse=True)
def _compiling(monkeypatch):
    """Compiles allowed (the test run sets CLIO_REACH_NO_COMPILE=1), in the foreground."""
    from clio_reach.jump import compiled

    monkeypatch.delenv("CLIO_REACH_NO_COMPILE", raising=False)
    with compiled.foreground():
        yield


def _tiny_text():
    """configs/paper.toml with 4 intervals (few, to compile quickly: its library is 2/3 of the
    6 intervals' to build; TARGET verifies with them), solved with IPOPT; its screen is on the
    same 4 intervals, so that a target has one NLP (a test with a screening NLP of its own sets
    ``screen_intervals = 3``)."""
    text = (ROOT / "configs" / "paper.toml").read_text().replace("n_intervals = 30", "n_intervals = 4")
    text = text.replace("[sweep]\n", "[sweep]\nscreen_intervals = 4\n", 1)
    return text.replace("[ocp]\n", '[ocp]\nsolver = "ipopt"\n', 1)


def _configs():
    cfg = load_config_text(_tiny_text(), "tiny")
    return (dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=False)),
            dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=True)))


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    from clio_reach.jump import compiled

    mp = pytest.MonkeyPatch()
    folder = tmp_path_factory.mktemp("nlp-cache")
    mp.setenv("CLIO_REACH_CACHE", str(folder))
    mp.delenv("CLIO_REACH_NO_COMPILE", raising=False)
    cfg, ccfg = _configs()
    interpreted = make_planner(cfg).plan(cfg.p0_m, TARGET, 0.7)
    with compiled.foreground():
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
    assert load_config_text(paper).ocp.compiled is True   # the default
    assert load_config_text(paper.replace("[ocp]\n", '[ocp]\ncompiled = "cached"\n', 1)).ocp.compiled == "cached"


SWEEP_TARGETS = [(1.0, 0.5, -10.0), (0.377, 0.0, -9.0)]


def _sweep_config():
    _, ccfg = _configs()
    return dataclasses.replace(ccfg, sweep=dataclasses.replace(ccfg.sweep, screen_intervals=3))


@pytest.fixture(scope="module")
def sweep_libraries(tmp_path_factory):
    """A sweep client's first compile_nlps (the fine and the screening NLP, near and far, into
    an empty cache): (the cache, how many it compiled, its log lines).  Compiled once for the
    tests of this client (the stamp test starts from a copy of the cache)."""
    from clio_reach.jump import compiled
    from clio_reach.sweeps.runner import compile_nlps

    folder = tmp_path_factory.mktemp("sweep-nlp-cache")
    mp = pytest.MonkeyPatch()
    mp.setenv("CLIO_REACH_CACHE", str(folder))
    mp.delenv("CLIO_REACH_NO_COMPILE", raising=False)
    handler = _Records()
    log = logging.getLogger("clio_reach.jump.compiled")
    log.addHandler(handler)
    try:
        with compiled.foreground():
            n = compile_nlps(_sweep_config(), SWEEP_TARGETS)
    finally:
        log.removeHandler(handler)
        mp.undo()
    return folder, n, [r.getMessage() for r in handler.records if r.levelno >= logging.WARNING]


class _Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.records = []

    def emit(self, record):
        self.records.append(record)


def test_a_sweep_client_compiles_the_nlps_its_workers_solve_before_they_start(sweep_libraries, monkeypatch, caplog):
    """runner.compile_nlps: the fine and the screening NLP, near and far as the targets ask,
    compiled once, each with a line saying so; a second sweep finds them cached and says nothing."""
    from clio_reach.sweeps.runner import compile_nlps

    folder, n, lines = sweep_libraries
    monkeypatch.setenv("CLIO_REACH_CACHE", str(folder))
    ccfg, targets = _sweep_config(), SWEEP_TARGETS
    assert n == len(lines) == len(list(folder.glob("*.so"))) >= 2
    assert all("compiling the NLP's derivatives" in x and str(folder) in x for x in lines)
    with caplog.at_level(logging.WARNING, logger="clio_reach.jump.compiled"):
        assert compile_nlps(ccfg, targets) == 0
        plain = dataclasses.replace(ccfg, ocp=dataclasses.replace(ccfg.ocp, compiled=False))
        assert compile_nlps(plain, targets) == 0
    assert not caplog.records


def test_a_stamped_sweep_client_does_not_build_its_nlps_until_a_library_is_gone(sweep_libraries, tmp_path, monkeypatch):
    """Once every NLP of a sweep has its library, compile_nlps stamps them with the sweep (result
    hash, targets, code): the same sweep then builds no NLP; other targets, a library gone or a
    torn stamp file build them again (and compile what is missing).  The libraries are those of
    the first compile (:func:`sweep_libraries`, copied without its stamp): loaded, then stamped."""
    import shutil

    import clio_reach.config as config_mod
    from clio_reach.jump import compiled as compiled_mod
    from clio_reach.sweeps.runner import compile_nlps

    folder, n, _ = sweep_libraries
    tmp_path = tmp_path / "cache"
    shutil.copytree(folder, tmp_path, ignore=shutil.ignore_patterns("stamps", "*.lock"))
    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    ccfg, targets = _sweep_config(), SWEEP_TARGETS
    assert not (tmp_path / "stamps").exists() and len(list(tmp_path.glob("*.so"))) == n >= 2
    assert compile_nlps(ccfg, targets) == 0   # every library there: loaded, none compiled, stamped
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


@pytest.fixture(scope="module")
def interpreted_solve(tmp_path_factory):
    """`clio-reach solve --json` of the tiny config and TARGET with an empty cache and nothing
    compiled (CLIO_REACH_NO_COMPILE=1): the interpreted plan the cached and repaired runs match."""
    work = tmp_path_factory.mktemp("interpreted")
    cfg_file = work / "tiny.toml"
    cfg_file.write_text(_tiny_text())
    run = _cli(["solve", "--config", str(cfg_file), "--target", *map(str, TARGET), "--json"], work / "empty",
               CLIO_REACH_NO_COMPILE="1")
    assert run.returncode == 0, run.stderr
    assert not (work / "empty").exists()   # CLIO_REACH_NO_COMPILE=1: nothing compiled
    return json.loads(run.stdout)


def test_clio_reach_compile_fills_the_cache_that_solve_then_loads(tmp_path, interpreted_solve):
    """`clio-reach compile --target`: the NLP of that solve, compiled once (a second call finds it);
    `clio-reach solve` then prints the plan of an empty cache, the solve time aside."""
    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(_tiny_text())
    target = [str(v) for v in TARGET]
    first = _cli(["compile", "--config", str(cfg_file), "--target", *target], tmp_path / "cache")
    assert first.returncode == 0, first.stderr
    assert first.stdout.startswith("1 NLP(s) compiled") and "compiling the NLP's derivatives" in first.stderr
    assert len(list((tmp_path / "cache").glob("*.so"))) == 1
    again = _cli(["compile", "--config", str(cfg_file), "--target", *target], tmp_path / "cache")
    assert again.returncode == 0 and again.stdout.startswith("0 NLP(s)") and not again.stderr
    solve = ["solve", "--config", str(cfg_file), "--target", *target, "--json"]
    cached = _cli(solve, tmp_path / "cache", CLIO_REACH_NO_COMPILE="1")
    assert cached.returncode == 0, cached.stderr
    a, b = json.loads(cached.stdout), interpreted_solve   # b: an empty cache's, nothing compiled
    assert {k for k in a if a[k] != b[k]} <= {"solve_time_s"} and a["status"] == "verified"


def test_clio_reach_compile_of_a_target_compiles_its_screening_nlp_too(tmp_path):
    """`clio-reach solve` screens on ``sweep.screen_intervals`` as a sweep does, so `compile
    --target` compiles that NLP too (it compiled the fine one alone, and the next `solve`
    compiled the screen's in the background); `solve` then compiles nothing and prints the
    plan of an empty cache, the solve time aside."""
    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(_tiny_text().replace("screen_intervals = 4", "screen_intervals = 3", 1))
    target = [str(v) for v in TARGET]
    solve = ["solve", "--config", str(cfg_file), "--target", *target, "--json"]
    interpreted = _cli(solve, tmp_path / "empty", CLIO_REACH_NO_COMPILE="1")
    assert interpreted.returncode == 0, interpreted.stderr
    run = _cli(["compile", "--config", str(cfg_file), "--target", *target], tmp_path / "cache")
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("2 NLP(s) compiled"), run.stdout   # the fine NLP and the screen's
    libraries = sorted((tmp_path / "cache").glob("*.so"))
    assert len(libraries) == 2
    cached = _cli(solve, tmp_path / "cache")   # compiles allowed: it would say so
    assert cached.returncode == 0 and "compiling" not in cached.stderr, cached.stderr
    assert sorted((tmp_path / "cache").glob("*.so")) == libraries
    a, b = json.loads(cached.stdout), json.loads(interpreted.stdout)
    assert {k for k in a if a[k] != b[k]} <= {"solve_time_s"} and a["status"] == "verified"


def test_clio_reach_compile_of_a_config_compiles_its_sweep_and_experiments(tmp_path, monkeypatch):
    """Without --target: the NLPs of the config's sweep (fine and screening, near and far) and
    of its [[experiments]]; a sweep client then finds all of its NLPs cached."""
    from clio_reach.config import load_config
    from clio_reach.sweeps.runner import compile_nlps

    text = _tiny_text()
    text = text.replace("screen_intervals = 4", "screen_intervals = 3", 1)
    text += '\n[[experiments]]\nname = "e1"\np0_m = [0.24, 0.0, -8.0]\ntarget_m = [1.0, 0.5, -10.0]\n'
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
    from clio_reach.jump import compiled

    try:
        with monkeypatch.context() as m:   # a sweep's client (`clio-reach compile` would wait for the lock)
            m.setattr(compiled, "_foreground", False)
            # (its background compile not started: it would race the count below for the lock)
            m.setattr(compiled, "in_background", lambda job, keep_fd=None: True)
            assert compile_nlps(ccfg, [tuple(TARGET)], intervals=(ccfg.ocp.n_intervals,)) == 0
        assert not list(tmp_path.glob("*.so")) and not list(tmp_path.glob(".build-*"))
    finally:
        for f in locks:
            f.close()
    assert compile_nlps(ccfg, [tuple(TARGET)], intervals=(ccfg.ocp.n_intervals,)) == 1


def test_clio_reach_compile_of_a_study_compiles_every_value(sweep_libraries, tmp_path, monkeypatch):
    """A config with a [sweep.study]: `compile` compiles the NLPs of every value's sweep (each
    value is another NLP); each value's sweep client then finds all of its NLPs cached.  The cache
    starts with the libraries of the tiny sweep (:func:`sweep_libraries`, the value 200 N's
    robot): `compile` compiles only what is missing."""
    import shutil

    from clio_reach.config import load_config
    from clio_reach.sweeps.runner import compile_nlps
    from clio_reach.sweeps.study import variant_configs

    text = _tiny_text()
    text = text.replace("screen_intervals = 4", "screen_intervals = 3", 1)
    text = text.replace("[sweep.grid]", '[sweep.study]\nparameter = "robot.anchors[0].fr_max_N"\nvalues = [150.0, 200.0]\n\n'
                        "[sweep.grid]", 1)
    cfg_file = tmp_path / "tiny-study.toml"
    cfg_file.write_text(text)
    shutil.copytree(sweep_libraries[0], tmp_path / "cache", ignore=shutil.ignore_patterns("stamps", "*.lock"))
    seeded = {p.name for p in (tmp_path / "cache").glob("*.so")}
    run = _cli(["compile", "--config", str(cfg_file)], tmp_path / "cache")
    assert run.returncode == 0, run.stderr
    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "cache"))
    variants = [c for _, c in variant_configs(load_config(cfg_file))]
    libraries = {p.name for p in (tmp_path / "cache").glob("*.so")}
    assert seeded < libraries and len(libraries) >= 4   # every value's, near and far
    assert len(variants) == 2 and int(run.stdout.split()[0]) == len(libraries - seeded)   # the missing ones
    for c in variants:
        assert compile_nlps(dataclasses.replace(c, ocp=dataclasses.replace(c.ocp, compiled=True))) == 0


# --- damaged libraries, unusable cache folders, crashed and concurrent compiles (issue 33) ---------


def _one_library(folder):
    (so,) = [p for p in folder.glob("*.so")]
    return so


@pytest.mark.parametrize("damage", ["truncated", "altered", "no checksum"])
def test_a_damaged_library_is_removed_with_one_line_not_loaded(cache, interpreted_solve, tmp_path, damage):
    """A truncated library crashed `solve` in dlopen (SIGBUS); an altered one, or one without the
    checksum its compile writes, is not loaded either: `solve` removes it with one line and plans
    interpreted (the same plan), and the next compile writes a good one."""
    import shutil

    folder, interpreted, _ = cache
    mine = tmp_path / "cache"
    shutil.copytree(folder, mine, ignore=shutil.ignore_patterns("stamps", "*.lock"))
    so = _one_library(mine)
    data = so.read_bytes()
    if damage == "truncated":
        so.write_bytes(data[: len(data) // 3])
    elif damage == "altered":
        so.write_bytes(data[:4096] + bytes(255 - b for b in data[4096:8192]) + data[8192:])
    else:
        so.with_name(so.name + ".sum").unlink()
    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(_tiny_text())
    run = _cli(["solve", "--config", str(cfg_file), "--target", *map(str, TARGET), "--json"], mine,
               CLIO_REACH_NO_COMPILE="1")
    assert run.returncode == 0, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "damaged compiled NLP" in lines[0] and so.name in lines[0], lines
    out, empty = json.loads(run.stdout), interpreted_solve   # the interpreted solve
    assert out["status"] == "verified" and out["iterations"] == empty["iterations"]
    assert not so.exists() and not so.with_name(so.name + ".sum").exists()
    again = _cli(["compile", "--config", str(cfg_file), "--target", *map(str, TARGET)], mine)
    assert again.returncode == 0 and so.is_file(), again.stderr
    from clio_reach.jump.compiled import library_ok

    assert library_ok(so)


@pytest.mark.parametrize("where", ["a file", "under a file"])
def test_an_unusable_cache_folder_gives_interpreted_runs_and_a_compile_exit_2(tmp_path, monkeypatch, caplog, where):
    """CLIO_REACH_CACHE pointing at a file, or at a path that cannot be created: a plan is made
    interpreted with one line naming the variable; `clio-reach compile` exits 2 naming it."""
    blocker = tmp_path / "blocker"
    blocker.write_text("not a folder")
    path = blocker if where == "a file" else blocker / "nlp"
    monkeypatch.setenv("CLIO_REACH_CACHE", str(path))
    cfg, ccfg = _configs()
    with caplog.at_level(logging.WARNING, logger="clio_reach.jump.compiled"):
        plan = make_planner(ccfg).plan(cfg.p0_m, TARGET, 0.7)
    assert plan.verified
    lines = [r.getMessage() for r in caplog.records]
    assert lines and all("CLIO_REACH_CACHE" in x and "interpreted" in x for x in lines)
    assert blocker.read_text() == "not a folder"
    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(_tiny_text())
    run = _cli(["compile", "--config", str(cfg_file), "--target", *map(str, TARGET)], path)
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("clio-reach: error: CLIO_REACH_CACHE"), lines


def test_two_processes_compiling_the_same_nlp_leave_one_good_library(tmp_path):
    """Two `clio-reach compile` of the same NLP at once: both succeed (the second waits for the
    first's lock), one library, its checksum right, no build folder left."""
    import os
    import sys

    from clio_reach.jump.compiled import library_ok

    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(_tiny_text())
    args = [sys.executable, "-m", "clio_reach.cli", "compile", "--config", str(cfg_file), "--target", *map(str, TARGET)]
    env = {**os.environ, "CLIO_REACH_CACHE": str(tmp_path / "cache")}
    procs = [subprocess.Popen(args, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=900) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    so = _one_library(tmp_path / "cache")
    assert library_ok(so)
    assert not list((tmp_path / "cache").glob(".build-*"))


def test_a_crashed_compile_leaves_no_library(tmp_path, monkeypatch):
    """A compiler that dies half-way through writing the library (SIGKILL): no library, no
    checksum in the cache, nothing left to load; the next compile (a real compiler) writes a
    good one."""
    import stat

    from clio_reach.jump.compiled import library_ok

    cc = tmp_path / "dying-cc"
    cc.write_text('#!/bin/sh\nwhile [ "$1" != "-o" ]; do shift; done\nhead -c 5000 /bin/sh > "$2"\n'
                  "kill -9 $$\n")
    cc.chmod(cc.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(cc))
    cfg, ccfg = _configs()
    plan = make_planner(ccfg).plan(cfg.p0_m, TARGET, 0.7)
    assert plan.verified
    left = {p.name for p in (tmp_path / "cache").iterdir()}
    assert left and all(n.endswith(".so.lock") for n in left), left   # only the (released) lock files
    monkeypatch.delenv("CC")
    assert make_planner(ccfg).plan(cfg.p0_m, TARGET, 0.7).verified
    libraries = list((tmp_path / "cache").glob("*.so"))
    assert libraries and all(library_ok(p) for p in libraries)


def test_a_background_compile_is_loaded_by_the_next_task(tmp_path, monkeypatch):
    """Outside `clio-reach compile` a missing library is compiled by a detached process while
    the run goes on interpreted; once it is in the cache, load_new_libraries (a worker, between
    tasks) rebuilds the solvers on it: the same plan, now with the compiled functions."""
    import time

    from clio_reach.jump import compiled

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    cfg, ccfg = _configs()
    ccfg = dataclasses.replace(ccfg, ocp=dataclasses.replace(ccfg.ocp, n_intervals=5))
    with monkeypatch.context() as m:   # (undone before the autouse fixture leaves the foreground)
        m.setattr(compiled, "_foreground", False)
        planner = make_planner(ccfg)
        first = planner.plan(cfg.p0_m, TARGET, 0.7)
        assert _derivatives(planner)["hess_lag"].class_name() == "SXFunction"   # interpreted meanwhile
        assert planner.solver.load_new_libraries() == 0 or True   # (a fast machine may be done already)
        deadline = time.monotonic() + 900.0   # a huge margin: the compile takes ~20 s on a quiet machine
        while not list(tmp_path.glob("*.so")) and time.monotonic() < deadline:
            time.sleep(0.5)
        planner.solver.load_new_libraries()
        again = planner.plan(cfg.p0_m, TARGET, 0.7)
        assert _derivatives(planner)["hess_lag"].class_name() == "External"
        assert again.iterations == first.iterations and np.array_equal(again.fr_N, first.fr_N)


def test_compiles_asked_for_in_a_deferred_block_start_at_its_end_once_each(tmp_path, monkeypatch):
    """compiled.deferred() (what `clio-reach solve` plans in): a missing library asked for in the
    block is not started beside the plan but at the block's end, in a detached process holding
    its lock, once however many planners asked for it; outside the block it starts at once."""
    from clio_reach.jump import compiled

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    _, ccfg = _configs()
    started = []
    with monkeypatch.context() as m:
        m.setattr(compiled, "_foreground", False)
        m.setattr(compiled, "in_background", lambda job, keep_fd=None: started.append(keep_fd) or True)
        with compiled.deferred():
            for _ in range(2):   # two planners of the same NLP
                make_planner(ccfg).solver.solver(False)
            assert started == []
        assert len(started) == 1 and started[0] is not None   # the lock handed to the process
        make_planner(dataclasses.replace(ccfg, ocp=dataclasses.replace(ccfg.ocp, n_intervals=5))).solver.solver(False)
        assert len(started) == 2   # outside the block: at once
    assert not list(tmp_path.glob("*.so"))


def test_a_sweep_client_has_its_nlps_compiled_by_a_detached_process(tmp_path, monkeypatch):
    """Outside the foreground, compile_nlps returns at once (the workers start interpreted) and a
    detached process compiles the sweep's NLPs into the cache, each library verified."""
    import time

    from clio_reach.jump import compiled
    from clio_reach.sweeps.runner import compile_nlps

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    with monkeypatch.context() as m:
        m.setattr(compiled, "_foreground", False)
        _, ccfg = _configs()
        ccfg = dataclasses.replace(ccfg, sweep=dataclasses.replace(ccfg.sweep, screen_intervals=3))
        assert compile_nlps(ccfg, [tuple(TARGET)]) == 0
        deadline = time.monotonic() + 900.0   # a huge margin: ~40 s of compiling on a quiet machine
        def done():   # the stamp, both libraries verified, and no compile holding a library's lock
            libs = list(tmp_path.glob("*.so"))
            return (list((tmp_path / "stamps").glob("*.json")) and len(libs) == 2
                    and all(compiled.library_ok(p) and not compiled.compiling(p) for p in libs))

        while not done() and time.monotonic() < deadline:
            time.sleep(0.5)
        libraries = list(tmp_path.glob("*.so"))
        assert len(libraries) == 2 and all(compiled.library_ok(p) for p in libraries)   # fine and screening
        assert compile_nlps(ccfg, [tuple(TARGET)]) == 0 and not list(tmp_path.glob(".job-*"))


def test_a_sweep_with_an_unusable_cache_folder_runs_interpreted_with_one_line(tmp_path):
    """`clio-reach sweep` with CLIO_REACH_CACHE a file: one line naming the variable (from the
    client; the workers compile nothing and say nothing), every target solved."""
    blocker = tmp_path / "blocker"
    blocker.write_text("not a folder")
    cfg_file = tmp_path / "tiny-sweep.toml"
    cfg_file.write_text('name = "tiny"\n[ocp]\nn_intervals = 6\nsolver = "ipopt"\n[jump]\np0_m = [0.24, 0.0, -8.0]\n'
                        "[sweep]\nmu = [0.7]\nscreen_intervals = 3\n[sweep.grid]\nx_m = [0.754]\ny_m = [0.0]\n"
                        "z_m = [-10.0]\n")
    run = _cli(["sweep", "--config", str(cfg_file), "--jobs", "1", "--out", str(tmp_path / "out")], blocker)
    assert run.returncode == 0, run.stderr
    lines = [x for x in run.stderr.splitlines() if "CLIO_REACH_CACHE" in x]
    assert len(lines) == 1 and lines[0].startswith("clio-reach: warning:") and "interpreted" in lines[0], run.stderr
    assert blocker.read_text() == "not a folder"


def test_a_large_sweep_compiles_its_nlps_first_together_and_a_small_one_in_the_background(tmp_path, monkeypatch):
    """compile_nlps(first=True) (a sweep of more than COMPILE_FIRST_ROWS rows to solve): the
    client compiles every missing library before the workers start, ``jobs`` compilers at a
    time, and stamps them; a small sweep leaves them to a detached process (first=False)."""
    from clio_reach.jump import compiled
    from clio_reach.sweeps import runner

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    _, ccfg = _configs()
    ccfg = dataclasses.replace(ccfg, sweep=dataclasses.replace(ccfg.sweep, screen_intervals=3))
    targets = [(1.0, 0.5, -10.0), (0.377, 0.0, -9.0)]
    started = []
    with monkeypatch.context() as m:   # a sweep's client, not `clio-reach compile`
        m.setattr(compiled, "_foreground", False)
        m.setattr(compiled, "in_background", lambda job: started.append(job) or True)
        assert runner.compile_nlps(ccfg, targets, jobs=2) == 0 and len(started) == 1   # small: detached
        assert not list(tmp_path.glob("*.so"))
        n = runner.compile_nlps(ccfg, targets, jobs=2, first=True)
        libraries = sorted(tmp_path.glob("*.so"))
        assert n == len(libraries) >= 2 and all(compiled.library_ok(so) for so in libraries)
        assert not list(tmp_path.glob(".build-*")) and len(started) == 1
        assert runner.compile_nlps(ccfg, targets, jobs=2, first=True) == 0   # stamped: nothing to do


def test_parallel_builds_build_a_library_asked_for_twice_once(tmp_path, monkeypatch):
    from clio_reach.jump import compiled

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    _, ccfg = _configs()
    with compiled.parallel_builds(2) as built:
        for _ in range(2):   # two planners of the same NLP
            js = make_planner(ccfg).solver
            js.solver(False)
    assert len(built) == len(list(tmp_path.glob("*.so"))) == 1 and compiled.library_ok(built[0])
    assert not list(tmp_path.glob(".build-*"))


def test_a_sweep_asks_to_compile_first_only_with_many_rows_to_solve(tmp_path, monkeypatch):
    """run_sweep asks compile_nlps to compile first (before its workers start) only when more
    than COMPILE_FIRST_ROWS rows are left to solve: not for a few targets, for the paper grid."""
    from clio_reach.config import Grid
    from clio_reach.sweeps import runner

    class Asked(Exception):
        pass

    asked = []

    def spy(*args, **kwargs):   # what the sweep asks, then the sweep stops: nothing is solved
        asked.append(kwargs)
        raise Asked

    monkeypatch.setattr(runner, "compile_nlps", spy)
    _, ccfg = _configs()   # configs/paper.toml's grid: 4428 rows, 2268 to plan at one mu
    few = dataclasses.replace(ccfg, sweep=dataclasses.replace(ccfg.sweep, grid=Grid((1.0,), (0.5, 1.0), (-10.0,))))
    for cfg, first in ((few, False), (ccfg, True)):
        with pytest.raises(Asked):
            runner.run_sweep(cfg, tmp_path / cfg.sweep.grid.__class__.__name__ / str(first), jobs=2,
                             progress=False)
        assert asked[-1]["first"] is first and asked[-1]["jobs"] == 2


def test_a_large_fatrop_sweep_compiles_fatrops_libraries_first_and_ipopts_in_the_background(tmp_path, monkeypatch):
    """With fatrop, the libraries compiled before the workers start are fatrop's (its warm steps
    are nearly all the solves); IPOPT's derivatives, for the few cold solves, are left to a
    detached process, which stamps the sweep once every library is there."""
    from clio_reach.jump import compiled
    from clio_reach.sweeps import runner

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    text = _tiny_text().replace('solver = "ipopt"', 'solver = "fatrop"')
    ccfg = load_config_text(text, "tiny-fatrop")
    ccfg = dataclasses.replace(ccfg, sweep=dataclasses.replace(ccfg.sweep, screen_intervals=3))
    targets = [(1.0, 0.5, -10.0)]
    started = []
    with monkeypatch.context() as m:
        m.setattr(compiled, "_foreground", False)
        m.setattr(compiled, "in_background", lambda job: started.append(job) or True)
        n = runner.compile_nlps(ccfg, targets, jobs=2, first=True)
    assert n == len(list(tmp_path.glob("*.fatrop.so"))) == len(list(tmp_path.glob("*.so"))) >= 1
    assert len(started) == 1   # IPOPT's, in the background
    assert started[0]() >= 1   # (what that process runs, here in the foreground)
    assert len(list(tmp_path.glob("*.so"))) > n and runner.compile_nlps(ccfg, targets, first=True) == 0


def test_a_build_folder_left_by_a_killed_compile_is_removed_by_a_later_one(tmp_path, monkeypatch):
    import os

    from clio_reach.jump import compiled

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path))
    stale, fresh = tmp_path / ".build-stale", tmp_path / ".build-fresh"
    for d in (stale, fresh):
        d.mkdir()
        (d / "clio_nlp.c").write_text("/* half */")
    old = os.stat(stale).st_mtime - compiled.STALE_BUILD_S - 60
    os.utime(stale, (old, old))
    _, ccfg = _configs()
    make_planner(ccfg).solver.solver(False)   # compiles (the fixture's foreground)
    assert not stale.exists() and fresh.exists()   # another compile's may still be running


def test_a_background_job_holds_none_of_this_process_s_locks(tmp_path):
    """compiled.in_background closes the files it inherits: a lock this process holds (a
    dataset's) is released when this process lets it go, even while the job still runs."""
    import fcntl
    import time

    from clio_reach.jump import compiled

    go, lock_path = tmp_path / "go", tmp_path / "held.lock"
    held = open(lock_path, "w")  # noqa: SIM115 - closed below
    fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)

    started = tmp_path / "started"

    def job():   # says it runs (its inherited files are closed by then), then waits to be told to end
        started.write_text("yes")
        deadline = time.monotonic() + 300.0
        while not go.exists() and time.monotonic() < deadline:
            time.sleep(0.05)

    try:
        assert compiled.in_background(job)
        deadline = time.monotonic() + 300.0
        while not started.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        held.close()
        with open(lock_path, "w") as again:   # free at once: the job holds no copy of it
            fcntl.flock(again, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        go.write_text("end")


def test_one_file_that_fails_to_compile_leaves_no_library(tmp_path, monkeypatch, caplog):
    """A library's C is one file per function, each compiled on its own, then linked: when one
    of them fails (here the third, while the others compile), nothing is linked, no library and
    no checksum is in the cache, no build folder is left, one line says why, and the plan is the
    interpreted one; the next compile (a real compiler) writes a good library."""
    import stat

    from clio_reach.jump.compiled import library_ok

    calls = tmp_path / "calls"
    cc = tmp_path / "picky-cc"
    cc.write_text('#!/bin/sh\necho "$*" >> ' + str(calls) + '\nfor a in "$@"; do case "$a" in\n'
                  '  *clio_nlp_2.c) echo "clio_nlp_2.c:1:1: error: injected" >&2; exit 1;;\nesac; done\n'
                  'exec cc "$@"\n')
    cc.chmod(cc.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(cc))
    cfg, ccfg = _configs()
    with caplog.at_level(logging.WARNING):
        plan = make_planner(ccfg).plan(cfg.p0_m, TARGET, 0.7)
    assert plan.verified
    compiled_files = [line.split()[-1].rsplit("/", 1)[-1] for line in calls.read_text().splitlines()]
    assert {"clio_nlp.c", "clio_nlp_1.c", "clio_nlp_2.c"} <= set(compiled_files), compiled_files
    assert not any("-shared" in line for line in calls.read_text().splitlines())   # nothing linked
    left = {p.name for p in (tmp_path / "cache").iterdir()}
    assert left and all(n.endswith(".so.lock") for n in left), left
    assert any("compiling the NLP failed" in r.getMessage() and "injected" in r.getMessage() for r in caplog.records)
    monkeypatch.delenv("CC")
    again = make_planner(ccfg).plan(cfg.p0_m, TARGET, 0.7)
    assert again.verified and again.iterations == plan.iterations and np.array_equal(again.fr_N, plan.fr_N)
    libraries = list((tmp_path / "cache").glob("*.so"))
    assert libraries and all(library_ok(p) for p in libraries)


def test_the_compilers_take_the_largest_file_waiting_first():
    """parallel_builds' compilers (shared by the libraries of a batch) run the largest job waiting
    first, whichever library queued it and whenever."""
    import threading

    from clio_reach.jump import compiled

    compilers = compiled._Compilers(1)
    release, ran = threading.Event(), []
    try:
        first = compilers.submit(1, release.wait)   # holds the one compiler while the others queue
        futures = [compilers.submit(size, lambda size=size: ran.append(size)) for size in (10, 300, 20, 5000, 1)]
        release.set()
        first.result(timeout=300)
        for f in futures:
            f.result(timeout=300)
    finally:
        release.set()
        compilers.close()
    assert ran == [5000, 300, 20, 10, 1]


def test_a_large_fatrop_sweep_starts_ipopts_compile_once_its_workers_are_done(tmp_path, monkeypatch):
    """compile_nlps with ``defer`` (run_sweep's): fatrop's libraries are compiled, IPOPT's compile
    is not started but left as a job in ``defer``, which starts it; run_sweep runs that job once,
    after its workers are done (every row stored), so that the compile takes no CPU from them."""
    from clio_reach.config import Grid
    from clio_reach.jump import compiled
    from clio_reach.sweeps import runner
    from clio_reach.sweeps.store import SweepStore

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "cache"))
    text = _tiny_text().replace('solver = "ipopt"', 'solver = "fatrop"')
    ccfg = load_config_text(text, "tiny-fatrop")
    ccfg = dataclasses.replace(ccfg, sweep=dataclasses.replace(ccfg.sweep, screen_intervals=3))
    started, defer = [], []
    with monkeypatch.context() as m:
        m.setattr(compiled, "_foreground", False)
        m.setattr(compiled, "in_background", lambda job: started.append(job) or True)
        n = runner.compile_nlps(ccfg, [(1.0, 0.5, -10.0)], jobs=2, first=True, defer=defer)
        assert n == len(list((tmp_path / "cache").glob("*.so"))) >= 1 and not started and len(defer) == 1
        defer[0]()
    assert len(started) == 1 and started[0]() >= 1   # IPOPT's (what that process runs, here in the foreground)

    cfg = dataclasses.replace(_configs()[0], sweep=dataclasses.replace(ccfg.sweep, mu=(0.7,),
                                                                       grid=Grid((1.0,), (0.5, 1.0), (-10.0,))))
    out, ran = tmp_path / "sweep", []

    def stored() -> int:
        return len(SweepStore(out, cfg.result_hash(), cfg.source_text, cfg.name).done_keys())

    def spy(*args, defer=None, **kwargs):   # a compile_nlps that leaves a job until the workers are done
        defer.append(lambda: ran.append(stored()))
        return 0

    monkeypatch.setattr(runner, "compile_nlps", spy)
    runner.run_sweep(cfg, out, jobs=1, progress=False)
    assert ran == [stored()] and ran[0] >= 2


def test_every_function_of_a_fatrop_library_gives_the_interpreted_bits(tmp_path, monkeypatch):
    """fatrop's library, its functions compiled file by file (those a solve calls once, ONCE,
    without optimisation, the others with FLAGS): each gives the bits of the interpreted function
    it was generated from, at points around the NLP's."""
    import casadi as ca

    from clio_reach.jump import compiled

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "cache"))
    cfg = load_config_text(_tiny_text().replace('solver = "ipopt"', 'solver = "fatrop"'), "tiny-fatrop")
    js = make_planner(cfg).solver
    nlp = js.layout(False).nlp
    _, opts = js._fatrop_options("warm", None, False)
    assert compiled.fatrop_oracle(nlp, opts) is not None
    so = str(compiled.fatrop_library(nlp))
    derived = ca.nlpsol("interpreted", "fatrop", nlp, opts)
    functions = {"nlp": ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"]),
                 **{name: derived.get_function(name) for name in derived.get_function()}}
    assert set(compiled.ONCE) < set(functions) and "nlp_hess_l" in functions
    rng = np.random.default_rng(3)
    for name, f in functions.items():
        library = ca.external(name, so)
        for _ in range(5):
            args = [ca.DM(rng.uniform(-2.0, 2.0, f.size_in(i))) for i in range(f.n_in())]
            for a, b in zip(f.call(args), library.call(args)):
                assert np.array_equal(np.array(a), np.array(b), equal_nan=True), name


def test_ipopts_library_of_a_screening_nlp_is_compiled_without_optimisation_and_gives_the_same_bits(tmp_path, monkeypatch):
    """Under fatrop, IPOPT solves a sweep's screening NLP only where fatrop fails a miss-distance
    solve: its derivatives go to the rarely called kind of library (RARE_SUFFIX), every file at
    ONCE_FLAGS; each function gives the interpreted bits, and a jump solved with it the
    interpreted plan to the bit.  The fine NLP's library (IPOPT's cold starts, polishes) is not."""
    import casadi as ca

    from clio_reach.jump import compiled
    from clio_reach.sweeps.chains import screening_nlp, target_planners

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "cache"))
    sources, compile_units = [], compiled._compile_units

    def spy(tmp, *a, **k):
        sources.extend(p.name for p in Path(tmp).glob("*.c"))
        return compile_units(tmp, *a, **k)

    monkeypatch.setattr(compiled, "_compile_units", spy)
    cfg = _sweep_config()
    cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver="fatrop"))
    assert screening_nlp(cfg)
    fine, screen = target_planners(cfg)
    js = screen.solver
    assert js.ipopt_rare(False) and not fine.solver.ipopt_rare(False)
    ipopt = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver="ipopt"))
    assert not target_planners(ipopt)[1].solver.ipopt_rare(False)   # IPOPT's own NLP: hot
    js.solver(False)   # compiles (the fixture's foreground)
    so = compiled.derivatives_library(js.tr.nlp, rare=True)
    assert so.name.endswith(compiled.RARE_SUFFIX) and compiled.library_ready(so)
    assert not compiled.derivatives_library(js.tr.nlp).exists()
    assert len(sources) == len(compiled.DERIVATIVES) and all(name.endswith("_once.c") for name in sources)
    interpreted = ca.nlpsol("interpreted", "ipopt", js.tr.nlp, {"print_time": False, "ipopt.print_level": 0})
    rng = np.random.default_rng(5)
    for _, name in compiled.DERIVATIVES:
        f, library = interpreted.get_function(name), ca.external(name, str(so))
        for _ in range(3):
            args = [ca.DM(rng.uniform(-2.0, 2.0, f.size_in(i))) for i in range(f.n_in())]
            for a, b in zip(f.call(args), library.call(args)):
                assert np.array_equal(np.array(a), np.array(b), equal_nan=True), name
    plain = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=False))
    interpreted_plan = target_planners(plain)[1].plan(cfg.p0_m, TARGET, 0.7)
    planner = target_planners(cfg)[1]
    plan = planner.plan(cfg.p0_m, TARGET, 0.7)   # its cold jump is IPOPT's, on the library
    assert _derivatives(planner)["hess_lag"].class_name() == "External"
    assert plan.iterations == interpreted_plan.iterations and plan.tf_s == interpreted_plan.tf_s
    assert np.array_equal(plan.fr_N, interpreted_plan.fr_N) and np.array_equal(plan.fun_N, interpreted_plan.fun_N)


def test_a_layouts_plan_of_stages_is_stored_and_a_later_process_reads_it(tmp_path, monkeypatch):
    """With the NLP cache, a stage layout's plan of stages and its stage NLP's key go to
    ``<key>.stages.npz``: a later JumpSolver of the same NLP reads them (the same layout to the
    bit, the stage NLP's expressions not built while fatrop's library is cached, the same fatrop
    plan); a damaged file is derived again; ``compiled = false`` stores nothing."""
    from clio_reach.jump import stages

    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "cache"))
    cfg = load_config_text(_tiny_text().replace('solver = "ipopt"', 'solver = "fatrop"'), "tiny-fatrop")
    first = make_planner(cfg)
    L = first.solver.layout(False)
    (stored,) = (tmp_path / "cache").glob("*.stages.npz")
    plan = first.plan(cfg.p0_m, TARGET, 0.7)   # compiles fatrop's library (the fixture: in the foreground)
    derived = stages.stage_layout(first.solver.tr)   # the plan derived again, no file
    again = make_planner(cfg)
    L2 = again.solver.layout(False)
    assert L2 is not L and L2.key == L.key == _stage_key(L)
    for name in ("z_src", "w_pos", "row_pos", "row_sign", "lbz", "ubz"):
        assert np.array_equal(getattr(L2, name), getattr(derived, name)), name
    assert (L2.N, L2.nx, L2.nu, L2.ng, L2.n_gz) == (derived.N, derived.nx, derived.nu, derived.ng, derived.n_gz)
    replanned = again.plan(cfg.p0_m, TARGET, 0.7)
    assert L2._nlp is None   # fatrop ran on the cached library: no expressions built
    assert np.array_equal(replanned.solution.w, plan.solution.w) and replanned.iterations == plan.iterations
    stored.write_bytes(stored.read_bytes()[:100])   # damaged: derived again, and stored again
    L3 = make_planner(cfg).solver.layout(False)
    assert np.array_equal(L3.z_src, derived.z_src) and L3.key == L.key
    assert stages.load_plan(stored, first.solver.tr) is not None
    wrong = stages.stage_plan(first.solver.tr)
    wrong["row_stage"] = wrong["row_stage"] + L.N + 1   # a readable file whose stages do not exist
    stages.save_plan(stored, wrong, L.key)
    assert stages.load_plan(stored, first.solver.tr) is None
    assert np.array_equal(make_planner(cfg).solver.layout(False).row_pos, derived.row_pos)
    off = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=False))
    monkeypatch.setenv("CLIO_REACH_CACHE", str(tmp_path / "other"))
    assert make_planner(off).solver.layout(False).key is None and not (tmp_path / "other").exists()


def _stage_key(layout):
    from clio_reach.jump.compiled import nlp_key

    return nlp_key(layout.nlp)
