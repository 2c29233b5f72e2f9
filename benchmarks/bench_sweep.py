"""Sweep benchmark (issue 3): the default sweep with 1 and with N workers, in one run.

Prints per run: wall time, targets per second, reachable, share of warm-started solves, holes
closed by the hole-filling pass, IPOPT iterations (the work, which unlike the wall time does not
move with the load of a shared machine), and the parallel efficiency T1 / (N * TN).  With
``--study`` (the friction study, ``make bench-study``): only the N-job run, and a row per mu.
With ``--wall`` (issue 12): configs/rock-wall.toml's surface grid swept on its rough wall and on
the plane wall X = 0 (the same targets at the same standoff, neither mirrored), with N workers in
the same run; the table gives the cost per target of each and their ratio (goal: rough <= 2x flat).
With ``--ropes`` (issue 11): configs/one-vs-two-ropes.toml's wall on a finer surface grid (986
targets, one of them p0 and so excluded: Y = -7 ... 7 m step 0.5, Z = -12 ... -2.1 m step 0.3), swept with the first rope alone
and with both ropes, N workers, in the same run; the cost per target of each and their ratio
(goal: two ropes <= 2x one rope).
With ``--compiled`` (issue 16): the sweep of ``--config`` with compiled and with interpreted NLP
derivatives (``[ocp] compiled``), interleaved ``--rounds`` times.
With ``--fatrop`` (issue 16): the sweep of ``--config`` with IPOPT and with fatrop for the warm
starts (``[ocp] solver = "fatrop"``), both with compiled NLP functions (cached before the timed
runs), and with IPOPT interpreted, interleaved ``--rounds`` times; with ``--against DIR`` too, the baseline checkout's sweep
of ``--config`` as it is joins the rounds.
With ``--against DIR`` (issues 16, 32): the default sweep (configs/paper.toml), the friction
study (configs/friction-study.toml) and, with ``--ropes``, the two-rope wall sweep (the rope
benchmark's grid), each as a user runs it (each tree's own config, no edits): by the checkout DIR
(a git worktree of the baseline commit, e.g. 3e9ce64, run with ``PYTHONPATH=DIR``) and by this
tree, with an empty NLP cache (the compiles it starts in the background counted: this process
is their subreaper, so their CPU time is in the figures, and the wall time until the last one
ends is given too) and with the cache that run filled, interleaved ``--rounds`` times: wall and
CPU time (user + sys, the workers included), their ratio against the baseline, and whether the
reachable sets agree (this tree's a superset?).  A workload the baseline cannot run (no such
config: 3e9ce64 has no two-rope robot) shows this tree's figures only.  ``--small``: a reduced
grid (and two mu values of the study), to check the benchmark itself.  (With ``--config``, the
earlier form: that config's sweep by both trees, as it is.)
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import tempfile
import time
from pathlib import Path

from clio_reach.config import load_config, load_config_text
from clio_reach.sweeps.runner import run_sweep
from clio_reach.sweeps.store import load_results

ROOT = Path(__file__).resolve().parents[1]


def _iterations(out) -> dict:
    df = load_results(out)
    df = df[~df["mirrored"].astype(bool)]
    return {float(mu): int(g["iterations"].fillna(0).sum()) for mu, g in df.groupby("mu")}


def wall_configs():
    """(rough, flat) configs of the wall benchmark, from configs/rock-wall.toml's text (the
    workers re-read the text, so the variants are made as text)."""
    text = (ROOT / "configs" / "rock-wall.toml").read_text()
    text = text.replace("[sweep]\n", '[sweep]\nmirror = "no"\n', 1)
    flat = re.sub(r"\[scene\.wall\].*?(?=\[jump\])", "", text, flags=re.S)
    return (load_config_text(text, "rock-wall"), load_config_text(flat.replace('name = "rock-wall"', 'name = "plane-wall"'),
                                                                  "plane-wall"))


def _sweep_cost(cfg, jobs: int) -> tuple:
    """(wall time [s], targets solved, reachable, IPOPT iterations) of one sweep of ``cfg``."""
    with tempfile.TemporaryDirectory() as d:
        rep = run_sweep(cfg, Path(d) / "out", jobs=jobs, progress=False)
        its = sum(_iterations(Path(d) / "out").values())
    return (rep.wall_time_s, sum(r.solved_now for r in rep.per_mu), sum(r.reachable for r in rep.per_mu), its)


def bench_wall(jobs: int):
    rows = [(cfg.name, type(cfg.scene.wall).__name__, *_sweep_cost(cfg, jobs)) for cfg in wall_configs()]
    print(f"\n## Targets on the wall: rough height map vs the plane wall ({rows[0][3]} targets, {jobs} job(s))\n")
    print("| wall | kind | wall [s] | targets solved | reachable | s per target | IPOPT iterations per target |")
    print("|---|---|---|---|---|---|---|")
    for name, kind, t, solved, reach, its in rows:
        print(f"| {name} | {kind} | {t:.1f} | {solved} | {reach} | {t / max(solved, 1):.3f} | {its / max(solved, 1):.1f} |")
    (_, _, tr, sr, _, ir), (_, _, tf, sf, _, itf) = rows
    print(f"\nrough / flat cost per target: {(tr / sr) / (tf / sf):.2f}x wall time, "
          f"{(ir / sr) / max(itf / sf, 1e-9):.2f}x IPOPT iterations (goal: <= 2x)")


ROPES_GRID = ("y_m = { start = 0.0, stop = 7.0, step = 0.5 }", "z_m = { start = -12.0, stop = -2.1, step = 0.3 }")


def ropes_configs(compiled: bool = False):
    """(one rope, two ropes) configs of the rope benchmark: the values of the one-vs-two-ropes
    study, on the finer grid ROPES_GRID; ``compiled``: ``[ocp] compiled = true``, else false."""
    from clio_reach.sweeps.study import variant_configs

    text = _with_compiled((ROOT / "configs" / "one-vs-two-ropes.toml").read_text(), compiled)
    text = re.sub(r"^y_m = .*$", ROPES_GRID[0], text, count=1, flags=re.M)
    text = re.sub(r"^z_m = .*$", ROPES_GRID[1], text, count=1, flags=re.M)
    return [c for _, c in variant_configs(load_config_text(text, "one-vs-two-ropes"))]


def _by_verdict(cfg, jobs: int) -> tuple:
    """:func:`_sweep_cost` and the sweep's rows (not mirrored), for the per-verdict table."""
    with tempfile.TemporaryDirectory() as d:
        rep = run_sweep(cfg, Path(d) / "out", jobs=jobs, progress=False)
        df = load_results(Path(d) / "out")
    df = df[~df["mirrored"].astype(bool)]
    solved = sum(r.solved_now for r in rep.per_mu)
    return (rep.wall_time_s, solved, sum(r.reachable for r in rep.per_mu),
            int(df["iterations"].fillna(0).sum()), df)


def _nlp_sizes(cfg) -> str:
    """n_w / n_g of the fine and the screening NLP of a config."""
    from clio_reach.config import make_planner

    out = []
    for n in (cfg.ocp.n_intervals, cfg.sweep.screen_intervals):
        tr = make_planner(dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, n_intervals=n))).solver.tr
        out.append(f"N={n}: {tr.n_w} x {tr.n_g}")
    return ", ".join(out)


def bench_ropes(jobs: int, compiled: bool = False):
    cfgs = ropes_configs(compiled)
    if compiled:  # the NLPs compiled before the timed runs (their cache serves the workers)
        from clio_reach.sweeps.runner import compile_nlps

        from clio_reach.jump.compiled import foreground

        with foreground():
            for cfg in cfgs:
                compile_nlps(cfg)
    rows = [(len(cfg.robot.ropes), *_by_verdict(cfg, jobs)) for cfg in cfgs]
    print(f"\n## Targets on the wall: two ropes vs the first rope alone ({rows[0][2]} targets, {jobs} job(s)"
          f"{', compiled NLP derivatives' if compiled else ''})\n")
    print("| ropes | wall [s] | targets solved | reachable | s per target | IPOPT iterations per target "
          "| worker ms per iteration (all work) | NLP variables x rows |")
    print("|---|---|---|---|---|---|---|---|")
    for (k, t, solved, reach, its, _), cfg in zip(rows, cfgs):
        print(f"| {k} | {t:.1f} | {solved} | {reach} | {t / max(solved, 1):.3f} | {its / max(solved, 1):.1f} "
              f"| {1000 * t * jobs / max(its, 1):.1f} | {_nlp_sizes(cfg)} |")
    # where the time goes: a reachable target costs a full solve and a replay, one out of reach is
    # screened out on the coarse NLP (solve_time_s: a target's time in its worker, replay included)
    print("\n| ropes | verdict | targets | IPOPT iterations per target | s per target (worker) |")
    print("|---|---|---|---|---|")
    for k, _, _, _, _, df in rows:
        for status, g in df.groupby("status"):
            print(f"| {k} | {status} | {len(g)} | {g['iterations'].fillna(0).mean():.1f} "
                  f"| {g['solve_time_s'].fillna(0).mean():.3f} |")
    (_, t1, s1, _, i1, _), (_, t2, s2, _, i2, _) = rows
    print(f"\ntwo ropes / one rope cost per target: {(t2 / s2) / (t1 / s1):.2f}x wall time, "
          f"{(i2 / s2) / max(i1 / s1, 1e-9):.2f}x IPOPT iterations (goal: <= 2x)")


def _subreaper() -> None:
    """Make this process the subreaper of its descendants (Linux): a compile that a sweep starts
    in the background and that outlives it is reparented here, so that reaping it counts its CPU
    time (RUSAGE_CHILDREN)."""
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0)   # PR_SET_CHILD_SUBREAPER


def _reap_all() -> None:
    """Wait for every descendant reparented here (background compiles) to end."""
    import os

    while True:
        try:
            os.wait()
        except ChildProcessError:
            return


def _sweep_process(src: Path, config: Path, jobs: int, out: Path, cache: Path | None = None) -> tuple:
    """(wall [s], CPU user + sys of the process and its workers [s], rows, reachable target keys,
    IPOPT iterations, wall [s] until its background compiles ended) of one ``clio-reach sweep``
    by the package of checkout ``src``, in its own process; ``cache``: its ``$CLIO_REACH_CACHE``."""
    import os
    import resource
    import subprocess
    import sys
    import time

    env = dict(os.environ, PYTHONPATH=str(src))
    if cache is not None:
        env["CLIO_REACH_CACHE"] = str(cache)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "from clio_reach.cli import main; main()", "sweep", "--config",
                    str(config), "--jobs", str(jobs), "--out", str(out), "--fresh"],
                   env=env, cwd=src, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    _reap_all()
    settled = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    # a study (e.g. one-vs-two-ropes.toml's ropes) writes a dataset per value into out/<column>_<value>/
    folders = [out] if (out / "_clio_reach.json").is_file() else sorted(
        p for p in out.iterdir() if (p / "_clio_reach.json").is_file())
    rows, keys, its = 0, set(), 0
    for folder in folders:
        df = load_results(folder)
        tag = "" if folder == out else folder.name
        rows += len(df)
        keys |= {(tag, round(float(r.mu), 6), round(float(r.x_m), 6), round(float(r.y_m), 6), round(float(r.z_m), 6))
                 for r in df.itertuples() if r.status == "reachable"}
        its += int(df[~df["mirrored"].astype(bool)]["iterations"].fillna(0).sum())
    return wall, cpu, rows, keys, its, settled


def _interleaved(variants: dict, jobs: int, rounds: int, folder: Path) -> dict:
    """name -> [one :func:`_sweep_process` per round] of ``variants`` (name -> (source tree,
    config path)), each run in its own process, the variants in turn in every round."""
    runs = {name: [] for name in variants}
    for i in range(rounds):
        for k, (name, (src, config)) in enumerate(variants.items()):
            runs[name].append(_sweep_process(src, config, jobs, folder / f"{i}-{k}"))
    return runs


def _rounds_table(title: str, column: str, runs: dict, rows, base: str, ours: str):
    """The table of :func:`_interleaved` runs (in the order ``rows``) and the ratio base / ours."""
    print(f"\n## {title}\n")
    print(f"| {column} | wall [s] per round | CPU [s] per round | rows | reachable | IPOPT iterations |")
    print("|---|---|---|---|---|---|")
    for name in rows:
        rs = runs[name]
        print(f"| {name} | {' / '.join(f'{r[0]:.1f}' for r in rs)} | {' / '.join(f'{r[1]:.1f}' for r in rs)} "
              f"| {rs[0][2]} | {len(rs[0][3])} | {rs[0][4]} |")
    b, o = runs[base], runs[ours]
    wall = sum(r[0] for r in b) / sum(r[0] for r in o)
    cpu = sum(r[1] for r in b) / sum(r[1] for r in o)
    same = all(r[3] == b[0][3] for r in o + b)
    print(f"\n{base} / {ours}: {wall:.2f}x wall time, {cpu:.2f}x CPU time; the reachable sets "
          + ("agree" if same else f"differ: {len(o[0][3] ^ b[0][3])} targets"))


def bench_against(baseline: Path, config: Path, jobs: int, rounds: int):
    """The config's sweep by this tree and by the checkout ``baseline`` (e.g. a git worktree of
    commit 3e9ce64), interleaved ``rounds`` times in this run: wall and CPU time (the CPU time
    moves less with the load of a shared machine), and whether the reachable sets agree."""
    with tempfile.TemporaryDirectory() as d:
        config = _compiled_as_set(config, Path(d))
        runs = _interleaved({str(baseline): (baseline, config), "this tree": (ROOT, config)}, jobs, rounds, Path(d))
    _rounds_table(f"Sweep of {config.name}: this tree against {baseline}, {jobs} job(s), {rounds} interleaved round(s)",
                  "code", runs, ("this tree", str(baseline)), str(baseline), "this tree")


def _workloads(baseline: Path, ropes: bool, small: bool, folder: Path) -> list:
    """[(name, this tree's config, the baseline's or None)] of :func:`bench_as_shipped`."""
    def config(tree: Path, name: str, tag: str):
        path = tree / "configs" / name
        if not path.is_file():
            return None
        text = path.read_text()
        if name == "one-vs-two-ropes.toml":
            text = re.sub(r"^y_m = .*$", ROPES_GRID[0], text, count=1, flags=re.M)
            text = re.sub(r"^z_m = .*$", ROPES_GRID[1], text, count=1, flags=re.M)
        if small:
            text = re.sub(r"^y_m = .*$", "y_m = [0.0, 1.0, 2.0]", text, count=1, flags=re.M)
            text = re.sub(r"^z_m = .*$", "z_m = [-8.0, -10.0, -12.0]", text, count=1, flags=re.M)
            text = re.sub(r"^mu = \[(.*?),(.*?),.*\]", r"mu = [\1,\2]", text, count=1, flags=re.M)
        if text == path.read_text():
            return path
        out = folder / tag / name
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
        return out

    names = [("default sweep", "paper.toml"), ("friction study", "friction-study.toml")]
    if ropes:
        names.append(("two-rope wall (--ropes grid)", "one-vs-two-ropes.toml"))
    return [(label, config(ROOT, n, "ours"), config(baseline, n, "base")) for label, n in names]


def bench_as_shipped(baseline: Path, jobs: int, rounds: int, ropes: bool, small: bool, only: str = ""):
    """:data:`__doc__` (``--against DIR`` without ``--config``): each workload by the baseline,
    by this tree from an empty cache and by this tree cached, interleaved ``rounds`` times;
    ``only``: the workloads whose name starts with one of these comma-separated words."""
    import os

    _subreaper()
    load = os.getloadavg()
    print(f"\nload average at the start: {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} (1 / 5 / 15 min)")
    words = [w for w in only.split(",") if w]
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        for label, ours, base in _workloads(baseline, ropes, small, d):
            if words and not any(label.startswith(w) for w in words):
                continue
            runs = {"baseline": [], "empty cache": [], "cached": []}
            for i in range(rounds):
                cache = d / f"cache-{label[:7]}-{i}"
                here = d / f"{label[:7]}-{i}"   # each workload's own folders (a study writes one per value)
                if base is not None:
                    runs["baseline"].append(_sweep_process(baseline, base, jobs, here / "b", d / "base-cache"))
                runs["empty cache"].append(_sweep_process(ROOT, ours, jobs, here / "e", cache))
                runs["cached"].append(_sweep_process(ROOT, ours, jobs, here / "c", cache))
            _shipped_table(label, ours, base, runs, jobs, rounds)
    load = os.getloadavg()
    print(f"\nload average at the end: {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f}")


def _shipped_table(label, ours, base, runs, jobs, rounds):
    print(f"\n## {label} ({ours.name}, {jobs} job(s), {rounds} interleaved round(s))\n")
    print("| run | wall [s] per round | CPU [s] per round | wall until its compiles ended [s] | rows | reachable "
          "| against the baseline (wall / CPU) |")
    print("|---|---|---|---|---|---|---|")
    b = runs["baseline"]
    for name, rs in runs.items():
        if not rs:
            print(f"| {name} | – (the baseline has no {ours.name}) | | | | | |")
            continue
        ratio = "1" if name == "baseline" else (
            f"{sum(r[0] for r in b) / sum(r[0] for r in rs):.2f}x / {sum(r[1] for r in b) / sum(r[1] for r in rs):.2f}x"
            if b else "–")
        print(f"| {name} | {' / '.join(f'{r[0]:.1f}' for r in rs)} | {' / '.join(f'{r[1]:.1f}' for r in rs)} "
              f"| {' / '.join(f'{r[5]:.1f}' for r in rs)} | {rs[0][2]} | {len(rs[0][3])} | {ratio} |")
    ours_sets = [r[3] for r in runs["empty cache"] + runs["cached"]]
    same = all(k == ours_sets[0] for k in ours_sets)
    line = "this tree's runs reach the same set" if same else "this tree's runs differ among themselves"
    if b:
        lost = b[0][3] - ours_sets[0]
        gained = ours_sets[0] - b[0][3]
        line += (f"; against the baseline: {len(gained)} targets gained, {len(lost)} lost"
                 + (" (a superset)" if not lost else ""))
    print(f"\n{line}")


def _compiled_as_set(config: Path, folder: Path) -> Path:
    """``config``, or a copy in ``folder`` with ``[ocp] compiled = false`` when it does not set
    ``compiled``: a baseline before 3157e71 runs such a config interpreted, where this tree's
    default ("cached") would load what the NLP cache holds."""
    text = config.read_text()
    if re.search(r"(?m)^compiled\s*=", text):
        return config
    path = folder / config.name
    path.write_text(_with_compiled(text, False))
    return path


def _with_compiled(text: str, on: bool, solver: str | None = None) -> str:
    """A config's text with ``[ocp] compiled`` set to ``on`` and, if given, ``[ocp] solver``
    (the workers re-read the text)."""
    text = re.sub(r"(?m)^compiled\s*=.*\n", "", text)
    line = f"compiled = {'true' if on else 'false'}\n"
    if solver is not None:
        text = re.sub(r"(?m)^solver\s*=.*\n", "", text)
        line += f'solver = "{solver}"\n'
    return text.replace("[ocp]\n", f"[ocp]\n{line}", 1)


def bench_fatrop_sweep(config: Path, jobs: int, rounds: int, baseline: Path | None = None):
    """The config's sweep with IPOPT and with fatrop for its warm starts, both compiled (the
    NLPs compiled before the timed runs), IPOPT interpreted, and the checkout ``baseline``'s
    sweep of the config as it is, interleaved ``rounds`` times in this run, each in its own
    process."""
    from clio_reach.jump.compiled import foreground
    from clio_reach.sweeps.runner import compile_nlps

    with tempfile.TemporaryDirectory() as d:
        variants = {} if baseline is None else {str(baseline): (baseline, _compiled_as_set(config, Path(d)))}
        for name, solver, compiled in (("IPOPT, interpreted", "ipopt", False), ("IPOPT, compiled", "ipopt", True),
                                       ("fatrop, compiled", "fatrop", True)):
            path = Path(d) / f"{solver}-{compiled}-{config.name}"
            path.write_text(_with_compiled(config.read_text(), compiled, solver))
            variants[name] = (ROOT, path)
            t0 = time.perf_counter()
            with foreground():
                n = compile_nlps(load_config(path))
            if compiled:
                print(f"{name}: compiled {n} NLP(s) before the runs in {time.perf_counter() - t0:.1f} s")
        runs = _interleaved(variants, jobs, rounds, Path(d))
    _rounds_table(f"Sweep of {config.name}: fatrop for the warm starts against IPOPT, {jobs} job(s), "
                  f"{rounds} interleaved round(s)", "solver", runs, list(runs), "IPOPT, compiled",
                  "fatrop, compiled")
    if baseline is not None:
        o, b = runs["fatrop, compiled"], runs[str(baseline)]
        print(f"{baseline} / fatrop, compiled: {sum(r[0] for r in b) / sum(r[0] for r in o):.2f}x wall "
              f"time, {sum(r[1] for r in b) / sum(r[1] for r in o):.2f}x CPU time")


def bench_compiled(config: Path, jobs: int, rounds: int):
    """The config's sweep with its NLP's derivatives interpreted and compiled (``[ocp] compiled``,
    :mod:`clio_reach.jump.compiled`; compiled once before the timed runs, which load the
    cache), interleaved ``rounds`` times in this run, each in its own process."""
    from clio_reach.jump.compiled import foreground
    from clio_reach.sweeps.runner import compile_nlps

    with tempfile.TemporaryDirectory() as d:
        variants = {}
        for name, on in (("interpreted", False), ("compiled (cached)", True)):
            path = Path(d) / f"{'c' if on else 'i'}-{config.name}"
            path.write_text(_with_compiled(config.read_text(), on))
            variants[name] = (ROOT, path)
        t0 = time.perf_counter()
        with foreground():
            n = compile_nlps(load_config(variants["compiled (cached)"][1]))
        print(f"\ncompiled {n} NLP(s) before the runs in {time.perf_counter() - t0:.1f} s (0: all cached)")
        runs = _interleaved(variants, jobs, rounds, Path(d))
    _rounds_table(f"Sweep of {config.name}: compiled against interpreted derivatives, {jobs} job(s), "
                  f"{rounds} interleaved round(s)", "NLP functions", runs, list(runs), "interpreted",
                  "compiled (cached)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default=None, help="(default configs/paper.toml)")
    ap.add_argument("--small", action="store_true", help="--against: a reduced grid, to check the benchmark")
    ap.add_argument("--only", default="", help="--against: only these workloads (comma-separated: default, "
                                               "friction, two-rope)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--mu", type=float, default=None)
    ap.add_argument("--study", action="store_true",
                    help="configs/friction-study.toml with --jobs only, one row per mu")
    ap.add_argument("--wall", action="store_true",
                    help="configs/rock-wall.toml's targets on its rough wall and on the plane wall, per-target cost")
    ap.add_argument("--ropes", action="store_true",
                    help="configs/one-vs-two-ropes.toml's wall with one rope and with two, ~1000 targets, per-target cost")
    ap.add_argument("--against", type=Path, default=None,
                    help="a checkout (e.g. a git worktree of commit 3e9ce64) whose sweep of --config runs interleaved "
                         "with this tree's: wall and CPU time, reachable sets")
    ap.add_argument("--rounds", type=int, default=2, help="interleaved rounds of --against / --compiled")
    ap.add_argument("--fatrop", action="store_true",
                    help="the sweep of --config with IPOPT and with fatrop for the warm starts, both compiled, "
                         "interleaved (with --against: the baseline's too)")
    ap.add_argument("--compiled", action="store_true",
                    help="the sweep of --config with compiled ([ocp] compiled) and interpreted NLP derivatives, interleaved")
    a = ap.parse_args()
    if a.against is not None and a.config is None and not (a.fatrop or a.compiled):
        bench_as_shipped(a.against.resolve(), a.jobs, a.rounds, a.ropes, a.small, a.only)
        return
    a.config = a.config or str(ROOT / "configs" / "paper.toml")
    if a.ropes:
        bench_ropes(a.jobs, a.compiled)
        return
    if a.fatrop:
        bench_fatrop_sweep(Path(a.config).resolve(), a.jobs, a.rounds,
                           None if a.against is None else a.against.resolve())
        return
    if a.compiled:
        bench_compiled(Path(a.config).resolve(), a.jobs, a.rounds)
        return
    if a.against is not None:
        bench_against(a.against.resolve(), Path(a.config).resolve(), a.jobs, a.rounds)
        return
    if a.ropes:
        bench_ropes(a.jobs)
        return
    if a.wall:
        bench_wall(a.jobs)
        return
    cfg = load_config(ROOT / "configs" / "friction-study.toml" if a.study else a.config)
    if a.mu is not None:
        cfg = dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, mu=(a.mu,)))
    rows = []
    for jobs in ([a.jobs] if a.study else sorted({1, a.jobs})):
        with tempfile.TemporaryDirectory() as d:
            rep = run_sweep(cfg, Path(d) / "out", jobs=jobs, progress=False)
            its = _iterations(Path(d) / "out")
        solved = sum(r.solved_now for r in rep.per_mu)
        warm = sum(r.warm_started for r in rep.per_mu)
        rows.append((jobs, rep.wall_time_s, solved, sum(r.reachable for r in rep.per_mu),
                     100.0 * warm / max(solved, 1), sum(r.holes_closed for r in rep.per_mu), sum(its.values()),
                     rep, its))
    t1 = rows[0][1] * rows[0][0]
    print(f"\n## Sweep of {cfg.name} ({len(cfg.sweep.grid)} grid targets, mu = {list(cfg.sweep.mu)})\n")
    print("| jobs | wall [s] | targets solved | targets/s | reachable rows | warm-started [%] | holes closed "
          "| IPOPT iterations | parallel efficiency |")
    print("|---|---|---|---|---|---|---|---|---|")
    for jobs, t, solved, reach, warm, holes, its, _, _ in rows:
        eff = f"{100 * t1 / (jobs * t):.0f} %" if not a.study else "–"
        print(f"| {jobs} | {t:.1f} | {solved} | {solved / t:.1f} | {reach} | {warm:.1f} | {holes} | {its} | {eff} |")
    if a.study:
        rep, its = rows[-1][7], rows[-1][8]
        print("\n| mu | wall [s] | reachable rows | holes closed | IPOPT iterations |")
        print("|---|---|---|---|---|")
        for r in rep.per_mu:
            print(f"| {r.mu:g} | {r.wall_time_s:.1f} | {r.reachable} | {r.holes_closed} | {its.get(float(r.mu), 0)} |")


if __name__ == "__main__":
    main()
