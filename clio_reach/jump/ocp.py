"""The jump OCP (paper, Section III) and its transcription: direct collocation or RK4 multiple shooting.

Problem (units SI; frames and symbols as in :mod:`clio_reach.physics.model` and :mod:`clio_reach.physics.leg`):

    min   w_t tf + w_E K(tf) + w_Fr int_0^tf (sum_k Fr_k l_dot_k)^2 dt      (mode "hard"/"soft")
    or    sqrt(|p(tf) - pf|^2 + eps^2) + 1e-3 J                          (mode "miss")
    over  tf in [tf_min, tf_max],  Fr_k,i in [-Fr_max,k, -Fr_min,k] (rope k = 0..K-1, interval
          i = 0..N-1, piecewise constant on N equal intervals of [0, tf]),  the push components
          (Fun, Fut) -- or (Fun, Fut, Fub) for the 3-D push -- in the push frame (n, t, b)
    s.t.  m p'' = m g + sum_k Fr_k (p - a_k)/|p - a_k| + F_push(t),   p(0) = p0, v(0) = 0
          Fun >= 0,  |(Fut, Fub)| <= mu Fun,  |F| <= Fu_max                   (friction cone)
          |F| T_imp <= I_max  (only with a cap robot.impulse_max_Ns > 0)
          d_i(p(t)) >= thr_i - relax_i w(|p(t) - pf|) for every surface i (wall, obstacles;
          w: the landing weight, 1 at pf, 0 beyond the landing radius; see scene),
          Z(t) <= min_k a_k,Z - margin,  |p(t) - a_k| >= l_min for every rope k
          p(tf) = c (hard)  |  |p(tf) - c|^2 <= Delta (soft)  |  free (miss)

with c the landing point: pf itself for a point target; for a landing patch
(:class:`~clio_reach.physics.targets.Patch`, side s, foot tolerance t_f, standoff s_o, surface d)
the foot landing point q = q_f + sig_1 e1 + sig_2 e2 + sig_3 e_X over three more decision
variables, |sig_1|, |sig_2| <= s/2 (bounds) and |d(q - s_o e_X)| <= t_f (one row), and
c = com(q), the centre of mass of that foot point (q itself without a foot offset; with one,
q + r_leg nu(q), :func:`clio_reach.physics.targets.com_point`); q_f (the foot point of pf) and
e1, e2 the patch's tangents are parameters: the hard mode lands anywhere in the patch, the miss
mode minimises the distance |p(tf) - c| from the landing point to the patch, and the landing
rule is centred on c.
A patch of side 0 fixes sig = 0 (IPOPT removes fixed variables) and frees the row: the point
target's NLP, to rounding (tests/test_patches.py).

The effort is that of the total winch power sum_k Fr_k l_dot_k, so that ropes on one anchor are
one rope (two coincident anchors with [-90, -10] N each plan as one with [-180, -20] N; with the
sum of per-rope squares they would pay half the effort); the replay reports each rope's too.

Cost options (:class:`Weights`): ``kinetic = "true"`` is K(tf) = m|v|^2/2; "authors" is the
authors' Mayer term m/2 (l_dot^2 + (|v|^2 - l_dot^2)/l) about the first anchor (their
l (theta_dot^2 + sin^2 theta phi_dot^2) has l where K has l^2); ``effort_time = "normalised"``
integrates the effort over zeta = t/tf (the authors' int_0^1 ... d zeta = (1/tf) int dt).

Pulses (``OCPSettings.impulse_model``, see :mod:`clio_reach.physics.leg`): ``dirac`` -- v(0+) = F Tth / m;
``gaussian`` and ``box`` -- the push acts on [0, Tth], resolved by ``thrust_intervals`` extra
intervals (the first control interval is then [Tth, tf/N]); ``gaussian_fraction`` -- the push
acts on [0, 0.05 tf]: the time grid is the union of the N control intervals and
``thrust_intervals`` equal pieces of [0, 0.05 tf], all fixed shares of tf.

Transcriptions (``OCPSettings.transcription``): "collocation" -- Legendre collocation of degree d
on every interval, the path constraints at the collocation points and the interval ends (and,
in the last interval, the landing approach, at LANDING_POINTS points of its polynomial);
"shooting" -- multiple shooting with M explicit RK4 steps per interval (the effort integral a
quadrature state of the same RK4), the path constraints at every step's end, and those of the
surfaces marked ``between_nodes`` (planes, height maps) and the anchor height also at its middle
(cubic Hermite estimate from the end states); in the last interval every surface at
LANDING_POINTS points of each step.  Both keep the states at the interval ends as nodes,
"collocation" also at its collocation points.

Scaling: Fr_k = Fr_max,k * u_k with u_k in [-1, -Fr_min,k/Fr_max,k]; the push components are
Fu_max times the decision variables.  With one anchor at the origin, Fr_min = 0 and the 2-D push,
the NLP is the single-rope NLP of the paper term for term (the same variables, constraints and
scaling; tests/test_robot_regression.py).

The formulation (this docstring, :func:`build_transcription`) is kept apart from the solver
(:class:`~clio_reach.jump.solver.JumpSolver`): the NLP is built once per scene and settings, with p0, pf, mu, the lift-off
frame and the per-surface thresholds as parameters, and then solved many times.  The three modes
share one NLP (mode = objective weights given as parameters + constraint bounds), so a plan of
one mode warm-starts another, duals included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..physics.leg import (FRACTION_CENTRE, FRACTION_LENGTH, FRACTION_SIGMA, PULSES, gaussian_pulse,
                  impulse_time_s, push_world)
from ..physics.leg import Symbolic
from ..physics.model import RobotParams, cartesian_rhs, rope_vector
from ..physics.targets import com_point
from ..physics.scene import LANDING_SLACK_M, Scene, landing_weight

MODES = ("hard", "soft", "miss")
MISS_SMOOTHING_M = 1e-3   # epsilon of the miss objective sqrt(|p(tf) - pf|^2 + eps^2) [m]
MISS_COST_SHARE = 1e-5    # share of the jump cost J kept in the miss objective [-]; measured on 50
#                           targets at the edge of the reachable region: with 1e-3 the cost pulled
#                           the optimum up to 4 cm short of targets that are reachable (the miss
#                           was biased); 1e-4 left up to 1.1 mm, 1e-5 < 0.1 mm; 1e-6 stalled IPOPT
SCREEN_COST_SHARE = 1e-3  # the same in the sweep's coarse screening solves, which only sort the
#                           targets: one within retry_miss_m is re-solved on the fine transcription
#                           with MISS_COST_SHARE (measured on 30 grid columns: the same reachable
#                           targets as 1e-4 and 1e-5 on the screens, with 9 % fewer iterations)
LANDING_POINTS = 7        # Hermite points per RK4 step of the last interval with every surface constrained
IMPULSE_MODELS = PULSES
KINETIC_COSTS = ("true", "authors")
EFFORT_TIMES = ("physical", "normalised")
TRANSCRIPTIONS = ("collocation", "shooting")
SOLVERS = ("ipopt", "fatrop")


@dataclass(frozen=True)
class Weights:
    """Cost weights: w_t [1/s], w_E [1/J], w_Fr [1/W^2/s] (the authors' reachability weights);
    kinetic: the Mayer term, "true" (K(tf)) or "authors" (their factor l, see the module
    docstring); effort_time: "physical" (int dt) or "normalised" (int d zeta, zeta = t/tf)."""

    w_t: float = 1.0
    w_E: float = 0.01
    w_Fr: float = 0.0005
    kinetic: str = "true"
    effort_time: str = "physical"


@dataclass(frozen=True)
class OCPSettings:
    """Transcription and solver settings.

    n_intervals: N, the number of control intervals; transcription: "collocation" (Legendre
    collocation of ``degree``) or "shooting" (multiple shooting, ``substeps`` RK4 steps per
    interval, the path constraints at the end of every step, the linear ones at its middle too);
    degree: collocation degree; substeps: RK4 steps per interval (shooting);
    impulse_model: "dirac" or "gaussian"; thrust_intervals: collocation intervals on [0, Tth]
    for the gaussian model; tf_min_s / tf_max_s: bounds on tf [s]; terminal: default mode
    ("hard" or "soft"); soft_delta_m2: Delta [m^2] of the soft terminal constraint;
    l_min_m: shortest rope length [m] along the path; anchor_margin_m: the planned path keeps
    Z <= -margin [m] at the collocation points, so that the replay stays below the anchor;
    max_iter / max_wall_time_s: bounds on every IPOPT solve; tol: IPOPT tolerance;
    warm_mu_init, warm_bound_push: IPOPT warm-start settings (measured, see benchmarks);
    mid_jump_clearance_m: the clearance [m] from the wall (the scene's first surface: its signed
    distance, X - h(Y, Z) on a height map) that the path keeps at mid-flight, the node at
    t = tf/2 (the node nearest it for an odd N), as the authors' 2025 rough-wall planner asks
    (1 m); 0: off (the default).
    compiled: IPOPT's derivatives (and fatrop's NLP) as compiled C, cached on disk
    (:mod:`clio_reach.jump.compiled`: ~1.3x faster per solve, the same iterates to the bit):
    "cached" (the default) uses a library the cache holds and compiles none (``clio-reach
    compile`` fills the cache); true also compiles a missing one (~20 s per NLP, once); false:
    CasADi's interpreter always.  Not in a dataset's hash, like ``verbose``.
    solver: "ipopt" (IPOPT with MUMPS, the default) or "fatrop" (a Riccati-based interior-point
    method for the NLP written stage by stage, :mod:`clio_reach.jump.stages`; with ``compiled``
    the NLP and its functions are compiled into one cached library per NLP, about a minute once,
    that every option set's solver is built on: :func:`clio_reach.jump.compiled.fatrop_oracle`).
    fatrop solves every start with multipliers (a neighbour's plan, the chain steps, a start on
    the solution path) and the miss-distance solves from a guess (IPOPT takes over where fatrop
    fails one); IPOPT the hard terminal constraint from a guess, where fatrop failed 60 of 103
    solves of the default sweep.  Measured on the default sweep (configs/paper.toml, compiled,
    one job): per iteration fatrop took 0.4-0.9 ms against IPOPT's 1.7-4.2 ms; its option sets
    per kind of start: :data:`clio_reach.jump.solver.FATROP_STARTS`.
    In the dataset's hash (its iterates differ).
    """

    n_intervals: int = 30
    transcription: str = "collocation"
    degree: int = 3
    substeps: int = 1
    impulse_model: str = "dirac"
    thrust_intervals: int = 8
    tf_min_s: float = 0.3
    tf_max_s: float = 8.0
    terminal: str = "hard"
    soft_delta_m2: float = 1e-4
    max_iter: int = 300
    max_wall_time_s: float = 5.0
    tol: float = 1e-8
    l_min_m: float = 1.0
    anchor_margin_m: float = 0.01
    warm_mu_init: float = 1e-3
    warm_bound_push: float = 1e-6
    mid_jump_clearance_m: float = 0.0
    verbose: bool = False
    compiled: bool | str = "cached"
    solver: str = "ipopt"

    @property
    def compiles(self) -> bool:
        """Compile a missing library (``compiled = true``)."""
        return self.compiled is True

    @property
    def loads_compiled(self) -> bool:
        """Use the cache's libraries (``compiled = true`` or "cached")."""
        return self.compiled is not False


@dataclass
class Transcription:
    """The NLP of one scene/settings pair plus the index maps of its decision vector."""

    nlp: dict
    n_w: int
    n_g: int
    n_p: int
    lbw: np.ndarray
    ubw: np.ndarray
    lbg_base: np.ndarray
    ubg_base: np.ndarray
    idx_tf: int
    idx_fun: int
    idx_fut: int
    idx_fr: np.ndarray      # (K, N) indices of the winch forces, rope by rope
    idx_fub: int | None     # index of the push's b component (3-D push), else None
    idx_states: np.ndarray  # (n_nodes, 6) indices of the state at every node (starts + colloc + end)
    node_time: ca.Function  # (tf) -> times of the nodes [s]
    g_terminal: slice
    g_soft: int
    settings: OCPSettings
    params: RobotParams
    n_surfaces: int
    force_scale_fr: np.ndarray  # (K,) Fr_max,k [N]
    force_scale_fu: float
    interval_of_node: np.ndarray = field(default=None)
    idx_patch: np.ndarray | None = None  # (3,) indices of the patch offsets sig, else None
    far_rows: np.ndarray = field(default=None)  # (n_g,) bool: the rows the far variant has too
    boundary_nodes: np.ndarray = field(default=None)  # (N + 1,) rows of idx_states at the control intervals' ends
    gap_rows: np.ndarray = field(default=None)  # (N,) the first of the 6 rows closing each control interval
    cost_terms: list = field(default=None)  # SX terms whose sum is the cost, each of one interval or
    #                                         of the landing (:mod:`clio_reach.jump.stages`)


def _collocation(degree: int):
    """Legendre collocation points tau_j and the C (derivative), D (end) and B (quadrature)
    coefficients on [0, 1]."""
    tau = np.append(0.0, ca.collocation_points(degree, "legendre"))
    C = np.zeros((degree + 1, degree + 1))
    D = np.zeros(degree + 1)
    B = np.zeros(degree + 1)
    for j in range(degree + 1):
        coeff = np.poly1d([1.0])
        for r in range(degree + 1):
            if r != j:
                coeff *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        D[j] = coeff(1.0)
        dcoeff = np.polyder(coeff)
        for r in range(degree + 1):
            C[j, r] = dcoeff(tau[r])
        B[j] = np.polyint(coeff)(1.0)
    return tau, C, D, B


def _lagrange(tau, s):
    """Values at s of the Lagrange basis polynomials on the points tau."""
    out = np.ones(len(tau))
    for j in range(len(tau)):
        for r in range(len(tau)):
            if r != j:
                out[j] *= (s - tau[r]) / (tau[j] - tau[r])
    return out


def _hermite_point(xa, xb, h, s):
    """Position [m] at the share s of a step of length h [s] between the states xa and xb, by
    the cubic Hermite interpolant of their positions and velocities (padded to a state)."""
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    pos = h00 * xa[0:3] + h10 * h * xa[3:6] + h01 * xb[0:3] + h11 * h * xb[3:6]
    return ca.vertcat(pos, ca.DM.zeros(3))


def build_transcription(scene: Scene, params: RobotParams, settings: OCPSettings,
                        weights: Weights, landing_radius_m: float = 0.3, patch=None,
                        landing: bool = True) -> Transcription:
    """Transcribe the OCP on N (+ thrust) intervals by ``settings.transcription``;
    ``landing_radius_m`` [m]: the surface constraints are relaxed only that close to the landing
    point; ``patch``: a :class:`~clio_reach.physics.targets.Patch` to land in, None: the point pf.
    ``landing=False``: the *far* variant, for targets farther than the landing radius from
    every surface (see :meth:`JumpSolver.landing_needed`): no relaxation near the landing point
    and no landing points, its rows those of the full NLP where ``Transcription.far_rows`` is
    True, in the same order."""
    if settings.impulse_model not in IMPULSE_MODELS:
        raise ValueError(f"impulse_model must be one of {IMPULSE_MODELS}")
    if settings.transcription not in TRANSCRIPTIONS:
        raise ValueError(f"transcription must be one of {TRANSCRIPTIONS}")
    N, d = settings.n_intervals, settings.degree
    tau, C, D, B = _collocation(d)
    m, tth = params.mass_kg, params.tth_s
    pulse = settings.impulse_model
    surfaces = scene.surfaces
    n_surf = len(surfaces)
    ropes = params.ropes
    sfr = np.array([a.fr_max_N for a in ropes], float)
    sfu = params.fu_max_N
    z_top = min(float(a.position_m[2]) for a in ropes)  # the path stays below every anchor

    # parameters: p0(3) pf(3) mu n(3) t(3) thresholds(n_surf) a_cost b_miss [patch e1(3) e2(3) q_f(3)]
    P = ca.SX.sym("P", 13 + n_surf + 2 + (9 if patch is not None else 0))
    p0, pf, mu = P[0:3], P[3:6], P[6]
    nrm, tan = P[7:10], P[10:13]
    thr = P[13:13 + n_surf]
    a_cost, b_miss = P[13 + n_surf], P[14 + n_surf]
    if patch is None:
        land = pf  # the landing point c
    else:  # c in the patch: the offsets sig are decision variables, appended last (below)
        e1, e2, q_f = P[15 + n_surf:18 + n_surf], P[18 + n_surf:21 + n_surf], P[21 + n_surf:24 + n_surf]
        sig = ca.SX.sym("patch", 3)
        foot = patch.foot_landing(q_f, e1, e2, sig)  # the foot lands in the patch ...
        land = com_point(params, foot, Symbolic())  # ... and the centre of mass above it

    w, lbw, ubw = [], [], []
    g, lbg, ubg = [], [], []
    node_state_idx = []
    node_tau = []  # (kind, value) for node times
    node_interval = []

    def counter(parts):
        """The number of entries in the list ``parts`` of column vectors (only ever appended to),
        counted once per part: the build stays linear in the NLP's size."""
        seen = [0, 0]  # parts counted, their entries

        def count():
            while seen[0] < len(parts):
                seen[1] += int(parts[seen[0]].numel())
                seen[0] += 1
            return seen[1]
        return count

    n_w_so_far, n_g_so_far = counter(w), counter(g)

    def new_var(name, n, lb, ub):
        start = n_w_so_far()
        v = ca.SX.sym(name, n)
        w.append(v)
        lbw.extend([lb] * n if np.isscalar(lb) else lb)
        ubw.extend([ub] * n if np.isscalar(ub) else ub)
        return v, np.arange(start, start + n)

    tf, i_tf = new_var("tf", 1, settings.tf_min_s, settings.tf_max_s)
    fun_h, i_fun = new_var("fun", 1, 0.0, 1.0)
    fut_h, i_fut = new_var("fut", 1, -1.0, 1.0)
    push_h = [fun_h, fut_h]
    i_fub = None
    if params.n_push == 3:
        fub_h, i_fub = new_var("fub", 1, -1.0, 1.0)
        push_h.append(fub_h)
    fr_h, i_fr = [], []
    for k, a in enumerate(ropes):
        v, idx = new_var("fr" if k == 0 else f"fr{k}", N, -1.0, 0.0 - a.fr_min_N / a.fr_max_N)
        fr_h.append(v)
        i_fr.append(idx)
    comps = [sfu * c for c in push_h]  # push components [N] in the push frame

    def push_force(pos):
        """Push force [N] in the world frame for unit profile at position ``pos``."""
        return ca.vertcat(*push_world(comps, pos, params.push_frame, nrm, tan, ropes[0].position_m,
                                      sqrt=ca.sqrt))

    def fr_of(k):
        """The winch forces [N] of control interval k, rope by rope."""
        return [float(sfr[j]) * fr_h[j][k] for j in range(len(ropes))]

    big = np.inf  # states are unbounded (bounds would only add barrier terms)
    x_lb = [-big] * 6
    x_ub = [big] * 6

    # intervals: (length expr, Fr exprs, push profile or None, tag); a profile is
    # (pulse, start of the interval [s or share of tf], length [same unit])
    intervals = []
    control_of = []  # the control interval (the index of its winch forces) of every interval
    if pulse in ("gaussian", "box"):
        M = settings.thrust_intervals
        h_th = tth / M
        for k in range(M):
            intervals.append((h_th, fr_of(0), (k * h_th, h_th), ("thrust", k)))
            control_of.append(0)
        h0 = tf / N - tth
        intervals.append((h0, fr_of(0), None, ("flight", 0)))
        control_of.append(0)
        for k in range(1, N):
            intervals.append((tf / N, fr_of(k), None, ("flight", k)))
            control_of.append(k)
    elif pulse == "gaussian_fraction":
        # breakpoints in normalised time: the control grid and M pieces of [0, 0.05]
        M = settings.thrust_intervals
        zs = sorted(set([round(k / N, 15) for k in range(N + 1)]
                        + [round(j * FRACTION_LENGTH / M, 15) for j in range(M + 1)]))
        for za, zb in zip(zs[:-1], zs[1:]):
            k = min(int(0.5 * (za + zb) * N), N - 1)
            prof = (za, zb - za) if zb <= FRACTION_LENGTH + 1e-12 else None
            intervals.append((tf * (zb - za), fr_of(k), prof, ("thrust" if prof else "flight", k)))
            control_of.append(k)
    else:
        for k in range(N):
            intervals.append((tf / N, fr_of(k), None, ("flight", k)))
            control_of.append(k)

    X0, i_x0 = new_var("X0", 6, x_lb, x_ub)
    if pulse == "dirac":
        v_plus = push_force(p0) * tth / m
        g.append(X0 - ca.vertcat(p0, v_plus))
    else:
        g.append(X0 - ca.vertcat(p0, ca.DM.zeros(3)))
    lbg.extend([0.0] * 6)
    ubg.extend([0.0] * 6)
    node_state_idx.append(i_x0)
    node_tau.append((0, 0.0))
    node_interval.append(0)
    boundary = [0]   # the nodes at the ends of the control intervals (stage boundaries) ...
    gap_rows = []    # ... and the first of the 6 rows x_end - X that close each

    # landing: relax_i = max(0, thr_i - d_i(c)) + slack, applied with the weight w(|p - c|)
    relax = [ca.fmax(thr[i] - s.signed_distance(land, sqrt=ca.sqrt), 0.0) + LANDING_SLACK_M
             for i, s in enumerate(surfaces)]

    not_far = []  # the rows of g that the far variant (landing=False) lacks

    def path_rows(pos, land, thr, relax, curved):
        """The rows of :func:`path_constraints` at the position ``pos`` [m]: (expression, lower
        bound, upper bound, in the far variant: "always" where the point is in it, "far_curved"
        where also the point's ``far_curved`` must hold) per row."""
        rows = []
        near = landing_weight(ca.sumsqr(pos - land), landing_radius_m, fmax=ca.fmax) if landing else None
        for i, s in enumerate(surfaces):
            if curved or s.between_nodes:
                d = s.signed_distance(pos, sqrt=ca.sqrt) - thr[i]
                rows.append((d + relax[i] * near if landing else d, 0.0, ca.inf,
                             "always" if s.between_nodes else "far_curved"))
        rows.append((pos[2], -ca.inf, z_top - settings.anchor_margin_m, "always"))
        if curved:
            for a in ropes:  # every rope no shorter than l_min (the model is singular at l = 0)
                rows.append((ca.sumsqr(ca.vertcat(*rope_vector(pos, a.position_m))), settings.l_min_m**2,
                             ca.inf, "far_curved"))
        return rows

    # the path rows of a point as a Function of (pos, c, thr, relax), one per ``curved``, built
    # once and inlined at every point (as the flight step, below: the same operations, row for
    # row, at a fraction of the Python calls)
    pos_sym, land_sym = ca.SX.sym("pos", 3), ca.SX.sym("c", 3)
    thr_sym, relax_sym = ca.SX.sym("thr", n_surf), ca.SX.sym("relax", n_surf)
    path_fns = {}

    def path_fn(curved):
        if curved not in path_fns:
            rows = path_rows(pos_sym, land_sym, [thr_sym[i] for i in range(n_surf)],
                             [relax_sym[i] for i in range(n_surf)], curved)
            fn = ca.Function(f"path_rows_{int(curved)}", [pos_sym, land_sym, thr_sym, relax_sym],
                             [ca.vertcat(*[r[0] for r in rows])])
            path_fns[curved] = (fn, [r[1:] for r in rows])
        return path_fns[curved]

    relax_vec = ca.vertcat(*relax) if n_surf else ca.SX(0, 1)

    def path_constraints(x, curved=True, far_curved=True):
        """Clearance from every surface (relaxed near pf), below the anchors, every rope no
        shorter than l_min; ``curved=False``: only the surfaces marked ``between_nodes`` and the
        anchors' height.  ``far_curved``: the ``curved`` of this point in the far variant (None:
        the point is not in it)."""
        fn, bounds = path_fn(bool(curved))
        values = fn(x[0:3], land, thr, relax_vec)
        for j, (lb, ub, far) in enumerate(bounds):
            g.append(values[j])
            lbg.append(lb)
            ubg.append(ub)
            if far_curved is None or (far == "far_curved" and not far_curved):
                not_far.append(n_g_so_far() - 1)

    def pulse_shape(push, t_loc):
        """The pulse's factor at local time t_loc (share of the thrust interval ``push``): the
        push force [N] is push_force * factor (None: the box, a constant force)."""
        if pulse == "gaussian_fraction":
            z = push[0] + t_loc * push[1]
            return math.exp(-0.5 * ((z - FRACTION_CENTRE) / FRACTION_SIGMA) ** 2)
        if pulse == "box":
            return None
        return float(gaussian_pulse(push[0] + t_loc * push[1], tth))

    def shaped(force, factor):
        """The push force [N] at the pulse's ``factor`` (:func:`pulse_shape`)."""
        if pulse == "gaussian_fraction":
            return force * factor
        if pulse == "box":
            return force
        return force * tth * factor

    def winch_power_sq_expr(x, fr):
        """(sum_k Fr_k l_dot_k)^2 [W^2]: the square of the total winch power."""
        pos, vel = x[0:3], x[3:6]
        power = None
        for a, f in zip(ropes, fr):
            r = ca.vertcat(*rope_vector(pos, a.position_m))
            term = f * ca.dot(r, vel) / ca.norm_2(r)
            power = term if power is None else power + term
        return power ** 2

    # The flight dynamics, the winch power and a whole RK4 flight step as Functions of (x, Fr,
    # h), built once and inlined into the NLP at every node: a call of an SX Function on SX
    # arguments replays its operations, so the NLP is the one written out node by node, operation
    # for operation (the same serialised f and g on every shipped config, pulse, transcription
    # and patch), at a fraction of the Python calls: a build takes 2.3-3.5x less CPU
    # (configs/paper.toml 0.18-0.21 s against 0.47-0.59 s, two-ropes.toml 0.25-0.32 s against
    # 0.84-0.92 s, on a slow day), and every planner, worker and `clio-reach solve` builds one
    # or two (the full NLP and its far variant)
    x_sym, fr_sym = ca.SX.sym("x", 6), ca.SX.sym("fr", len(ropes))
    fr_list = [fr_sym[j] for j in range(len(ropes))]
    flight_rhs = ca.Function("flight_rhs", [x_sym, fr_sym],
                             [ca.vertcat(*cartesian_rhs(x_sym, fr_list, params, sqrt=ca.sqrt))])
    power_sq = ca.Function("winch_power_sq", [x_sym, fr_sym], [winch_power_sq_expr(x_sym, fr_list)])

    def winch_power_sq(x, fr):
        return power_sq(x, ca.vertcat(*fr))

    # ... and the dynamics during the push, a Function of (x, Fr, the push components, the
    # surface frame's normal and tangent, the pulse's factor at that time)
    comps_sym, nrm_sym, tan_sym = ca.SX.sym("comps", len(comps)), ca.SX.sym("n", 3), ca.SX.sym("t", 3)
    factor_sym = ca.SX.sym("factor")
    push_sym = shaped(ca.vertcat(*push_world([comps_sym[i] for i in range(len(comps))], x_sym[0:3],
                                             params.push_frame, nrm_sym, tan_sym, ropes[0].position_m,
                                             sqrt=ca.sqrt)), factor_sym)
    thrust_rhs = ca.Function("thrust_rhs", [x_sym, fr_sym, comps_sym, nrm_sym, tan_sym, factor_sym],
                             [ca.vertcat(*cartesian_rhs(x_sym, fr_list, params, push_sym, sqrt=ca.sqrt))])
    comps_vec = ca.vertcat(*comps)

    def rhs(xx, fr, push, t_loc):
        """The state's time derivative at local time t_loc of an interval (``push``: its thrust
        profile, None in flight)."""
        if push is None:
            return flight_rhs(xx, ca.vertcat(*fr))
        factor = pulse_shape(push, t_loc)
        return thrust_rhs(xx, ca.vertcat(*fr), comps_vec, nrm, tan, 1.0 if factor is None else factor)

    def rk4_step(x, fr, push, t0, hs, M):
        """One RK4 step of length hs [s] from the state x at the share t0 of its interval (of M
        steps): the next state and the step's share of the effort integral [W^2 s] (a
        quadrature state of the same RK4)."""
        k1 = rhs(x, fr, push, t0)
        x2 = x + hs / 2 * k1
        k2 = rhs(x2, fr, push, t0 + 0.5 / M)
        x3 = x + hs / 2 * k2
        k3 = rhs(x3, fr, push, t0 + 0.5 / M)
        x4 = x + hs * k3
        k4 = rhs(x4, fr, push, t0 + 1.0 / M)
        term = hs / 6 * (winch_power_sq(x, fr) + 2 * winch_power_sq(x2, fr)
                         + 2 * winch_power_sq(x3, fr) + winch_power_sq(x4, fr))
        return x + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4), term

    hs_sym = ca.SX.sym("hs")
    rk4_flight = ca.Function("rk4_flight", [x_sym, fr_sym, hs_sym],
                             list(rk4_step(x_sym, fr_list, None, 0.0, hs_sym, 1)))

    effort = 0.0
    effort_parts = []  # the effort integral interval by interval (the same terms as ``effort``)
    Xk = X0
    end_nodes = []  # the state at every interval's end
    for ii, (h, fr, push, tag) in enumerate(intervals):
        part = 0.0
        if settings.transcription == "collocation":
            Xc = []
            for j in range(d):
                xc, i_xc = new_var(f"Xc_{ii}_{j}", 6, x_lb, x_ub)
                Xc.append(xc)
                node_state_idx.append(i_xc)
                node_tau.append((ii, tau[j + 1]))
                node_interval.append(ii)
            x_end = D[0] * Xk
            for j in range(1, d + 1):
                xp = C[0, j] * Xk
                for r in range(d):
                    xp = xp + C[r + 1, j] * Xc[r]
                f = rhs(Xc[j - 1], fr, push, tau[j])
                g.append(h * f - xp)
                lbg.extend([0.0] * 6)
                ubg.extend([0.0] * 6)
                term = B[j] * h * winch_power_sq(Xc[j - 1], fr)
                effort = effort + term
                part = part + term
                x_end = x_end + D[j] * Xc[j - 1]
                path_constraints(Xc[j - 1])
            if landing and ii == len(intervals) - 1:  # the landing approach: as in shooting, below
                for frac in np.arange(1, LANDING_POINTS + 1) / (LANDING_POINTS + 1):
                    lag = _lagrange(tau, frac)
                    path_constraints(sum((lag[r] * (Xk if r == 0 else Xc[r - 1]) for r in range(d + 1)),
                                         ca.DM.zeros(6)), far_curved=None)
        else:
            # RK4 on [0, h] in M steps; the effort integral is a quadrature state of the same RK4
            M = settings.substeps
            hs = h / M
            x = Xk
            for sub in range(M):
                if push is None and isinstance(hs, ca.SX):  # a flight step: the Function of it
                    x_next, term = rk4_flight(x, ca.vertcat(*fr), hs)
                else:
                    x_next, term = rk4_step(x, fr, push, sub / M, hs, M)
                effort = effort + term
                part = part + term
                # the anchor height and the surfaces marked between_nodes (planes: linear; height
                # maps: rough, plans cut through bulges between nodes) hold at the step's middle
                # too, estimated by the cubic Hermite interpolant: without it, wind-in plans rose
                # up to 12 mm above the anchor between nodes on the replay.  The pillar stays at
                # the nodes (measured: at the middles too, it costs 30 % more time per solve);
                # the replay checks every constraint along the whole path.
                # In the last interval (the landing approach, where the path meets the target's
                # surface) every surface is constrained at LANDING_POINTS points of each step:
                # its nodes lie 0.8-2.5 m apart, and on Exp. 1-3 the replay passed up to 12 cm
                # inside the pillar's clearance between them (with 3 points: still 2 cm)
                # (the far variant: the middle alone, as in the other intervals)
                last = landing and ii == len(intervals) - 1
                n_pts = LANDING_POINTS if last else 1
                for frac in np.arange(1, n_pts + 1) / (n_pts + 1):
                    path_constraints(_hermite_point(x, x_next, hs, frac), curved=last,
                                     far_curved=False if frac == 0.5 else None)
                x = x_next
                if sub < M - 1:
                    path_constraints(x)
            x_end = x
        effort_parts.append(part)
        Xk, i_xk = new_var(f"X_{ii + 1}", 6, x_lb, x_ub)
        if ii == len(intervals) - 1 or control_of[ii + 1] != control_of[ii]:  # a control interval ends
            boundary.append(len(node_state_idx))
            gap_rows.append(n_g_so_far())
        node_state_idx.append(i_xk)
        node_tau.append((ii, 1.0))
        node_interval.append(ii)
        g.append(x_end - Xk)
        lbg.extend([0.0] * 6)
        ubg.extend([0.0] * 6)
        path_constraints(Xk)
        end_nodes.append(Xk)

    # node times as a function of tf
    tf_s = ca.SX.sym("tf_s")
    starts, lengths = [], []
    t_acc = 0.0
    for (h, _, push, tag) in intervals:
        hh = ca.substitute(ca.SX(h), tf, tf_s) if isinstance(h, ca.SX) else ca.SX(h)
        starts.append(t_acc)
        lengths.append(hh)
        t_acc = t_acc + hh
    times = []
    for (ii, tv) in node_tau:
        times.append(starts[ii] + tv * lengths[ii])
    node_time = ca.Function("node_time", [tf_s], [ca.vertcat(*times)])

    if settings.mid_jump_clearance_m > 0.0:
        # the node at t = tf/2: node times are affine in tf (the thrust intervals have a fixed
        # length), so the interval end whose time at tf = 1 s is nearest 0.5 s is the one for
        # every tf
        at_1s = np.asarray(node_time(1.0)).ravel()[[j for j, (_, tv) in enumerate(node_tau) if tv == 1.0]]
        k_mid = int(np.argmin(np.abs(at_1s - 0.5)))
        g.append(surfaces[0].signed_distance(end_nodes[k_mid][0:3], sqrt=ca.sqrt))
        lbg.append(settings.mid_jump_clearance_m)
        ubg.append(ca.inf)

    if pulse in ("gaussian", "box"):
        g.append(tf / N - tth)  # the first flight interval must have non-negative length
        lbg.append(0.0)
        ubg.append(ca.inf)

    # friction cone and push bound (scaled by Fu_max): the 2-D push's |Fut| <= mu Fun as two
    # linear rows, the 3-D push's |(Fut, Fub)| <= mu Fun as one quadratic row (Fun >= 0 is a bound)
    if len(push_h) == 2:
        g.append(ca.vertcat(fut_h - mu * fun_h, -fut_h - mu * fun_h, fun_h**2 + fut_h**2))
        lbg.extend([-ca.inf, -ca.inf, -ca.inf])
        ubg.extend([0.0, 0.0, 1.0])
    else:
        g.append(ca.vertcat(fut_h**2 + fub_h**2 - mu**2 * fun_h**2, fun_h**2 + fut_h**2 + fub_h**2))
        lbg.extend([-ca.inf, -ca.inf])
        ubg.extend([0.0, 1.0])

    if params.impulse_max_Ns > 0.0:  # |F| T <= I_max (T grows with tf for gaussian_fraction)
        scale = sfu * impulse_time_s(pulse, tth, tf) / params.impulse_max_Ns
        g.append(scale**2 * ca.sumsqr(ca.vertcat(*push_h)))
        lbg.append(-ca.inf)
        ubg.append(1.0)

    # terminal rows: p(tf) - c (3), then |p(tf) - c|^2 (1); a patch: then the foot's distance
    # d(q - standoff e_X) to its surface (1), the offsets sig last in the decision vector
    n_before = n_g_so_far()
    miss_vec = Xk[0:3] - land
    g.append(miss_vec)
    lbg.extend([0.0] * 3)
    ubg.extend([0.0] * 3)
    g.append(ca.sumsqr(miss_vec))
    lbg.append(-ca.inf)
    ubg.append(ca.inf)
    i_sig = None
    if patch is not None:
        surf = surfaces[patch.surface_index(scene)]
        g.append(surf.signed_distance(foot - ca.vertcat(patch.standoff_m, 0.0, 0.0), sqrt=ca.sqrt))
        h, t_f = patch.half_m, patch.foot_tol_m
        if h > 0.0:
            lbg.append(-t_f)
            ubg.append(t_f)
            _, i_sig = new_var("patch", 3, [-h, -h, -ca.inf], [h, h, ca.inf])
        else:  # side 0: the point pf (sig fixed, the row free)
            lbg.append(-ca.inf)
            ubg.append(ca.inf)
            _, i_sig = new_var("patch", 3, 0.0, 0.0)
        w[-1] = sig

    if weights.kinetic == "authors":
        r_f = ca.vertcat(*rope_vector(Xk[0:3], ropes[0].position_m))
        l_f = ca.norm_2(r_f)
        ld_f = ca.dot(r_f, Xk[3:6]) / l_f
        kf = 0.5 * m * (ld_f**2 + (ca.sumsqr(Xk[3:6]) - ld_f**2) / l_f)
    else:
        kf = 0.5 * m * ca.sumsqr(Xk[3:6])
    if weights.effort_time == "normalised":
        effort = effort / tf
    # mode "miss": a smoothed distance (an exact penalty: reachable targets get a miss of ~0)
    # plus a small share of the jump cost, which keeps the KKT matrix regular once miss ~ 0
    J = a_cost * (weights.w_t * tf + weights.w_E * kf + weights.w_Fr * effort) \
        + b_miss * ca.sqrt(ca.sumsqr(miss_vec) + MISS_SMOOTHING_M**2)
    # the same cost as a sum of terms of one interval each (for the stage-wise layout)
    cost_terms = [a_cost * weights.w_t * tf, a_cost * weights.w_E * kf,
                  b_miss * ca.sqrt(ca.sumsqr(miss_vec) + MISS_SMOOTHING_M**2)]
    cost_terms += [a_cost * weights.w_Fr * (e / tf if weights.effort_time == "normalised" else e)
                   for e in effort_parts]

    wv = ca.vertcat(*w)
    gv = ca.vertcat(*g)
    far_rows = np.ones(int(gv.numel()), bool)
    far_rows[not_far] = False

    return Transcription(
        nlp={"x": wv, "p": P, "f": J, "g": gv},
        n_w=int(wv.numel()), n_g=int(gv.numel()), n_p=int(P.numel()),
        lbw=np.array(lbw, float), ubw=np.array(ubw, float),
        lbg_base=np.array(lbg, float), ubg_base=np.array(ubg, float),
        idx_tf=int(i_tf[0]), idx_fun=int(i_fun[0]), idx_fut=int(i_fut[0]), idx_fr=np.array(i_fr),
        idx_fub=None if i_fub is None else int(i_fub[0]),
        idx_states=np.array(node_state_idx), node_time=node_time,
        g_terminal=slice(n_before, n_before + 3), g_soft=n_before + 3,
        settings=settings, params=params, n_surfaces=n_surf,
        force_scale_fr=sfr, force_scale_fu=sfu,
        interval_of_node=np.array(node_interval), idx_patch=i_sig, far_rows=far_rows,
        boundary_nodes=np.array(boundary), gap_rows=np.array(gap_rows), cost_terms=cost_terms,
    )
