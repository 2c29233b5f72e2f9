"""fatrop on the stage-wise jump NLP (issue 16, "Levers to measure"): a measurement, not production.

Before ``[ocp] solver = "fatrop"`` every jump was one IPOPT (MUMPS) solve of the NLP of :func:`clio_reach.jump.ocp.build_transcription`,
whose decision vector keeps the globals first (tf, the push (Fun, Fut), the Fr block) and the
states after them.  fatrop (CasADi ``nlpsol(..., "fatrop", ...)``) is a structure-exploiting
interior-point method for optimal control: a Riccati recursion per iteration instead of a
sparse LDL^T, but it wants the NLP stage by stage.  This benchmark takes that stage-wise
variant of the same NLP (below) and solves the paper's jumps with

(a) today's production :class:`~clio_reach.jump.solver.JumpSolver` (IPOPT, MUMPS; the far variant
    where the production uses it),
(b) IPOPT on the stage-wise NLP (the same IPOPT options as (a)),
(c) fatrop on the stage-wise NLP (``structure_detection = "manual"``),

cold (the first of the production's cold starts that gives it a verified plan) and warm (from
the same solver's solution of a neighbour one grid step of X, 0.377 m, away: Z - 0.377 m, else
Z + 0.377, X - 0.377, X + 0.377, the first the production verifies), then along two sweep
chains, each step warm from the same solver's previous solution; per solver: iterations, CPU
per solve (``time.process_time``, median of ``--repeats`` after one untimed call), CPU per
iteration, of it the solver's own share (the total less CasADi's NLP-function evaluations,
``t_proc_nlp_*``), the optimal cost J, tf, push and Fr against (a), the replayed landing point
against (a)'s and whether the plan verifies by the production's replay
(:meth:`clio_reach.jump.planner.Planner.finish`).  ``--jit [FLAGS]``: every solver, (a)
included, with its NLP functions compiled by CasADi's JIT (default -O1, ~40-60 s per solver).

The stage-wise NLP is the production's (:mod:`clio_reach.jump.stages`, derived from the
transcription: x_k = (p_k, v_k, tf_k), the push a control of stage 0, the gap rows negated),
which ``[ocp] solver = "fatrop"`` solves in sweeps (``bench_sweep.py --fatrop``).  Until the
production had it, this benchmark wrote its own copy for configs/paper.toml alone (shooting,
dirac pulse, 2-D push, point targets), without the soft row |p(tf) - pf|^2 (free in the
"hard" mode); the measurements below are of that copy, the same NLP but for that row.
The targets: the paper's five jumps of configs/experiments.toml, solved in configs/paper.toml
(plain wall).

Measured (``make bench-fatrop`` then ``bench_fatrop.py --jit``, 21:14-21:18, CasADi 3.8.2 and
libfatrop 1.1.8 as the venv installs them; the 2-core machine shared with other helpers, load
average 1.8 -> 2.9; CPU, medians; "own": the solver's share, without the NLP functions):

=====================================  ===========  ===========  ===========  ===========
                                       (a) prod.    (b) IPOPT    (c) fatrop   (c) / (a)
=====================================  ===========  ===========  ===========  ===========
cold, 4 jumps: ms per solve            43.2         50.4         30.9         0.71
cold: ms per iteration (own)           1.31 (0.82)  1.68 (0.92)  0.96 (0.23)  0.73 (0.27)
cold: median iterations                32.5         32.5         32
cold: Hessian, us per call             348          613          603
warm, 17 steps: ms per solve           15.9         17.7         14.5         0.91
warm: ms per iteration (own)           1.42 (0.93)  1.72 (0.95)  1.01 (0.26)  0.71 (0.28)
warm: median iterations                11           11           14
``--jit -O1`` (every solver compiled, the next run):
cold: ms per solve                     32.4         33.1         13.3         0.41
cold: ms per iteration (own)           1.00 (0.77)  1.01 (0.78)  0.42 (0.19)  0.42 (0.25)
cold: Hessian, us per call             149          143          164
warm: ms per solve                     13.0         12.7         7.2          0.55
warm: ms per iteration (own)           1.16 (0.91)  1.18 (0.93)  0.47 (0.24)  0.41 (0.26)
=====================================  ===========  ===========  ===========  ===========

The 12 m jump (first): cold 47.7 ms (a) -> 35.9 ms (c); compiled 37.1 ms (a) -> 15.0 ms (c), 37
iterations each.  The 4 jumps: first, exp1-3; exp4, from p0 = (0.63, 2.35, -7.5) on the plain
wall, is not reachable: all three stop at the same point (IPOPT "Infeasible_Problem_Detected",
fatrop return 1, J within 1e-8).  The 17 warm steps: the 4 neighbours and the 13 chain steps that
every solver converged warm (spine: 113 iterations for (a) and (b), 143 for (c); branch: 64, 64,
71).  Every plan (a) verifies, (b) and (c) verify too; against (a) cold: |J - J_a| <= 4.8e-8
(tol 1e-8), |tf - tf_a| <= 7.7e-7 s, push <= 3e-6 N, Fr <= 5e-5 N, replayed landing points
<= 5.2e-8 m apart (as far as (a)'s own warm plan from its cold one).  On the branch chain fatrop
converged one warm step that both IPOPT runs failed (6 of 6 against 5).

What it says:

* fatrop's own work per iteration (the Riccati recursion, line search, barrier updates) is
  0.19-0.26 ms against IPOPT + MUMPS's 0.77-0.93 ms on the same NLP: 3.5-4x less, with the same
  iterations cold (37 on the 12 m jump, as IPOPT).  IPOPT itself gains nothing from the order.
* Interpreted (CasADi's SX virtual machine), the NLP functions then dominate fatrop's iteration
  (0.73 of 0.96 ms), and the stage-wise Hessian costs 600 us per call against the production's
  350 us at the same instruction count (132 478 against 131 409; the work vector is 284 against
  5857 entries): (b) is 1.2x slower than (a) and (c) gains 0.71x cold, 0.91x warm, short of
  issue 16's goal.  Compiled, both Hessians cost ~150 us per call, and fatrop + JIT takes 13.3 ms
  per cold jump (0.41x compiled IPOPT; 0.31x the 43.2 ms of today's interpreted production in
  the run before) and 7.2 ms per warm step (0.55x; 0.45x today's 15.9 ms): within issue 16's
  20 ms cold / 8 ms warm for the solve (the replay comes on top).
* Warm starts: CasADi's fatrop interface passes no multipliers to fatrop (lam_x0 / lam_g0 are
  ignored: the same 22 iterations and iterates from a neighbour's point with or without them), and libfatrop 1.1.8 has
  no ``warm_start_init_point`` (CasADi: "Fatrop option not supported"), so a warm start is primal
  only and needs 14 iterations where IPOPT with duals needs 11.  Warm options, measured over 15
  chain steps (spine + branch, each from the production's optimum of the previous target):
  fatrop's defaults 344 iterations; mu_init 1e-3 + bound_push 1e-6: 322; mu_init 1e-2 +
  bound_push = bound_frac = 1e-4: 292 (kept, no failure); mu_init 1e-4 / 1e-5 with pushes 1e-4 to
  1e-8: 202-275 iterations but 1-2 of 15 steps failed (a one-off scan, not kept as code).  Cold:
  the defaults, 37 iterations on the 12 m jump (mu_init 0.1: 37 too; 1: 34; 100: 94).

Integrated since (``[ocp] solver = "fatrop"``, :class:`~clio_reach.jump.solver.JumpSolver`): the
layout comes from any transcription (:mod:`clio_reach.jump.stages`), fatrop solves the starts
from a plan and the miss-distance solves from a guess, IPOPT the hard terminal constraint from a
guess (there fatrop failed where IPOPT did not), each kind of start with fatrop options of its
own (``FATROP_STARTS``, measured over whole sweeps), and with ``compiled`` the NLP and its
functions are compiled once per NLP into one library that every option set's solver is built on
(:func:`clio_reach.jump.compiled.fatrop_oracle`; this benchmark's ``--jit`` compiles each solver
with CasADi's JIT instead, the same generated functions).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from clio_reach.config import load_config, make_planner
from clio_reach.jump.solver import FATROP_WARM, WARM_MAX_ITER, JumpSolver, Solution
from clio_reach.jump.stages import StageLayout

ROOT = Path(__file__).resolve().parents[1]
STEP_M = 0.377  # the warm start's neighbour: the target moved by one grid step of X [m] ...
NEIGHBOURS = [(0.0, 0.0, -STEP_M), (0.0, 0.0, STEP_M), (-STEP_M, 0.0, 0.0), (STEP_M, 0.0, 0.0)]  # ... the first verified
MU = 0.7
# fatrop's options (libfatrop 1.1.x as CasADi 3.8 ships it: no warm_start_init_point, and the
# CasADi interface passes no multipliers in; a warm start is primal only): the cold set is
# the production's tolerance and cap, fatrop's defaults otherwise; the warm set: the barrier
# parameter and bound push of the production's chain steps (FATROP_WARM) and its warm-solve
# cap (WARM_MAX_ITER)
FATROP_OPTIONS = {"cold": {"print_level": 0, "tol": 1e-8, "max_iter": 300},
                  "warm": {**FATROP_WARM, "max_iter": WARM_MAX_ITER}}


@dataclass
class StageNLP:
    """The production's stage-wise NLP (:func:`clio_reach.jump.stages.stage_layout`) with the
    bounds of the "hard" mode, and the maps between its decision vector and the production's."""

    layout: StageLayout

    def __post_init__(self):
        L = self.layout
        self.nlp, self.N, self.nx, self.nu, self.ng = L.nlp, L.N, L.nx, L.nu, L.ng
        self.lbx, self.ubx = L.lbz, L.ubz

    def bounds(self, js: JumpSolver, far: bool):
        lbg, ubg = js.bounds_g("hard")
        rows = js.tr.far_rows if far else slice(None)
        self.lbg, self.ubg = self.layout.bounds_g(lbg[rows], ubg[rows])
        return self

    def from_production(self, js: JumpSolver, w: np.ndarray) -> np.ndarray:
        return self.layout.to_z(w)

    def to_production(self, js: JumpSolver, z: np.ndarray) -> np.ndarray:
        return self.layout.to_w(z)


def build_stagewise(js: JumpSolver, landing: bool = True) -> StageNLP:
    """The stage-wise variant of ``js.tr`` (``landing=False``: of its far variant), with the
    production's parameter vector (:meth:`JumpSolver.parameters`): the production's own layout."""
    return StageNLP(js.layout(not landing)).bounds(js, not landing)


@dataclass
class Run:
    """One solve: its result and its cost."""

    z: np.ndarray        # the solver's own decision vector
    lam_x: np.ndarray
    lam_g: np.ndarray
    w: np.ndarray        # the production layout's
    status: str
    success: bool
    iterations: int
    cpu_s: float         # median CPU [s] over the repeats
    fun_cpu_s: float     # of it in CasADi's NLP-function evaluations (same run as cpu_s's median)
    hess_call_s: float   # CPU [s] per call of the Lagrangian's Hessian (same run)
    cost: float


def eval_share_s(stats: dict) -> tuple[float, float]:
    """CPU [s] of the NLP-function evaluations of one nlpsol call (CasADi's t_proc_nlp_*), and
    per call of the Hessian [s]."""
    hess = float(stats.get("t_proc_nlp_hess_l", 0.0)) / max(int(stats.get("n_call_nlp_hess_l", 0)), 1)
    return sum(float(v) for k, v in stats.items() if k.startswith("t_proc_nlp_")), hess


def timed(call, repeats: int):
    """(result of the last call, median CPU [s], the eval share of the median call [s])."""
    call()  # untimed: the first call of a solver pays its allocations
    cpu, out = [], None
    for _ in range(repeats):
        t0 = time.process_time()
        out = call()
        cpu.append((time.process_time() - t0, out))
    cpu.sort(key=lambda c: c[0])
    med = cpu[len(cpu) // 2]
    return out, med[0], med[1][-1]


def jit_options(flags: str) -> dict:
    """nlpsol options that compile the NLP's functions with the system's C compiler (CasADi JIT)."""
    # the sources and objects go into a temporary directory, removed right after the build
    # (:func:`compiled_nlpsol`; the loaded library stays mapped), so CasADi must not clean up
    return {"jit": True, "compiler": "shell", "jit_cleanup": False,
            "jit_options": {"flags": flags.split(), "verbose": False, "cleanup": False}}


def compiled_nlpsol(name, plugin, nlp, opts):
    """ca.nlpsol in a temporary working directory (the JIT's C sources are written there)."""
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        try:
            return ca.nlpsol(name, plugin, nlp, opts)
        finally:
            os.chdir(cwd)


class CompiledJumpSolver(JumpSolver):
    """The production's JumpSolver with its NLP functions compiled (``--jit``): its own IPOPT
    option sets plus :func:`jit_options` (its first solver's derivatives serve the later ones)."""

    jit: dict = {}

    def _ipopt_options(self, warm, max_iter=None, precise=False):
        return {**super()._ipopt_options(warm, max_iter, precise), **self.jit}

    def solver(self, warm, max_iter=None, far=False, precise=False):
        cwd = os.getcwd()
        with tempfile.TemporaryDirectory() as tmp:
            os.chdir(tmp)
            try:
                return super().solver(warm, max_iter, far, precise)
            finally:
                os.chdir(cwd)


class StageSolvers:
    """IPOPT and fatrop on the stage-wise NLP of one JumpSolver (both variants, built lazily);
    ``jit``: :func:`jit_options` or {} (IPOPT: the first solver's derivatives, compiled once, serve
    the later ones of the same variant)."""

    def __init__(self, js: JumpSolver, fatrop_opts: dict, log, jit: dict | None = None):
        self.js = js
        self.fatrop_opts = fatrop_opts
        self.log = log
        self.jit = jit or {}
        self._nlp, self._solvers, self._derivatives = {}, {}, {}

    def nlp(self, landing: bool) -> StageNLP:
        if landing not in self._nlp:
            self._nlp[landing] = build_stagewise(self.js, landing)
        return self._nlp[landing]

    def solver(self, kind: str, warm: bool, landing: bool):
        key = (kind, warm, landing)
        if key not in self._solvers:
            st = self.nlp(landing)
            t0 = time.perf_counter()
            if kind == "ipopt":
                opts = dict(self.js._ipopt_options(warm))  # the production's option sets
                for k in ("jit", "compiler", "jit_options"):
                    opts.pop(k, None)
                plugin = "ipopt"
            else:
                fopts = dict(self.fatrop_opts["cold"])
                if warm:
                    fopts.update(self.fatrop_opts["warm"])
                opts = {"structure_detection": "manual", "N": st.N, "nx": st.nx, "nu": st.nu, "ng": st.ng,
                        "fatrop": fopts, "print_time": False}
                plugin = "fatrop"
            opts.update(self.jit)
            opts.update(self._derivatives.get((kind, landing), {}))
            self._solvers[key] = compiled_nlpsol(f"stage_{kind}", plugin, st.nlp, opts)
            if kind == "ipopt":  # fatrop's nlpsol takes no derivative functions: each compiles its own
                self._derivatives.setdefault((kind, landing), {
                    opt: self._solvers[key].get_function(name)
                    for opt, name in (("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"), ("grad_f", "nlp_grad_f"))})
            self.log(f"built {kind} ({'warm' if warm else 'cold'}, {'full' if landing else 'far'} NLP"
                     f"{', compiled' if self.jit else ''}): {time.perf_counter() - t0:.2f} s wall")
        return self._solvers[key]

    def solve(self, kind, pvec, z0, lam=None, repeats=3) -> Run:
        landing = self.js.landing_needed(pvec)
        st = self.nlp(landing)
        warm = lam is not None
        solver = self.solver(kind, warm, landing)
        args = dict(x0=np.clip(z0, st.lbx, st.ubx), p=pvec, lbx=st.lbx, ubx=st.ubx, lbg=st.lbg, ubg=st.ubg)
        if warm and kind == "ipopt":
            args.update(lam_x0=lam[0], lam_g0=lam[1])

        def call():
            try:
                res = solver(**args)
            except RuntimeError as exc:
                return None, str(exc).splitlines()[0][:120], solver.stats(), eval_share_s(solver.stats())
            st_ = solver.stats()
            return res, None, st_, eval_share_s(st_)

        (res, err, stats, ev), cpu, ev_med = timed(call, repeats)
        if res is None:
            n = len(st.lbx)
            return Run(np.asarray(z0), np.zeros(n), np.zeros(len(st.lbg)), st.to_production(self.js, z0),
                       f"error: {err}", False, -1, cpu, *ev_med, float("nan"))
        z = np.asarray(res["x"]).ravel()
        status = str(stats.get("return_status"))
        if kind == "fatrop":  # an int: 0 converged
            status = "converged (0)" if stats.get("success") else f"failed ({status})"
        return Run(z, np.asarray(res["lam_x"]).ravel(), np.asarray(res["lam_g"]).ravel(),
                   st.to_production(self.js, z), status, bool(stats.get("success")),
                   int(stats.get("iter_count", -1)), cpu, *ev_med, float(res["f"]))


def production_solve(js: JumpSolver, pvec, w0, sol=None, repeats=3) -> Run:
    """(a): JumpSolver.solve, cold from w0 or warm from the Solution ``sol``."""
    args = (sol.w, sol.lam_x, sol.lam_g) if sol is not None else (w0, None, None)

    def call():
        out = js.solve(pvec, "hard", *args)
        far = not js.landing_needed(pvec)
        key = (sol is not None, None, far, False)
        return out, eval_share_s(js._solvers[key].stats())

    (out, _), cpu, ev = timed(call, repeats)
    return Run(out.w, out.lam_x, out.lam_g, out.w, out.solver_status, out.success, out.iterations, cpu, *ev,
               out.objective)


def replayed(planner, p0, pf, run: Run):
    """The production's replay and verification of the run's plan: ("verified" or the reason,
    the replayed landing point [m])."""
    frame = planner.frame(p0)
    thr = planner.thresholds(p0, pf)
    sol = Solution(run.w, np.zeros(planner.solver.tr.n_w), np.zeros(planner.solver.tr.n_g), run.success,
                   run.status, run.iterations, run.cpu_s, run.cost)
    plan = planner.finish(p0, pf, MU, frame, thr, sol, "hard", run.cpu_s, run.iterations, 1, "bench")
    return ("verified" if plan.verified else f"{plan.status}: {plan.reason}"), plan.land_m


def plan_diffs(js: JumpSolver, run: Run, ref: Run) -> tuple[float, float, float]:
    """|tf - tf_a| [s], max |push - push_a| [N], max |Fr - Fr_a| [N] of two runs' plans."""
    u, r = js.unpack(run.w), js.unpack(ref.w)
    return (abs(u["tf_s"] - r["tf_s"]), max(abs(u["fun_N"] - r["fun_N"]), abs(u["fut_N"] - r["fut_N"])),
            float(np.max(np.abs(u["fr_N"] - r["fr_N"]))))


def chains():
    """Two sweep chains of configs/paper.toml (as benchmarks/bench_chain_steps.py --quick): a spine
    of Z steps of 1 m at (0.754, 0) and a branch of Y steps of 0.25 m at Z = -14 m."""
    return {"spine X 0.754, Y 0, Z -9..-19": [np.array([0.754, 0.0, z]) for z in np.arange(-9.0, -20.0, -1.0)],
            "branch X 0.754, Z -14, Y 0..2.75": [np.array([0.754, y, -14.0]) for y in np.arange(0.0, 3.0, 0.25)]}


def chain_table(planner, stage: StageSolvers, p0, repeats: int, summary: dict):
    """Every chain solved by each solver: the first target cold (the production's verified cold
    start), every later one warm from the same solver's solution of the previous target (cold
    again after a failure)."""
    js = planner.solver
    p0 = np.asarray(p0, float)
    frame = planner.frame(p0)
    print("\n## Sweep chains, warm from the previous target (each solver its own solutions)\n")
    print("| chain | solver | steps | converged | verified | iters (sum, common warm steps) | CPU (sum) [ms] "
          "| CPU/iter [ms] | solver-internal [ms/iter] | max abs(J - J_a) | max abs(tf - tf_a) [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for cname, targets in chains().items():
        # the chain's reachable prefix (up to the first target the production planner does not
        # verify) and, per target, the production's verified cold start
        guesses = []
        for q in targets:
            plan = planner.plan(p0, q, MU)
            if not plan.verified:
                break
            guesses.append(dict(planner.cold_starts(p0, q, frame, MU))[plan.warm_start]())
        targets = targets[:len(guesses)]
        runs = {k: [] for k in "abc"}
        for key in "abc":
            prev = None
            for q, G in zip(targets, guesses):
                P = js.parameters(p0, q, MU, frame.normal, frame.tangent, planner.thresholds(p0, q), "hard")
                if prev is None or not prev.success:
                    run = (production_solve(js, P, G, repeats=repeats) if key == "a" else
                           stage.solve("ipopt" if key == "b" else "fatrop", P,
                                       stage.nlp(js.landing_needed(P)).from_production(js, G), repeats=repeats))
                    warm = False
                elif key == "a":
                    run = production_solve(js, P, None, sol=Solution(prev.w, prev.lam_x, prev.lam_g, True, "", 0,
                                                                     0.0, 0.0), repeats=repeats)
                    warm = True
                else:
                    st = stage.nlp(js.landing_needed(P))
                    z0 = st.from_production(js, prev.w)  # the previous plan in this target's variant
                    lam = (prev.lam_x, prev.lam_g) if len(prev.lam_g) == len(st.lbg) else None
                    if lam is None:  # the variant changed (far <-> full): IPOPT cannot take the duals
                        lam = (np.zeros(len(st.lbx)), np.zeros(len(st.lbg)))
                    run = stage.solve("ipopt" if key == "b" else "fatrop", P, z0, lam=lam, repeats=repeats)
                    warm = True
                ver, _ = replayed(planner, p0, q, run)
                runs[key].append((run, warm, ver))
                prev = run
        # the sums: over the warm steps that every solver converged
        common = [i for i in range(len(targets)) if all(runs[k][i][1] and runs[k][i][0].success for k in "abc")]
        cname = f"{cname} ({len(targets)} reachable, {len(common)} common warm steps)"
        for key, name in (("a", "(a) production"), ("b", "(b) IPOPT stage-wise"), ("c", "(c) fatrop stage-wise")):
            rr = runs[key]
            w_ = [rr[i][0] for i in common]
            n_it = sum(r.iterations for r in w_)
            dj = max((abs(r.cost - ra.cost) for (r, _, _), (ra, _, _) in zip(rr, runs["a"]) if r.success and ra.success),
                     default=float("nan"))
            dtf = max((abs(js.unpack(r.w)["tf_s"] - js.unpack(ra.w)["tf_s"]) for (r, _, _), (ra, _, _)
                       in zip(rr, runs["a"]) if r.success and ra.success), default=float("nan"))
            cpu = sum(r.cpu_s for r in w_)
            inner = sum(r.cpu_s - r.fun_cpu_s for r in w_)
            summary.setdefault(key, []).extend(w_)
            print(f"| {cname} | {name} | {len(rr)} | {sum(r.success for r, _, _ in rr)} | "
                  f"{sum(v == 'verified' for _, _, v in rr)} | {n_it} | {1e3 * cpu:.1f} | "
                  f"{1e3 * cpu / max(n_it, 1):.3f} | {1e3 * inner / max(n_it, 1):.3f} | {dj:.1e} | {dtf:.1e} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "paper.toml"))
    ap.add_argument("--targets", default=str(ROOT / "configs" / "experiments.toml"),
                    help="a config whose [[experiments]] are the jumps (solved in --config's scene)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--only", default="", help="comma-separated experiment names")
    ap.add_argument("--jit", nargs="?", const="-O1", default="",
                    help="compile every solver's NLP functions (CasADi JIT, these C flags; ~1 min per NLP)")
    ap.add_argument("--no-chains", action="store_true", help="the paper's jumps only")
    a = ap.parse_args()
    print(f"# {__doc__.splitlines()[0]}\n")
    print(f"casadi {ca.__version__}; load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    cfg = load_config(a.config)
    cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=False))  # (a): interpreted
    jumps = [e for e in load_config(a.targets).experiments if not a.only or e.name in a.only.split(",")]
    planner = make_planner(cfg)
    jit = jit_options(a.jit) if a.jit else {}
    if jit:  # (a) too: the production's solver with its functions compiled
        CompiledJumpSolver.jit = jit
        planner.solver = CompiledJumpSolver(planner.scene, planner.params, planner.settings, planner.weights,
                                            planner.checks.landing_radius_m, planner.patch)
        print(f"compiled NLP functions: {jit}")
    js = planner.solver
    stage = StageSolvers(js, FATROP_OPTIONS, log=lambda msg: print("  " + msg), jit=jit)
    rows = {k: [] for k in ("a", "b", "c")}
    summary = {}
    for e in jumps:
        p0, pf = np.asarray(e.p0_m, float), np.asarray(e.target_m, float)
        frame = planner.frame(p0)
        P = js.parameters(p0, pf, MU, frame.normal, frame.tangent, planner.thresholds(p0, pf), "hard")
        # the cold start: the first of the production's cold starts that gives it a verified plan
        plan = planner.plan(p0, pf, MU)
        label = plan.warm_start if plan.verified else "cold"
        G = dict(planner.cold_starts(p0, pf, frame, MU))[label]()
        # the neighbour's plan as the production plans it (every cold start it needs); each
        # solver then solves the neighbour from it, for its own solution and multipliers
        for step in NEIGHBOURS:  # the first neighbour the production plans (verified)
            pn = pf + np.asarray(step)
            nplan = planner.plan(p0, pn, MU)
            if nplan.verified:
                break
        print(f"  {e.name}: neighbour {np.round(pn, 3).tolist()} {nplan.status} ({nplan.warm_start}, "
              f"{nplan.iterations} iterations)")
        Pn = js.parameters(p0, pn, MU, frame.normal, frame.tangent, planner.thresholds(p0, pn), "hard")
        warm_label = "warm ({}{:+.3f} m)".format("XYZ"[int(np.argmax(np.abs(step)))], float(sum(step)))
        st, stn = stage.nlp(js.landing_needed(P)), stage.nlp(js.landing_needed(Pn))
        cold_a = production_solve(js, P, G, repeats=a.repeats)
        warm_a = production_solve(js, P, None, sol=nplan.solution, repeats=a.repeats)
        cold_label = f"cold ({label})"
        new = {"a": [(e.name, cold_label, cold_a), (e.name, warm_label, warm_a)]}
        for key, kind in (("b", "ipopt"), ("c", "fatrop")):
            cold = stage.solve(kind, P, st.from_production(js, G), repeats=a.repeats)
            nb = stage.solve(kind, Pn, stn.from_production(js, nplan.solution.w), repeats=1)
            if not nb.success:
                print(f"  {e.name}: {kind} on the neighbour from its production plan: {nb.status}")
            warm = stage.solve(kind, P, nb.z, lam=(nb.lam_x, nb.lam_g), repeats=a.repeats)
            new[key] = [(e.name, cold_label, cold), (e.name, warm_label, warm)]
        for key, lst in new.items():
            for name, start, run in lst:
                ver, land = replayed(planner, p0, pf, run)
                ref = cold_a if cold_a.success else warm_a
                rows[key].append((name, start, run, ref, ver, land, replayed(planner, p0, pf, ref)[1]))
    titles = {"a": "(a) production JumpSolver: IPOPT + MUMPS on build_transcription's NLP",
              "b": "(b) IPOPT + MUMPS on the stage-wise NLP (the production's IPOPT options)",
              "c": f"(c) fatrop on the stage-wise NLP (cold {FATROP_OPTIONS['cold']}, warm adds {FATROP_OPTIONS['warm']})"}
    for key, title in titles.items():
        print(f"\n## {title}\n")
        print("| jump | start | status | iters | CPU/solve [ms] | CPU/iter [ms] | solver-internal [ms/iter] "
              "| J | J - J_a | tf, push, Fr - (a) [s, N, N] | replayed landing - (a)'s [m] | replay |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for name, start, run, ref, ver, land, land_ref in rows[key]:
            it = max(run.iterations, 1)
            dtf, dpush, dfr = plan_diffs(js, run, ref)
            print(f"| {name} | {start} | {run.status} | {run.iterations} | {1e3 * run.cpu_s:.1f} | "
                  f"{1e3 * run.cpu_s / it:.3f} | {1e3 * (run.cpu_s - run.fun_cpu_s) / it:.3f} | {run.cost:.6f} | "
                  f"{run.cost - ref.cost:+.1e} | {dtf:.0e}, {dpush:.0e}, {dfr:.0e} | "
                  f"{float(np.linalg.norm(land - land_ref)):.1e} | {ver} |")
        ok = [r for r in rows[key] if r[2].success]
        for start in ("cold", "warm"):
            sel = [r[2] for r in ok if r[1].startswith(start)]
            summary[(key, start)] = sel
            if sel:
                n_it = sum(r.iterations for r in sel)
                print(f"\n{start}: {len(sel)} converged; median CPU/solve "
                      f"{1e3 * statistics.median(r.cpu_s for r in sel):.1f} ms, median iterations "
                      f"{statistics.median(r.iterations for r in sel):g}, CPU/iter {1e3 * sum(r.cpu_s for r in sel) / n_it:.3f} ms "
                      f"(solver-internal {1e3 * sum(r.cpu_s - r.fun_cpu_s for r in sel) / n_it:.3f} ms); "
                      f"Hessian {1e6 * statistics.median(r.hess_call_s for r in sel):.0f} us per call")
    if not a.no_chains:
        chain_table(planner, stage, cfg.p0_m, a.repeats, summary)
    print("\n## Ratios in this run (CPU, converged solves; a chain step is a warm solve)\n")
    for start in ("cold", "warm"):
        per = {}
        for key in "abc":
            sel = summary.get((key, start), []) + (summary.get(key, []) if start == "warm" else [])
            n_it = sum(r.iterations for r in sel)
            per[key] = (statistics.median(r.cpu_s for r in sel), sum(r.cpu_s for r in sel) / n_it,
                        sum(r.cpu_s - r.fun_cpu_s for r in sel) / n_it, statistics.median(r.iterations for r in sel),
                        len(sel), statistics.median(r.hess_call_s for r in sel))
        for key, name in (("b", "IPOPT stage-wise"), ("c", "fatrop stage-wise")):
            print(f"- {start}: {name} / production: median CPU per solve {1e3 * per[key][0]:.1f} / "
                  f"{1e3 * per['a'][0]:.1f} ms = {per[key][0] / per['a'][0]:.2f}; CPU per iteration "
                  f"{1e3 * per[key][1]:.3f} / {1e3 * per['a'][1]:.3f} ms = {per[key][1] / per['a'][1]:.2f}; "
                  f"solver-internal {1e3 * per[key][2]:.3f} / {1e3 * per['a'][2]:.3f} ms = "
                  f"{per[key][2] / per['a'][2]:.2f}; median iterations {per[key][3]:g} / {per['a'][3]:g} "
                  f"({per[key][4]} / {per['a'][4]} solves); Hessian per call {1e6 * per[key][5]:.0f} / "
                  f"{1e6 * per['a'][5]:.0f} us")
    print(f"\nload average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
