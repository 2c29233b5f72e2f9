"""Where a fatrop iteration goes, and what the Hessian would cost built interval by interval.

For the fine far NLP of configs/paper.toml (one rope) and of the two-rope wall
(configs/one-vs-two-ropes.toml with two ropes), in one process, compiled (``clio-reach
compile`` first: the libraries are compiled here when the cache lacks them):

1. **fatrop's split of an iteration** (its own statistics: ``compute_sd`` its linear algebra,
   ``eval_hess`` / ``eval_jac`` the compiled Hessian of the Lagrangian and constraint Jacobian,
   with the interface's copies) over the warm chain steps of a short chain of targets, planned
   twice (the second pass counted: the first maps the libraries' pages in).
2. **The Hessian as the cache holds it** (the library's ``nlp_hess_l``: one straight-line C
   function, an operation a line): its SX operations, its library's machine code (every function
   of the NLP; the Hessian is most of it), and one evaluation timed
   alone in a loop (its code stays in the caches) and after writing ``PRESSURE_MB`` of memory
   between evaluations (a solve's other work between two Hessians does the same: the Jacobian,
   fatrop's linear algebra, the screening NLP's functions, the replay).
3. **The same Hessian built stage by stage** (:func:`stage_functions`): fatrop's stage-wise
   NLP has a block-diagonal Hessian, each block d2/dz_k2 (lam_k' g_k + sigma f) a function of
   the stage's own variables; the stages whose functions are the same (every flight interval)
   share one, mapped over them (``map(..., "serial")``: one copy of its code, a loop in C), and
   the blocks are assembled into the Hessian (checked against the flat one at a random point);
   compiled here at the cache's flags: its operations, machine code, compile time and the same
   two timings.

What it shows (benchmarks/RESULTS.md, tenth session): in a solve the flat Hessian takes the
time of its code fetched from memory, several times its arithmetic's; built stage by stage, the
same operations have a fraction of the code.

    python benchmarks/bench_hessian.py [--pressure-mb 16] [--repeats 300]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

PRESSURE_MB = 16
STATS = ("compute_sd_time", "eval_hess_time", "eval_jac_time", "eval_cv_time", "eval_grad_time",
         "eval_obj_time", "time_total")


def workloads():
    """(name, config, a chain of targets [m] from its lift-off point) of the two NLPs."""
    from bench_sweep import ropes_configs
    from clio_reach.config import load_config
    from clio_reach.physics.targets import target_point

    paper = load_config(ROOT / "configs" / "paper.toml")
    two = ropes_configs(compiled=True)[1]
    wall = [tuple(target_point(two, two.sweep.grid.standoff_m, y, -8.0)) for y in np.arange(2.0, 5.01, 0.5)]
    return [("paper.toml (one rope)", paper, [(0.754, y, -14.0) for y in np.arange(0.0, 2.01, 0.25)]),
            ("two-rope wall", two, wall)]


def fatrop_split(cfg, fine, screen, targets) -> dict:
    """fatrop's statistics summed over the warm fatrop solves of the fine NLP along a chain
    of ``targets`` (a task of a sweep: hard limits armed, so the solves run in this process)."""
    from clio_reach.jump import hard_limit
    from clio_reach.jump import solver as solver_mod
    from clio_reach.jump.pipeline import plan_target
    from clio_reach.jump.warm_start import ChainState

    total = {k: 0.0 for k in STATS} | {"iterations": 0}
    solve0 = solver_mod.JumpSolver._solve_fatrop

    def solve(self, far, args, start, max_iter):
        out = solve0(self, far, args, start, max_iter)
        if self is fine.solver and start in ("warm", "seed"):
            st = self._call(self.fatrop_solver(start, max_iter, far)[0]).stats().get("fatrop", {})
            total["iterations"] += int(st.get("iterations_count", 0))   # (fatrop reports no call counts)
            for k in STATS:
                total[k] += float(st.get(k, 0.0))
        return out

    solver_mod.JumpSolver._solve_fatrop = solve
    hard_limit.arm(3600.0)
    try:
        for _ in range(2):   # the first pass maps the libraries' pages in (not counted)
            state = ChainState()
            for key in total:
                total[key] = 0
            for q in targets:
                out = plan_target(fine, screen, np.asarray(cfg.p0_m, float), np.asarray(q, float),
                                  cfg.sweep.mu[0], warm=state)
                state = state.after(out)
    finally:
        hard_limit.cancel()
        solver_mod.JumpSolver._solve_fatrop = solve0
    return total


def timed(call, args, repeats: int, pressure_mb: int) -> float:
    """Mean seconds of ``call.positional(*args)``, with ``pressure_mb`` MB written between calls."""
    buf = np.zeros(max(pressure_mb, 1) * 1024 * 1024 // 8)
    for _ in range(10):
        call.positional(*args)
    total = 0.0
    for _ in range(repeats):
        if pressure_mb:
            buf += 1.0
        t0 = time.perf_counter()
        call.positional(*args)
        total += time.perf_counter() - t0
    return total / repeats


def text_size(so: Path) -> int:
    out = subprocess.run(["size", str(so)], capture_output=True, text=True, check=True).stdout.split()
    return int(out[6])


def derived_hessian(L) -> ca.Function:
    """CasADi's Hessian of the Lagrangian of the stage-wise NLP ``L.nlp``, as fatrop derives it."""
    opts = {"structure_detection": "manual", "N": L.N, "nx": L.nx, "nu": L.nu, "ng": L.ng}
    return ca.nlpsol("functions", "fatrop", L.nlp, opts).get_function("nlp_hess_l")


def flat_hessian(solver, derived, repeats, pressure_mb) -> dict:
    """The cached library's Hessian of the fine far NLP of ``solver`` (``derived``: the same
    function interpreted): its operations, code, two timings."""
    from clio_reach.jump.buffered import BufferedCall
    from clio_reach.jump.compiled import fatrop_library, nlp_key

    solver.fatrop_solver("warm", 40, True)   # compiles the library when the cache lacks it
    L = solver.layout(True)
    so = fatrop_library(None, L.key or nlp_key(L.nlp))
    call = BufferedCall(ca.external("nlp_hess_l", str(so)))
    rng = np.random.default_rng(0)
    args = [rng.normal(size=call.f.size1_in(0)), rng.normal(size=call.f.size1_in(1)), 1.0,
            rng.normal(size=call.f.size1_in(3))]
    return {"operations": derived.n_instructions(), "code_kb": text_size(so) / 1024, "compile_s": None,
            "alone_us": 1e6 * timed(call, args, repeats, 0), "pressed_us": 1e6 * timed(call, args, repeats, pressure_mb)}


def stage_functions(L):
    """The Hessian of the Lagrangian sigma f + lam' g of the stage-wise NLP ``L.nlp`` stage by stage:
    for each stage k (fatrop's order: x_k, u_k, then its gap and path rows) the block of
    d2/dz_k2 (lam_k' g_k + sigma f) as an SX function of (z_k, lam_k, sigma, p), and the stages
    grouped where those functions are the same (the same serialised algorithm): [(function,
    [(stage, first variable, first row)]), ...].  Raises ValueError where a block depends on
    another stage's variables (the Hessian is then not block diagonal)."""
    x, p, g, f = L.nlp["x"], L.nlp["p"], L.nlp["g"], L.nlp["f"]
    nx, nu, ng, n = list(L.nx), list(L.nu), list(L.ng), L.N
    sigma = ca.SX.sym("sigma")
    groups: dict = {}
    col = row = 0
    for k in range(n + 1):
        nz, nr = nx[k] + nu[k], (nx[k + 1] if k < n else 0) + ng[k]
        zk, lam = x[col:col + nz], ca.SX.sym("lam", nr)
        block = ca.hessian(ca.dot(lam, g[row:row + nr]) + sigma * f, zk)[0]
        rest = ca.vertcat(x[:col], x[col + nz:])
        if rest.numel() and ca.depends_on(block, rest):
            raise ValueError(f"stage {k}'s Hessian block depends on other stages' variables")
        z = ca.SX.sym("z", nz)
        fn = ca.Function("stage_hessian", [z, lam, sigma, p], [ca.substitute(block, zk, z)])  # one name:
        groups.setdefault(fn.serialize(), [fn, []])[1].append((k, col, row))   # the algorithm compares
        col, row = col + nz, row + nr
    return [(fn, members) for fn, members in groups.values()]


def staged_hessian(L, derived, repeats, pressure_mb) -> dict:
    """The fine far NLP's Hessian of the Lagrangian assembled from :func:`stage_functions` (each
    group's function mapped over its stages: one copy of its code, a loop), compiled here at the
    cache's flags; checked against ``derived`` (the flat one) at a random point."""
    from clio_reach.jump.buffered import BufferedCall
    from clio_reach.jump.compiled import FLAGS, compiler

    groups = stage_functions(L)
    X, P = ca.MX.sym("x", L.nlp["x"].numel()), ca.MX.sym("p", L.nlp["p"].numel())
    LF, LG = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", L.nlp["g"].numel())
    blocks = {}
    for fn, members in groups:
        nz, nr = fn.size1_in(0), fn.size1_in(1)
        zs = ca.horzcat(*[X[c:c + nz] for _, c, _ in members])
        ls = ca.horzcat(*[LG[r:r + nr] for _, _, r in members]) if nr else ca.MX(0, len(members))
        out = fn.map(len(members), "serial")(zs, ls, LF, P)
        for (k, _, _), b in zip(members, ca.horzsplit(out, nz)):
            blocks[k] = b
    h = ca.diagcat(*[blocks[k] for k in sorted(blocks)])
    staged = ca.Function("staged_hessian", [X, P, LF, LG], [h])
    rng = np.random.default_rng(1)
    args = [rng.normal(size=X.numel()), rng.normal(size=P.numel()), 1.0, rng.normal(size=LG.numel())]
    h_flat = derived(*args)[1].full()
    h_staged = staged(*args).full()
    error = float(np.max(np.abs(h_flat - h_staged)) / max(np.max(np.abs(h_flat)), 1e-300))
    with tempfile.TemporaryDirectory(prefix="bench-hessian-") as tmp:
        gen = ca.CodeGenerator("staged_hessian.c", {"with_header": False})
        gen.add(staged)
        gen.generate(tmp + "/")
        so = Path(tmp) / "staged_hessian.so"
        t0 = time.perf_counter()
        subprocess.run([compiler(), *FLAGS, "-fPIC", "-shared", "-o", str(so), str(Path(tmp) / "staged_hessian.c"),
                        "-lm"], check=True)
        compile_s = time.perf_counter() - t0
        call = BufferedCall(ca.external("staged_hessian", str(so)))
        return {"operations": sum(fn.n_instructions() * len(m) for fn, m in groups),
                "unique": sum(fn.n_instructions() for fn, _ in groups), "groups": [len(m) for _, m in groups],
                "code_kb": text_size(so) / 1024, "compile_s": compile_s, "error": error,
                "alone_us": 1e6 * timed(call, args, repeats, 0),
                "pressed_us": 1e6 * timed(call, args, repeats, pressure_mb)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pressure-mb", type=int, default=PRESSURE_MB)
    ap.add_argument("--repeats", type=int, default=300)
    a = ap.parse_args()
    from clio_reach.jump import compiled
    from clio_reach.sweeps.chains import target_planners

    rows_split, rows_h, notes = [], [], []
    with compiled.foreground():
        for name, cfg, targets in workloads():
            fine, screen = target_planners(cfg)[:2]
            L = fine.solver.layout(True)
            derived = derived_hessian(L)
            flat = flat_hessian(fine.solver, derived, a.repeats, a.pressure_mb)
            split = fatrop_split(cfg, fine, screen, targets)
            per = {k: 1e6 * v / max(split["iterations"], 1) for k, v in split.items() if k in STATS}
            rest = per["time_total"] - per["compute_sd_time"] - per["eval_hess_time"] - per["eval_jac_time"]
            rows_split.append(f"| {name} | {split['iterations']} | {per['time_total']:.0f} | {per['compute_sd_time']:.0f} | "
                              f"{per['eval_hess_time']:.0f} | {per['eval_jac_time']:.0f} | {rest:.0f} |")
            staged = staged_hessian(L, derived, a.repeats, a.pressure_mb)
            notes.append(f"{name}: stages grouped {staged['groups']}, {staged['unique']:,} SX operations in the "
                         f"groups' functions, the staged Hessian equal to the flat one to {staged['error']:.1e} "
                         f"(relative, at a random point)")
            for kind, r in (("the library's Hessian (flat)", flat), ("the Hessian stage by stage", staged)):
                c = "" if r["compile_s"] is None else f"{r['compile_s']:.1f}"
                rows_h.append(f"| {name} | {kind} | {r['operations']:,} | {r['code_kb']:,.0f} | {c} | "
                              f"{r['alone_us']:.0f} | {r['pressed_us']:.0f} |")
    print("\n## fatrop's iteration, warm chain steps of the fine NLP (µs an iteration)\n")
    print("| NLP | iterations | total | search direction | Hessian | Jacobian | the rest |")
    print("|---|---|---|---|---|---|---|")
    print("\n".join(rows_split))
    print(f"\n## One evaluation of the Hessian [µs], alone and after {a.pressure_mb} MB written\n")
    print("| NLP | function | SX operations | its library's code [KB] | compile [s] | alone | after the writes |")
    print("|---|---|---|---|---|---|---|")
    print("\n".join(rows_h))
    print("\n" + "\n".join(f"- {n}" for n in notes))


if __name__ == "__main__":
    main()
