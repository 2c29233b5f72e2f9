"""Build once, solve many: the solvers of the jump NLP (:mod:`clio_reach.jump.ocp`).

:class:`JumpSolver` holds one transcription (and its *far* variant), IPOPT's option sets (cold,
warm, capped, precise) sharing one set of derivative functions, and with ``[ocp] solver =
"fatrop"`` fatrop's on the stage-wise NLP (:mod:`clio_reach.jump.stages`); every solve takes and
returns the transcription's layout (:class:`Solution`: numbers only, safe to send between
processes), whichever variant or solver ran it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..physics.model import RobotParams
from ..physics.scene import Scene
from ..physics.targets import com_point, foot_point
from . import hard_limit
from .buffered import BufferedCall
from .compiled import (DERIVATIVES, cached_derivatives, compile_derivatives, derivatives_library, fatrop_library,
                       library_ready, nlp_key, usable_cache)
from .ocp import MISS_COST_SHARE, MODES, OCPSettings, Transcription, Weights, build_transcription

WARM_MAX_ITER = 80        # iteration cap of warm-started solves
WARM_MU_INIT = 1e-3       # IPOPT's mu_init and warm-start bound pushes for a start from a plan
WARM_BOUND_PUSH = 1e-6    # (the [ocp] warm_mu_init / warm_bound_push of 0.x, fixed: no config changed them)
QUICK_MAX_ITER = 18       # cap of a warm solve from the previous target's plan (measured: 11-13 when it works)
PRECISE_MU_INIT = 1e-7     # IPOPT's mu_init and warm-start bound pushes for a start from the tangent of
PRECISE_BOUND_PUSH = 1e-9  # the solution path (measured on 34 chain steps of configs/paper.toml:
#                            319 iterations against 418 at the warm_mu_init 1e-3 / push 1e-6;
#                            from the neighbour's plan itself 663; benchmarks/bench_chain_steps.py)
# fatrop's option sets (libfatrop 1.1 as CasADi 3.8 ships it: the interface passes no
# multipliers in, so every start is primal only), by the kind of start. Measured on the default
# sweep (configs/paper.toml, compiled, one job, the same verdict, plan and miss distance to 1e-6 m
# on all 4428 targets in every variant; iterations of the whole sweep): a chain step (a hard
# terminal constraint from a neighbour's plan) re-centres from a larger barrier parameter
# (mu_init 1e-1 / bound_push 1e-2: 688 of 816 chain steps converge within their cap, against
# 645 at 1e-2 / 1e-4 and 599 at 1e-3 / 1e-6; 78 457 iterations against 84 254); a miss-distance
# solve (always feasible) from a plan starts near the barrier's end (1e-4 / 1e-8: 12.4
# iterations per screening solve against 30.2 at 1e-2 / 1e-4; 1e-5 / 1e-9 the same); a
# miss-distance solve from a guess (a cold start, or a coarse plan resampled) keeps 1e-2 / 1e-4
# (57 iterations on the fine NLP, as many as IPOPT's, at a quarter of IPOPT's time per iteration);
# a start on the solution path (the KKT tangent, whose multipliers are dropped) takes the chain
# step's set: 112 of 114 converge in 17 iterations at 16 ms a solve, against 113 in 7.7 at 27 ms
# with IPOPT (a set of its own, 1e-3 / 1e-6: 111 in 13.3 at 13 ms; not kept when a build still
# cost ~1 s of every worker, before the option sets shared one compiled library; not measured since)
# The quick start from the same target's plan at the nearest mu (QUICK_MAX_ITER, a study's
# later mu) lies near the end of the barrier path too: 1e-4 / 1e-8 (configs/friction-study.toml at
# mu = 0.7, 0.8, one job: 737 of 831 converge within the 18 iterations, 11.6 each, against 683 in
# 15.4 at the chain steps' set; 83 285 iterations in all against 87 954; 1e-2 / 1e-4: 748 in 13.2,
# 84 462; the same 3318 reachable targets in every variant)
FATROP_WARM = {"mu_init": 1e-1, "bound_push": 1e-2, "bound_frac": 1e-2}
FATROP_MISS = {"mu_init": 1e-4, "bound_push": 1e-8, "bound_frac": 1e-8}
FATROP_SEED = FATROP_MISS  # measured on its own, the same values
FATROP_GUESS = {"mu_init": 1e-2, "bound_push": 1e-4, "bound_frac": 1e-4}
FATROP_CAPS = (18, 40, WARM_MAX_ITER)  # a warm solve's iteration cap, rounded up to one of these:
#                                        each cap is a solver of its own (its option set)
FATROP_STARTS = {"warm": FATROP_WARM, "seed": FATROP_SEED, "miss": FATROP_MISS, "guess": FATROP_GUESS}
# A start taken as the solution without a solve (JumpSolver.start_solution): its KKT error
# within this many times [ocp] tol.  The plans fatrop and IPOPT return have errors up to ~1x tol
# in that measure (configs/friction-study.toml's stored plans at their own mu: 1e-10 to 1e-8 at
# tol = 1e-8), so at 1x some would fail by a rounding; a plan within 10x is still far tighter than
# IPOPT's acceptable level (1e-6).
START_OPTIMAL_TOL = 10.0
START_OPTIMAL_STATUS = "Optimal_At_Start"


@dataclass
class Solution:
    """Raw result of one NLP solve (numbers only: safe to pickle and to send between processes)."""

    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    success: bool
    solver_status: str
    iterations: int
    solve_time_s: float
    objective: float


class JumpSolver:
    """Build once, solve many: IPOPT solvers (cold and warm option sets) on one transcription.

    Two variants of the NLP, each built once (the far one when first needed): the full one
    (``tr``) and, for a target farther than the landing radius from every surface, all of them
    planes, the *far* one without the landing rule's rows (:func:`landing_needed`).  There the
    two have the same feasible set at their common points: a plane's signed distance is
    1-Lipschitz, so within the landing radius of such a target every point keeps its
    clearance and the relaxation never acts; the far variant only lacks the landing points of
    the last interval, 19 of the 362 rows of configs/paper.toml (measured: 1.2-1.3x less time
    per IPOPT iteration, the same iterations and reachable set; benchmarks/bench_solver.py).
    Solutions always come in the full layout (``lam_g`` of the far rows, zeros elsewhere), so
    plans of either variant warm-start the other."""

    def __init__(self, scene: Scene, params: RobotParams, settings: OCPSettings,
                 weights: Weights = Weights(), landing_radius_m: float = 0.3, patch=None,
                 screening: bool = False):
        self.scene = scene
        self.screening = bool(screening)   # a sweep's screening NLP: see ipopt_rare
        self.params = params
        self.settings = settings
        self.weights = weights
        self.patch = patch
        self.landing_radius_m = float(landing_radius_m)
        self.tr = build_transcription(scene, params, settings, weights, landing_radius_m, patch)
        self._far = None
        self._solvers = {}
        self._calls: dict = {}  # id(solver or function) -> its BufferedCall (holding it)
        self._pending: dict = {}  # (kind, far) -> the library a variant's interpreted solvers wait for
        self._planes_only = all(s.linear for s in scene.surfaces)
        self._pf, self._thr = (self.tr.parameters.slices[k] for k in ("pf", "thresholds"))

    def landing_needed(self, pvec: np.ndarray) -> bool:
        """Does the solve of the parameters ``pvec`` need the full NLP, i.e. lies its target
        within the landing radius of a surface's clearance (d_i(pf) - thr_i < radius), or is
        some surface not a plane, or the target a landing patch (the landing point moves)?"""
        if not self._planes_only or self.patch is not None:
            return True
        pf = pvec[self._pf]
        margin = self.scene.distances(pf) - pvec[self._thr]
        return bool(np.any(margin < self.landing_radius_m))

    def far_transcription(self) -> Transcription:
        if self._far is None:
            self._far = build_transcription(self.scene, self.params, self.settings, self.weights,
                                            self.landing_radius_m, self.patch, landing=False)
        return self._far

    def _ipopt_options(self, warm: bool, max_iter: int | None = None, precise: bool = False) -> dict:
        s = self.settings
        opts = {
            "ipopt.max_iter": int(min(s.max_iter, max_iter or s.max_iter)),
            # CPU time, not wall time: a busy machine does not bring a solve nearer to its limit;
            # but IPOPT's is the process's, so a process planning in several threads gets the wall
            # clock (hard_limit.share_process)
            ("ipopt.max_wall_time" if hard_limit.shared_process() else "ipopt.max_cpu_time"):
                float(s.max_cpu_time_s),
            "ipopt.tol": float(s.tol),
            "ipopt.print_level": 5 if s.verbose else 0,
            "ipopt.sb": "yes",
            "print_time": bool(s.verbose),
            "ipopt.linear_solver": "mumps",
            # MUMPS' own scaling made some warm-started solves take 100x longer per iteration
            # (delayed pivots, memory reallocations); measured in benchmarks/bench_solver.py
            "ipopt.mumps_scaling": 0,
            "ipopt.mumps_permuting_scaling": 0,
        }
        if warm:
            opts.update({
                # a warm start that has not converged by then is a bad start: give up early
                "ipopt.max_iter": int(min(s.max_iter, max_iter or WARM_MAX_ITER)),
                "ipopt.warm_start_init_point": "yes",
                "ipopt.mu_init": WARM_MU_INIT,
                "ipopt.warm_start_bound_push": WARM_BOUND_PUSH,
                "ipopt.warm_start_mult_bound_push": WARM_BOUND_PUSH,
                "ipopt.warm_start_slack_bound_push": WARM_BOUND_PUSH,
            })
            if precise:  # a start on the solution path (a tangent): no need to re-centre
                opts["ipopt.mu_init"] = PRECISE_MU_INIT
                for k in ("", "mult_", "slack_"):
                    opts[f"ipopt.warm_start_{k}bound_push"] = PRECISE_BOUND_PUSH
        return opts

    def solver(self, warm: bool, max_iter: int | None = None, far: bool = False, precise: bool = False):
        key = (bool(warm), max_iter, bool(far), bool(precise) and bool(warm))
        if key not in self._solvers:
            tr = self.far_transcription() if far else self.tr
            opts = self._ipopt_options(warm, max_iter, key[3])
            # the derivatives of the variant's first solver serve every later one: an option set
            # then costs 35 ms to build instead of 210 ms (configs/paper.toml, same iterates)
            derivatives = self._solvers.get(("derivatives", far))
            nkey = None  # the NLP's cache key, computed once per build
            rare = self.ipopt_rare(far)
            if derivatives is None and self.settings.loads_compiled:
                # a library in the cache serves every run but compiled = false's: the same
                # functions, the same iterates, and a fresh process skips the derivative build
                # (`clio-reach solve` of the 12 m jump: 0.43 s against 0.77 s, bench_cli.py);
                # only compiled = true compiles a missing one (`clio-reach compile`: a config's)
                nkey = self.nlp_key(far)
                derivatives = cached_derivatives(tr.nlp, nkey, rare)
            solver = ca.nlpsol("clio_jump", "ipopt", tr.nlp, {**opts, **(derivatives or {})})
            if derivatives is None:
                derivatives = {opt: solver.get_function(name) for opt, name in DERIVATIVES}
                if self.settings.compiles:
                    compiled = compile_derivatives(tr.nlp, solver, nkey, rare)
                    if compiled is not None:
                        derivatives = compiled
                        solver = ca.nlpsol("clio_jump", "ipopt", tr.nlp, {**opts, **compiled})
                    else:   # compiled in the background (or not at all): loaded when it is there
                        self._pending[("ipopt", bool(far))] = derivatives_library(tr.nlp, nkey, rare)
            self._solvers[("derivatives", far)] = derivatives
            self._solvers[key] = solver
        return self._solvers[key]

    def ipopt_rare(self, far: bool = False) -> bool:
        """Whether IPOPT solves this variant's NLP rarely: a sweep's screening NLP (``screening``)
        under fatrop, where IPOPT takes only the miss-distance solves fatrop fails; its compiled
        derivatives are then the rarely called kind (:data:`clio_reach.jump.compiled.RARE_SUFFIX`)."""
        return self.screening and self.settings.solver == "fatrop" and self.layout(far) is not None

    def nlp_key(self, far: bool = False) -> str:
        """The cache key (:func:`~clio_reach.jump.compiled.nlp_key`) of the full or the far NLP,
        computed once (it serialises the NLP: ~10 ms)."""
        key = ("nlp key", bool(far))
        if key not in self._solvers:
            self._solvers[key] = nlp_key((self.far_transcription() if far else self.tr).nlp)
        return self._solvers[key]

    def layout(self, far: bool = False):
        """The stage-wise layout of the full or the far NLP (:mod:`clio_reach.jump.stages`);
        None when the NLP is not stage-wise (then IPOPT solves it, with a notice).  With the
        NLP cache (``[ocp] compiled`` true or "auto"), the layout's plan of stages and its stage
        NLP's key are stored there (``<key>.stages.npz``) and read by later processes, which
        then need neither the plan's derivation nor the stage NLP's expressions while fatrop's
        library is cached (configs/experiments.toml's two NLPs: ~130 ms of a fresh
        ``clio-reach solve``)."""
        key = ("layout", bool(far))
        if key not in self._solvers:
            from .stages import NotStageWise, load_plan, plan_file_key, save_plan, stage_layout, stage_plan

            tr = self.far_transcription() if far else self.tr
            folder = usable_cache(notice=False) if self.settings.loads_compiled else None
            path = None if folder is None else folder / f"{plan_file_key(tr, self.nlp_key(far))}.stages.npz"
            stored = None if path is None else load_plan(path, tr)
            try:
                plan = stage_plan(tr) if stored is None else stored[0]
            except NotStageWise as exc:
                import logging

                logging.getLogger(__name__).warning("fatrop cannot solve this NLP (%s): IPOPT solves it", exc)
                self._solvers[key] = None
                return None
            L = stage_layout(tr, plan)
            if stored is not None:
                L.key = stored[1]
            elif path is not None:
                L.key = nlp_key(L.nlp)
                save_plan(path, plan, L.key)
            self._solvers[key] = L
        return self._solvers[key]

    def fatrop_solver(self, start: str, max_iter: int | None = None, far: bool = False):
        """fatrop on the stage-wise NLP with the option set of a ``start`` (a key of
        FATROP_STARTS, see :meth:`fatrop_start`); a start from a plan has the iteration cap
        ``max_iter`` (default WARM_MAX_ITER) rounded up to one of FATROP_CAPS, a guess the
        settings' max_iter."""
        key = ("fatrop", start, self._fatrop_cap(start, max_iter), bool(far))
        if key not in self._solvers:  # (every solve asks: the options are made only to build)
            cap, opts = self._fatrop_options(start, max_iter, far)
            nlp = self._fatrop_nlp(far, opts)
            # the NLP's expressions (no library): the functions fatrop derives from them (its
            # Hessian, Jacobian, ...) are derived once, by the first option set's solver, and
            # every other set's is built on them (CasADi's "cache" option: the same function
            # objects, so the same iterates; configs/paper.toml's fine far NLP: 2 ms a solver
            # against ~170 ms); the options differ in fatrop's numbers only, not in the functions
            shared = ("fatrop functions", bool(far))
            if isinstance(nlp, dict) and shared in self._solvers:
                opts = {**opts, "cache": self._solvers[shared]}
            solver = ca.nlpsol("clio_jump_fatrop", "fatrop", nlp, opts)
            if isinstance(nlp, dict):
                self._solvers.setdefault(shared, solver.cache())
            self._solvers[key] = (solver, cap)
        return self._solvers[key]

    def _fatrop_nlp(self, far: bool, opts: dict):
        """The stage-wise NLP for fatrop's solvers: its compiled library
        (:func:`~clio_reach.jump.compiled.fatrop_oracle`, loaded once, shared by every option
        set) when the cache holds it or ``[ocp] compiled = true`` compiles it, else (``compiled
        = false``, or without a compiler) the NLP's expressions."""
        key = ("fatrop nlp", bool(far))
        if key not in self._solvers:
            L = self.layout(far)
            oracle = None
            if self.settings.loads_compiled:
                from .compiled import fatrop_oracle

                if L.key is None:
                    L.key = nlp_key(L.nlp)
                oracle = fatrop_oracle(lambda: L.nlp, opts, L.key, compile=self.settings.compiles)
                if oracle is None and self.settings.compiles:
                    self._pending[("fatrop", bool(far))] = fatrop_library(None, L.key)
            self._solvers[key] = L.nlp if oracle is None else oracle
        return self._solvers[key]

    def load_new_libraries(self) -> int:
        """Rebuild the solvers of every variant that runs interpreted while its library was being
        compiled (in the background, :mod:`clio_reach.jump.compiled`) and whose library is now in
        the cache, on that library (the same iterates, faster; a sweep's worker calls this
        between tasks).  Returns how many libraries it loaded."""
        loaded = 0
        for (kind, far), so in list(self._pending.items()):
            if not library_ready(so):
                continue
            del self._pending[(kind, far)]
            if kind == "ipopt":
                drop = [k for k in self._solvers if (isinstance(k[0], bool) and k[2] == far)
                        or k in (("derivatives", far), ("tangent", far))]
            else:
                drop = [k for k in self._solvers if (k[0] == "fatrop" and k[3] == far)
                        or k in (("fatrop nlp", far), ("fatrop functions", far))]
            for k in drop:
                v = self._solvers.pop(k)
                self._calls.pop(id(v[0] if isinstance(v, tuple) else v), None)
            loaded += 1
        return loaded

    def _fatrop_cap(self, start: str, max_iter: int | None) -> int:
        """The iteration cap of the fatrop solver of :meth:`fatrop_solver`."""
        s = self.settings
        if start == "guess":
            return int(s.max_iter)
        want = min(s.max_iter, max_iter or WARM_MAX_ITER)
        return min(s.max_iter, next((c for c in FATROP_CAPS if c >= want), want))

    def _fatrop_options(self, start: str, max_iter: int | None, far: bool) -> tuple:
        """(iteration cap, nlpsol options) of the fatrop solver of :meth:`fatrop_solver`."""
        s = self.settings
        cap = self._fatrop_cap(start, max_iter)
        L = self.layout(far)
        fopts = {"print_level": 5 if s.verbose else 0, "tol": float(s.tol), **FATROP_STARTS[start],
                 "max_iter": int(cap)}
        return cap, {"structure_detection": "manual", "N": L.N, "nx": L.nx, "nu": L.nu, "ng": L.ng,
                     "fatrop": fopts, "print_time": bool(s.verbose)}

    def _call(self, solver) -> BufferedCall:
        """The buffered call of one of this object's solvers or derivative functions
        (:mod:`clio_reach.jump.buffered`: no DM conversions; ~1 ms of a ~10 ms warm fatrop solve)."""
        call = self._calls.get(id(solver))
        if call is None:
            call = self._calls[id(solver)] = BufferedCall(solver)
        return call

    def fatrop_start(self, mode: str, warm: bool, max_iter: int | None, far: bool) -> str | None:
        """Which of fatrop's option sets (FATROP_STARTS) solves a start, or None for IPOPT.
        With ``[ocp] solver = "fatrop"``: a start with multipliers ("warm", a start on the
        solution path too; "seed" when capped at QUICK_MAX_ITER, the quick start from a plan at
        the nearest mu; "miss" in the miss-distance mode), and a miss-distance solve from a
        guess ("guess").  The hard terminal constraint from a guess stays IPOPT's: there fatrop
        failed 60 of 103 hard solves of the default sweep at the 300-iteration cap, where IPOPT
        took 14 iterations each."""
        if self.settings.solver != "fatrop" or self.layout(far) is None:
            return None
        if warm and mode == "miss":
            return "miss"
        if warm:
            return "seed" if max_iter is not None and max_iter <= QUICK_MAX_ITER else "warm"
        return "guess" if mode == "miss" else None

    def _solve_fatrop(self, far: bool, args: dict, start: str, max_iter):
        """One fatrop solve of the nlpsol arguments ``args`` (the transcription's layout) with
        the option set of ``start``: (x, lam_x, lam_g in that layout, f, success, status,
        iterations), or None when it did not end within ``ocp.max_cpu_time_s`` of CPU time."""
        L = self.layout(far)
        solver, cap = self.fatrop_solver(start, max_iter, far)
        lbg, ubg = L.bounds_g(args["lbg"], args["ubg"])
        call = self._call(solver)
        call.ready()

        def run():
            res = call(x0=np.clip(L.to_z(args["x0"]), L.lbz, L.ubz), p=args["p"], lbx=L.lbz, ubx=L.ubz,
                       lbg=lbg, ubg=ubg)
            stats = call.stats()
            keys = ("iter_count", "success", "unified_return_status", "return_status")
            return res, {k: stats[k] for k in keys if k in stats}

        # libfatrop has no time limit and can cycle for ever: the solve gets ocp.max_cpu_time_s
        # of CPU (as IPOPT does), in a sweep's worker (past it the worker ends, and the task
        # is re-run with IPOPT) and in any other process (in a child: hard_limit.bounded)
        out = hard_limit.bounded(run, self.settings.max_cpu_time_s)
        if out is None:
            return None
        res, stats = out
        iters = int(stats.get("iter_count", -1))
        success = bool(stats.get("success", False))
        if success:
            status = "Solve_Succeeded"
        elif iters > cap:
            status = "Maximum_Iterations_Exceeded"
        else:
            status = f"fatrop: {stats.get('unified_return_status', stats.get('return_status'))}"
        return (L.to_w(res["x"]), L.lam_x_to_w(res["lam_x"]), L.lam_g_to_w(res["lam_g"]), float(res["f"][0]),
                success, status, iters)

    def parameters(self, p0, pf, mu, normal, tangent, thresholds, mode: str,
                   cost_share: float = MISS_COST_SHARE) -> np.ndarray:
        """The parameter vector of one solve; ``cost_share``: the share of J kept in the "miss"
        objective."""
        a, b = (cost_share, 1.0) if mode == "miss" else (1.0, 0.0)
        patch = ()
        if self.patch is not None:  # the tangents at the foot point of pf, and that foot point
            q_f = foot_point(self.params, pf)
            patch = (*self.patch.axes(self.scene, q_f), q_f)
        return np.concatenate([p0, pf, [mu], normal, tangent, thresholds, [a, b], *patch]).astype(float)

    def landing_point(self, w: np.ndarray, pf) -> np.ndarray:
        """The landing point c [m] of the decision vector ``w`` for target pf: pf, or the
        centre of mass above its foot point of the patch (:func:`build_transcription`)."""
        pf = np.asarray(pf, float)
        if self.tr.idx_patch is None:
            return pf
        q_f = foot_point(self.params, pf)
        e1, e2 = self.patch.axes(self.scene, q_f)
        return com_point(self.params, self.patch.foot_landing(q_f, e1, e2, np.asarray(w, float)[self.tr.idx_patch]))

    def miss_m(self, w: np.ndarray, pf) -> float:
        """|p(tf) - c| [m] of the decision vector ``w``, less ``terminal_tol_m`` (at least 0):
        the planned landing's distance from the target (the point, or the patch, or the ball
        of that radius about it)."""
        d = float(np.linalg.norm(np.asarray(w, float)[self.tr.idx_states[-1, 0:3]] - self.landing_point(w, pf)))
        return max(d - self.settings.terminal_tol_m, 0.0) if self.settings.terminal_tol_m > 0.0 else d

    def derivatives(self, far: bool = False) -> dict:
        """The derivative functions of the full or the far NLP's IPOPT solvers (``grad_f``,
        ``jac_g``, ``hess_lag``: compiled when the cache holds them), a solver built for them if
        none is yet (the warm option set's: the polish's, whose row check asks first)."""
        if ("derivatives", far) not in self._solvers:
            self.solver(True, None, far)
        return self._solvers[("derivatives", far)]

    def row_violation(self, pvec: np.ndarray, mode: str, w: np.ndarray) -> float:
        """The largest violation of the rows' bounds in ``mode`` at the decision vector ``w`` (in
        each row's own units; the variant :meth:`solve` would use), from the rows' values of
        the NLP's compiled derivatives (those of IPOPT's solvers, built here if need be)."""
        far = not self.landing_needed(pvec)
        g = self._call(self.derivatives(far)["jac_g"]).positional(np.asarray(w, float), pvec)[0]
        rows = self.tr.far_rows if far else slice(None)
        lbg, ubg = (b[rows] for b in self.bounds_g(mode))
        return float(max(np.max(lbg - g, initial=0.0), np.max(g - ubg, initial=0.0)))

    def kkt_error(self, pvec: np.ndarray, mode: str, w: np.ndarray, lam_x: np.ndarray,
                  lam_g: np.ndarray) -> tuple[float, float]:
        """(KKT error, objective) of the point (w, lam_x, lam_g) of the NLP of ``pvec`` in
        ``mode`` (the variant :meth:`solve` would use; ``lam_g`` in the full layout): IPOPT's
        optimality error of the unscaled NLP, the largest of the primal infeasibility (rows and
        bounds, in their units), the dual infeasibility |grad f + J^T lam_g + lam_x|_inf over
        s_d and the complementarity max |lam * slack| over s_c (s_d, s_c: IPOPT's multiplier
        scalings, s_max = 100); a multiplier pressing on a side without a bound counts by its
        size.  Infinite where an evaluation fails."""
        far = not self.landing_needed(pvec)
        derivatives = self.derivatives(far)
        key = ("jac_g nonzeros", far)   # (row, column) of each of J's nonzeros
        if key not in self._solvers:
            self._solvers[key] = tuple(np.asarray(a, int) for a in derivatives["jac_g"].sparsity_out(1).get_triplet())
        jac_rows, jac_cols = self._solvers[key]
        rows = self.tr.far_rows if far else slice(None)
        w = np.asarray(w, float)
        lam_x, lam_g = np.asarray(lam_x, float), np.asarray(lam_g, float)[rows]
        try:
            g, jac = self._call(derivatives["jac_g"]).positional(w, pvec)
            f, grad = self._call(derivatives["grad_f"]).positional(w, pvec)
        except RuntimeError:
            return math.inf, math.nan
        g, grad = np.ravel(g), np.ravel(grad)
        lbg, ubg = (b[rows] for b in self.bounds_g(mode))
        lbw, ubw = self.tr.lbw, self.tr.ubw
        primal = max(np.max(lbg - g, initial=0.0), np.max(g - ubg, initial=0.0),
                     np.max(lbw - w, initial=0.0), np.max(w - ubw, initial=0.0))
        jt_lam = np.bincount(jac_cols, weights=np.ravel(jac) * lam_g[jac_rows], minlength=w.size)
        dual = np.max(np.abs(grad + jt_lam + lam_x), initial=0.0)

        def complementarity(lam, value, lo, hi):   # lam > 0 presses on the upper bound, < 0 the lower
            slack = np.abs(np.where(lam > 0, hi - value, value - lo))
            # on a side without a bound the multiplier itself (its sign's violation, as IPOPT's
            # dual infeasibility counts it)
            c = np.abs(lam) * np.where(np.isfinite(slack), slack, 1.0)
            return np.max(c, initial=0.0)

        n_mult = lam_g.size + lam_x.size
        s_d = max(100.0, (np.abs(lam_g).sum() + np.abs(lam_x).sum()) / max(n_mult, 1)) / 100.0
        s_c = max(100.0, np.abs(lam_x).sum() / max(lam_x.size, 1)) / 100.0
        comp = max(complementarity(lam_g, g, lbg, ubg), complementarity(lam_x, w, lbw, ubw))
        err = max(primal, dual / s_d, comp / s_c)
        return (float(err) if np.isfinite(err) else math.inf), float(np.ravel(f)[0])

    def start_solution(self, pvec: np.ndarray, mode: str, w: np.ndarray, lam_x, lam_g) -> Solution | None:
        """The start (w, lam_x, lam_g) itself as the solution of the NLP of ``pvec``, no solve,
        when its :meth:`kkt_error` there is within ``START_OPTIMAL_TOL`` times ``[ocp] tol``:
        e.g. a target's plan at another mu whose friction cone is inactive (mu enters only the
        cone's rows, so the plan is a KKT point of the other mu's NLP too, with the same
        multipliers).  None otherwise, or without multipliers."""
        if lam_x is None or lam_g is None:
            return None
        t0 = time.perf_counter()
        err, f = self.kkt_error(pvec, mode, w, lam_x, lam_g)
        if not err <= START_OPTIMAL_TOL * self.settings.tol:
            return None
        return Solution(np.asarray(w, float).copy(), np.asarray(lam_x, float).copy(), np.asarray(lam_g, float).copy(),
                        True, START_OPTIMAL_STATUS, 0, time.perf_counter() - t0, f)

    def bounds_g(self, mode: str):
        """The rows' bounds in ``mode``: "miss" frees the terminal rows p(tf) - c and
        |p(tf) - c|^2 (free already without a terminal tolerance)."""
        lbg = self.tr.lbg_base.copy()
        ubg = self.tr.ubg_base.copy()
        if mode != "hard":
            rows = slice(self.tr.g_terminal.start, self.tr.g_terminal.stop + 1)
            lbg[rows] = -np.inf
            ubg[rows] = np.inf
        return lbg, ubg

    def solve(self, pvec: np.ndarray, mode: str, w0: np.ndarray, lam_x0=None, lam_g0=None,
              max_iter: int | None = None, precise: bool = False, ipopt: bool = False) -> Solution:
        """Solve once from the primal guess w0, warm (with duals) when both multipliers are given;
        ``max_iter`` caps the solve's iterations below WARM_MAX_ITER (a warm solve) or ``[ocp]
        max_iter`` (a cold one); ``precise``: the warm
        start lies on the solution path (:meth:`path_tangent`), IPOPT starts at PRECISE_MU_INIT;
        ``ipopt``: IPOPT solves it whatever ``[ocp] solver`` says (the polish of a fatrop solve,
        :func:`clio_reach.jump.pipeline.plan_target`)."""
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}")
        warm = lam_x0 is not None and lam_g0 is not None
        far = not self.landing_needed(pvec)
        rows = self.tr.far_rows if far else slice(None)
        lbg, ubg = self.bounds_g(mode)
        args = dict(x0=np.clip(w0, self.tr.lbw, self.tr.ubw), p=pvec, lbx=self.tr.lbw,
                    ubx=self.tr.ubw, lbg=lbg[rows], ubg=ubg[rows])
        if warm:
            args.update(lam_x0=lam_x0, lam_g0=np.asarray(lam_g0, float)[rows])
        start = None if ipopt else self.fatrop_start(mode, warm, max_iter, far)
        if start is not None:
            self.fatrop_solver(start, max_iter, far)  # built before the clock starts, as IPOPT's
        else:
            solver = self.solver(warm, max_iter, far, precise)
        t0 = time.perf_counter()
        try:
            res, iters_before = None, 0
            if start is not None:
                out = self._solve_fatrop(far, args, start, max_iter)
                if out is None:  # fatrop did not end within its CPU limit: IPOPT solves it
                    solver = self.solver(warm, max_iter, far, precise)
                else:
                    x, lam_x, lam_g_rows, f, success, status, iters = out
                    res = {"x": x, "lam_x": lam_x, "lam_g": lam_g_rows, "f": f}
                    if start == "guess" and not success:
                        # a guess that fatrop cannot solve goes to IPOPT (measured on the default
                        # sweep: 14 of 132 cold miss-distance solves), so that no solve is lost
                        res, iters_before = None, max(iters, 0)
                        solver = self.solver(warm, None, far, precise)
            if res is None:
                call = self._call(solver)
                res = call(**args)
                stats = call.stats()
                status = str(stats.get("return_status", "unknown"))
                success = bool(stats.get("success", False))
                iters = int(stats.get("iter_count", -1)) + iters_before
        except RuntimeError as exc:  # NaN in evaluation and the like
            dt = time.perf_counter() - t0
            return Solution(np.asarray(w0, float), np.zeros(self.tr.n_w), np.zeros(self.tr.n_g),
                            False, f"error: {exc}".splitlines()[0][:200], -1, dt, math.nan)
        dt = time.perf_counter() - t0
        w = np.asarray(res["x"]).ravel()
        if not np.all(np.isfinite(w)):
            success, status = False, "nan_in_solution"
        lam_g = np.zeros(self.tr.n_g)
        lam_g[rows] = np.asarray(res["lam_g"]).ravel()
        return Solution(w, np.asarray(res["lam_x"]).ravel(), lam_g, success, status, iters, dt,
                        float(np.ravel(res["f"])[0]))

    def path_tangent(self, pvec: np.ndarray, sol: tuple, pvec_new: np.ndarray, mode: str = "hard"):
        """A start for the parameters ``pvec_new`` from the solution ``sol`` = (w, lam_x, lam_g)
        at ``pvec``: the solution moved along the tangent of the solution path
        (:mod:`clio_reach.jump.sensitivity`), as (w, lam_x, lam_g) in the full layout; None when
        the KKT system is singular."""
        from .sensitivity import kkt_functions, tangent

        far = not self.landing_needed(pvec)
        rows = self.tr.far_rows if far else slice(None)
        key = ("tangent", far)
        if key not in self._solvers:  # on the derivatives of the variant's IPOPT solvers
            self._solvers[key] = kkt_functions((self.far_transcription() if far else self.tr).nlp,
                                               self.derivatives(far))
        lbg, ubg = self.bounds_g(mode)
        w, lam_x, lam_g = (np.asarray(a, float) for a in sol)
        t = tangent(self._solvers[key], w, pvec, lam_g[rows], lam_x,
                    np.asarray(pvec_new, float) - np.asarray(pvec, float), lbg[rows], ubg[rows],
                    self.tr.lbw, self.tr.ubw)
        if t is None:
            return None
        dw, dlam_g, dlam_x = t
        lam_new = lam_g.copy()
        lam_new[rows] = lam_g[rows] + dlam_g
        return np.clip(w + dw, self.tr.lbw, self.tr.ubw), lam_x + dlam_x, lam_new

    # --- decision-vector helpers ---------------------------------------------------------------

    def unpack(self, w: np.ndarray) -> dict:
        tr = self.tr
        tf = float(w[tr.idx_tf])
        states = w[tr.idx_states]
        return {
            "tf_s": tf,
            "fun_N": float(w[tr.idx_fun]) * tr.force_scale_fu,
            "fut_N": float(w[tr.idx_fut]) * tr.force_scale_fu,
            "fub_N": float(w[tr.idx_fub]) * tr.force_scale_fu if tr.idx_fub is not None else 0.0,
            "fr_N": w[tr.idx_fr] * tr.force_scale_fr[:, None],  # (K, n_controls) [N]
            "t_controls_s": tr.control_times_s(tf),   # (n_controls + 1,) [s]
            "t_nodes_s": np.asarray(tr.node_time(tf)).ravel(),
            "x_nodes": states,
        }

    def pack(self, tf_s, fun_N, fut_N, fr_N, state_at, fub_N: float = 0.0) -> np.ndarray:
        """Decision vector from controls and a function ``state_at(t_s) -> (6,)`` for the nodes;
        fr_N [N]: (K, n_controls), or (n_controls,) for every rope alike."""
        tr = self.tr
        w = np.zeros(tr.n_w)
        w[tr.idx_tf] = tf_s
        w[tr.idx_fun] = fun_N / tr.force_scale_fu
        w[tr.idx_fut] = fut_N / tr.force_scale_fu
        if tr.idx_fub is not None:
            w[tr.idx_fub] = fub_N / tr.force_scale_fu
        fr = np.broadcast_to(np.asarray(fr_N, float), tr.idx_fr.shape)
        w[tr.idx_fr] = fr / tr.force_scale_fr[:, None]
        times = np.asarray(tr.node_time(tf_s)).ravel()
        for idx, t in zip(tr.idx_states, times):
            w[idx] = state_at(t)
        return w
