"""The jump OCP (paper, Section III) and its transcription: direct collocation or RK4 multiple shooting.

Problem (units SI; frames and symbols as in :mod:`clio_reach.physics.model` and :mod:`clio_reach.physics.leg`):

    min   w_t tf + w_E K(tf) + w_Fr int_0^tf (sum_k Fr_k l_dot_k)^2 dt      (mode "hard")
    or    sqrt(|p(tf) - pf|^2 + eps^2) + 1e-3 J                          (mode "miss")
    (J: the jump cost above, or with ``weights.objective`` "energy" / "time" the winch energy
    sum_k int |Fr_k l_dot_k| dt (smoothed) or tf, each plus a small share of the jump cost:
    :class:`Weights`)
    over  tf in [tf_min, tf_max],  Fr_k,i in [-Fr_max,k, -Fr_min,k] (rope k = 0..K-1, interval
          i = 0..N-1, piecewise constant on N equal intervals of [0, tf]; a pulse on [0, Tth]:
          i = 0..N, the push [0, Tth] and N equal intervals of [Tth, tf]),  the push components
          (Fun, Fut) -- or (Fun, Fut, Fub) for the 3-D push -- in the push frame (n, t, b)
    s.t.  m p'' = m g + sum_k Fr_k (p - a_k)/|p - a_k| + F_push(t),   p(0) = p0, v(0) = 0
          Fun >= 0,  |(Fut, Fub)| <= mu Fun,  |F| <= Fu_max                   (friction cone)
          |F| T_imp <= I_max  (only with a cap robot.impulse_max_Ns > 0)
          d_i(p(t)) >= thr_i - relax_i w(|p(t) - pf|) for every surface i (wall, obstacles;
          w: the landing weight, 1 at pf, 0 beyond the landing radius; see scene),
          Z(t) <= min_k a_k,Z - margin,  |p(t) - a_k| >= l_min for every rope k
          p(tf) = c (hard)  |  free (miss)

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
``gaussian`` and ``box`` -- the push acts on [0, Tth], a control interval of its own (its own
Fr_k,0), resolved by ``thrust_intervals`` intervals, and the N control intervals share [Tth, tf]
(tf down to anything above Tth); ``gaussian_fraction`` -- the push
acts on [0, 0.05 tf]: the time grid is the union of the N control intervals and
``thrust_intervals`` equal pieces of [0, 0.05 tf], all fixed shares of tf.  During the push the
force is s(t) F with the profile s of :func:`clio_reach.physics.leg.pulse_shape` (one push
model for the OCP and the replays).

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
frame and the per-surface thresholds as parameters, and then solved many times.  The two modes
share one NLP (mode = objective weights given as parameters + constraint bounds), so a plan of
one mode warm-starts another, duals included.

The settings (:class:`OCPSettings`) are the problem (:class:`OCPProblem`), the method
(:class:`OCPMethod`) and the solver (:class:`SolverSettings`).  The build, in the order of the
NLP's variables and rows: the parameter vector (:class:`ParameterLayout`), the controls
(:func:`control_variables`) and the intervals (:func:`interval_grid`), the dynamics
(:class:`Dynamics`) and the path rows (:class:`PathRows`) interval by interval
(:func:`transcribe_intervals`: :func:`collocation_interval` or :func:`shooting_interval`), the
rows of mid-flight, the push and the landing (:func:`mid_jump_row`, :func:`push_rows`,
:func:`terminal_rows`) and the cost (:func:`cost`); tests/test_nlp_identity.py holds every
shipped config's NLP row for row.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

import casadi as ca
import numpy as np

from ..physics.leg import (FRACTION_LENGTH, PULSES, Symbolic, gaussian_pulse,  # noqa: F401 (gaussian_pulse: re-exported)
                           impulse_time_s, pulse_shape, push_world)
from ..physics.model import RobotParams, cartesian_rhs, rope_vector
from ..physics.targets import com_point
from ..physics.scene import LANDING_SLACK_M, Scene, landing_weight
from .plan_check import equal_controls_s

MODES = ("hard", "miss")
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
OBJECTIVES = ("cost", "energy", "time")  # Weights.objective
ENERGY_SCALE_J = 100.0    # the energy objective is the winch energy in units of this [J] (~1 on a jump)
TIME_SCALE_S = 1.0        # the time objective is tf in units of this [s]
POWER_SMOOTHING_W = 1.0   # eps of the energy objective's |P| ~ sqrt(P^2 + eps^2) - eps [W]: it is below
#                           sum_k int |P_k| dt by at most K eps tf (4 J for two ropes and 2 s; the
#                           plan's replayed winch energy is exact).  Measured: with 0.1 W IPOPT hit
#                           its iteration cap on 3 of 9 single-rope jumps of a 3 x 3 lattice whose
#                           rope goes slack (P ~ 0 over long stretches), 1 W solved all; on the
#                           two-rope example jump 175.5 J with 1 W, 175.1 J with 0.1 W
OBJECTIVE_COST_SHARE = 1e-3  # the share of the jump cost J kept in the energy and time objectives [-]:
#                              a tie-break where the winch energy or tf leaves the plan free (a slack
#                              rope, the controls of a time-optimal jump); on the two-rope example
#                              jump 1e-4: 175.3 J (211 iterations), 1e-3: 175.5 J (104), 1e-2: 177.8 J
TRANSCRIPTIONS = ("collocation", "shooting")
SOLVERS = ("ipopt", "fatrop")


@dataclass(frozen=True)
class Weights:
    """Cost weights: w_t [1/s], w_E [1/J], w_Fr [1/W^2/s] (the authors' reachability weights);
    kinetic: the Mayer term, "true" (K(tf)) or "authors" (their factor l, see the module
    docstring); effort_time: "physical" (int dt) or "normalised" (int d zeta, zeta = t/tf);
    w_dFr [1/N]: the weight of sum_k sum_i (Fr_k,i+1 - Fr_k,i), the authors' two-rope
    "smoothness" sum(diff(Fr)) per rope, which telescopes to sum_k (Fr_k,N-1 - Fr_k,0) (the
    last interval's winch forces less the first's; 0: off, the default).

    objective: what a plan minimises.  "cost" (the default): the jump cost J = w_t tf + w_E K(tf)
    + w_Fr effort (+ the w_dFr term).  "energy": the winch energy sum_k int |Fr_k l_dot_k| dt
    (what a replay reports as ``winch_energy_J``, motor plus brake), in units of
    :data:`ENERGY_SCALE_J`, smoothed as sum_k int (sqrt(P_k^2 + eps^2) - eps) dt with eps =
    :data:`POWER_SMOOTHING_W` and the same RK4 (or collocation) quadrature as the effort, plus
    :data:`OBJECTIVE_COST_SHARE` J as a tie-break.  "time": tf / :data:`TIME_SCALE_S` plus that
    share of J.  (The jump graph's ``[graph] objective`` sets it for every edge.)"""

    w_t: float = 1.0
    w_E: float = 0.01
    w_Fr: float = 0.0005
    kinetic: str = "true"
    effort_time: str = "physical"
    w_dFr: float = 0.0
    objective: str = "cost"


@dataclass(frozen=True)
class OCPProblem:
    """What the physics asks of a jump (the ``[ocp]`` keys of the problem).

    impulse_model: the pulse, one of :data:`clio_reach.physics.leg.PULSES`; tf_min_s /
    tf_max_s: bounds on tf [s]; l_min_m: shortest rope length [m] along the path;
    anchor_margin_m: the planned path keeps Z <= min_k a_k,Z - margin [m], so that the replay
    stays below the anchor; mid_jump_clearance_m: the clearance [m] from the wall (the scene's
    first surface: its signed distance, X - h(Y, Z) on a height map) that the path keeps at
    mid-flight, the node at t = tf/2 (the node nearest it for an odd N), as the authors' 2025
    rough-wall planner asks (1 m); 0: off (the default).  terminal_tol_m: the landing may lie
    up to this far [m] from the landing point c, |p(tf) - c| <= terminal_tol_m (the authors'
    two-rope planner's fixed slack, 0.02 m): the target is that ball, and the replay's landing
    error its distance from it; 0: p(tf) = c (the default)."""

    impulse_model: str = "dirac"
    tf_min_s: float = 0.3
    tf_max_s: float = 8.0
    l_min_m: float = 1.0
    anchor_margin_m: float = 0.01
    mid_jump_clearance_m: float = 0.0
    terminal_tol_m: float = 0.0


@dataclass(frozen=True)
class OCPMethod:
    """How the OCP is transcribed (the ``[ocp]`` keys of the method).

    n_intervals: N, the number of control intervals; transcription: "collocation" (Legendre
    collocation of ``degree``) or "shooting" (multiple shooting, ``substeps`` RK4 steps per
    interval, the path constraints at the end of every step, the linear ones at its middle too);
    degree: collocation degree; substeps: RK4 steps per interval (shooting);
    thrust_intervals: the intervals resolving a pulse with a duration (gaussian, box: on
    [0, Tth]; gaussian_fraction: on [0, 0.05 tf])."""

    n_intervals: int = 30
    transcription: str = "collocation"
    degree: int = 3
    substeps: int = 1
    thrust_intervals: int = 8


@dataclass(frozen=True)
class SolverSettings:
    """How the NLP is solved (the ``[ocp]`` keys of the solver; the option sets per kind of
    start, the presets, are :mod:`clio_reach.jump.solver`'s).

    max_iter: a bound on every IPOPT solve; max_cpu_time_s [s]: the CPU-time limit of every solve
    (IPOPT's ``max_cpu_time``; fatrop's, :mod:`clio_reach.jump.hard_limit`; named
    ``max_wall_time_s`` before IPOPT's limit was CPU time too, a name still read,
    :data:`RENAMED_KEYS`); tol: IPOPT tolerance.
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

    max_iter: int = 300
    max_cpu_time_s: float = 5.0
    tol: float = 1e-8
    verbose: bool = False
    compiled: bool | str = True
    solver: str = "fatrop"

    @property
    def compiles(self) -> bool:
        """Compile a missing library (``compiled = true``)."""
        return self.compiled is True

    @property
    def loads_compiled(self) -> bool:
        """Use the cache's libraries (``compiled = true`` or "cached")."""
        return self.compiled is not False


def _part(settings, cls):
    """The ``cls`` part (a dataclass whose fields ``settings`` has) of ``settings``."""
    return cls(**{f.name: getattr(settings, f.name) for f in fields(cls)})


@dataclass(frozen=True)
class OCPSettings(SolverSettings, OCPMethod, OCPProblem):
    """The ``[ocp]`` section: the problem (:class:`OCPProblem`, what the physics asks), the
    method (:class:`OCPMethod`, how it is transcribed) and the solver (:class:`SolverSettings`,
    how it is solved), their keys side by side as the TOML has them; ``.problem``,
    ``.method``, ``.solver_settings`` give each part on its own.  The keys once here that no
    config or user needed are :data:`REMOVED_KEYS`, the renamed ones :data:`RENAMED_KEYS`."""

    @property
    def problem(self) -> OCPProblem:
        return _part(self, OCPProblem)

    @property
    def method(self) -> OCPMethod:
        return _part(self, OCPMethod)

    @property
    def solver_settings(self) -> SolverSettings:
        return _part(self, SolverSettings)

    @classmethod
    def of(cls, problem: OCPProblem = OCPProblem(), method: OCPMethod = OCPMethod(),
           solver: SolverSettings = SolverSettings()) -> "OCPSettings":
        return cls(**asdict(problem), **asdict(method), **asdict(solver))


# [ocp] keys removed in 0.x, with the one value each still accepts (what the code always does:
# a config or a stored dataset that gave it plans as before, and keeps its result hash, which
# holds them at these values) and why it went
REMOVED_KEYS = {
    "terminal": ("hard", "the soft terminal |p(tf) - c|^2 <= Delta only ever served `solve`, never a sweep: "
                         "every plan ends on its target, and `solve` reports the miss distance when none does"),
    "soft_delta_m2": (1e-4, "the soft terminal constraint is gone (see ocp.terminal)"),
    "warm_mu_init": (1e-3, "IPOPT's warm-start option sets are fixed presets (clio_reach.jump.solver)"),
    "warm_bound_push": (1e-6, "IPOPT's warm-start option sets are fixed presets (clio_reach.jump.solver)"),
}
# [ocp] keys renamed, old name -> new name: the old one is read as the new (a config, or a stored
# dataset's, written before); both at once are bad input
RENAMED_KEYS = {
    "max_wall_time_s": "max_cpu_time_s",   # IPOPT's limit became CPU time, as fatrop's was
}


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
    idx_fr: np.ndarray      # (K, n_controls) indices of the winch forces, rope by rope
    idx_fub: int | None     # index of the push's b component (3-D push), else None
    idx_states: np.ndarray  # (n_nodes, 6) indices of the state at every node (starts + colloc + end)
    node_time: ca.Function  # (tf) -> times of the nodes [s]
    g_terminal: slice       # the rows p(tf) - c (the next row, |p(tf) - c|^2, is free, or at most
    #                         terminal_tol_m^2 where p(tf) - c is free: :func:`terminal_rows`)
    settings: OCPSettings
    params: RobotParams
    n_surfaces: int
    force_scale_fr: np.ndarray  # (K,) Fr_max,k [N]
    force_scale_fu: float
    interval_of_node: np.ndarray = field(default=None)
    idx_patch: np.ndarray | None = None  # (3,) indices of the patch offsets sig, else None
    far_rows: np.ndarray = field(default=None)  # (n_g,) bool: the rows the far variant has too
    boundary_nodes: np.ndarray = field(default=None)  # (n_controls + 1,) rows of idx_states at the control intervals' ends
    gap_rows: np.ndarray = field(default=None)  # (n_controls,) the first of the 6 rows closing each control interval
    cost_terms: list = field(default=None)  # SX terms whose sum is the cost, each of one interval or
    #                                         of the landing (:mod:`clio_reach.jump.stages`)
    parameters: ParameterLayout | None = None  # the layout of the parameter vector P

    def mirror_negated(self) -> np.ndarray:
        """The indices of the decision vector that change sign when the jump is mirrored about
        Y = 0 (Y -> -Y, for a robot and scene unchanged by it): every node's Y and V_Y, the push's
        t component Fut (the lift-off frame's t = normalize(e_Z x n) and the rope frame's e_phi
        both turn into minus their mirror images, n and b into their mirror images) and the
        patch's first offset sig_1 (along e1, built as t is).  tf, Fun, Fub and the winch forces
        keep their values: the mirrored plan, w with these entries negated, is the mirrored
        jump's (tests/test_graph_mirror.py)."""
        idx = [self.idx_states[:, 1], self.idx_states[:, 4], [self.idx_fut]]
        if self.idx_patch is not None:
            idx.append([self.idx_patch[0]])
        return np.sort(np.concatenate([np.asarray(i, int).ravel() for i in idx]))

    def control_times_s(self, tf_s: float) -> np.ndarray:
        """The boundaries [s] of the control intervals at tf_s [s] (:func:`control_times_s`)."""
        return control_times_s(self.settings.impulse_model, self.settings.n_intervals, self.params.tth_s, tf_s)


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


# --- the parameter vector ------------------------------------------------------------------------


@dataclass(frozen=True)
class ParameterLayout:
    """Where each parameter of one solve lies in the NLP's parameter vector P: the lift-off
    point p0 [m] (3), the target pf [m] (3), mu [-] (1), the surface frame at p0, normal and
    tangent [-] (3 + 3), the per-surface clearance thresholds [m] (n_surfaces), the mode's
    weights a_cost, b_miss [-] (1 + 1), and for a landing patch its tangents e1, e2 [-] and the
    foot point q_f [m] of pf (3 + 3 + 3)."""

    n_surfaces: int
    patch: bool

    @property
    def names(self) -> tuple:
        return (("p0", 3), ("pf", 3), ("mu", 1), ("normal", 3), ("tangent", 3), ("thresholds", self.n_surfaces),
                ("a_cost", 1), ("b_miss", 1)) + ((("e1", 3), ("e2", 3), ("q_f", 3)) if self.patch else ())

    @property
    def slices(self) -> dict:
        out, start = {}, 0
        for name, n in self.names:
            out[name] = slice(start, start + n)
            start += n
        return out

    @property
    def size(self) -> int:
        return sum(n for _, n in self.names)

    def split(self, P) -> dict:
        """The named parts of the vector P (a scalar part as an element)."""
        return {name: (P[s.start] if s.stop - s.start == 1 and name in ("mu", "a_cost", "b_miss") else P[s])
                for name, s in self.slices.items()}


# --- the NLP's vectors as they are appended to ----------------------------------------------------


class NLPBuffer:
    """The decision vector w and the rows g of an NLP with their bounds, appended in order."""

    def __init__(self):
        self.w, self.lbw, self.ubw = [], [], []
        self.g, self.lbg, self.ubg = [], [], []
        self.n_w, self.n_g = 0, 0
        self.not_far = []  # the rows of g that the far variant (landing=False) lacks

    def var(self, name: str, n: int, lb, ub):
        """A new decision variable of n entries with bounds (scalars or lists): (SX, indices)."""
        return self.add_var(ca.SX.sym(name, n), lb, ub)

    def add_var(self, v, lb, ub):
        n = int(v.numel())
        self.w.append(v)
        self.lbw.extend([lb] * n if np.isscalar(lb) else lb)
        self.ubw.extend([ub] * n if np.isscalar(ub) else ub)
        idx = np.arange(self.n_w, self.n_w + n)
        self.n_w += n
        return v, idx

    def row(self, expr, lb, ub, far: bool = True):
        """Rows ``expr`` with bounds (scalars for every entry, or lists); ``far``: the far
        variant has them too."""
        n = int(expr.numel()) if hasattr(expr, "numel") else 1
        self.g.append(expr)
        self.lbg.extend([lb] * n if np.isscalar(lb) else lb)
        self.ubg.extend([ub] * n if np.isscalar(ub) else ub)
        if not far:
            self.not_far.extend(range(self.n_g, self.n_g + n))
        self.n_g += n


# --- decision variables --------------------------------------------------------------------------


@dataclass
class Controls:
    """The controls among the decision variables: tf [s], the push components scaled by Fu_max
    (push_h: (Fun, Fut) or (Fun, Fut, Fub)), the winch forces scaled by Fr_max,k (fr_h: one
    N-vector per rope), and their indices in w."""

    tf: ca.SX
    push_h: list
    fr_h: list
    i_tf: np.ndarray
    i_fun: np.ndarray
    i_fut: np.ndarray
    i_fub: np.ndarray | None
    i_fr: list
    comps: list         # the push components [N] in the push frame
    fr_scale: np.ndarray  # (K,) Fr_max,k [N]

    def fr_of(self, k: int) -> list:
        """The winch forces [N] of control interval k, rope by rope."""
        return [float(self.fr_scale[j]) * self.fr_h[j][k] for j in range(len(self.fr_h))]


def control_variables(nb: NLPBuffer, params: RobotParams, problem, n_intervals: int) -> Controls:
    """tf in [tf_min_s, tf_max_s], the push components (Fun in [0, 1], Fut, Fub in [-1, 1]) and
    every rope's winch forces u in [-1, -Fr_min/Fr_max] on the ``n_intervals`` control intervals
    (:func:`n_controls`), in this order."""
    tf, i_tf = nb.var("tf", 1, problem.tf_min_s, problem.tf_max_s)
    fun_h, i_fun = nb.var("fun", 1, 0.0, 1.0)
    fut_h, i_fut = nb.var("fut", 1, -1.0, 1.0)
    push_h, i_fub = [fun_h, fut_h], None
    if params.n_push == 3:
        fub_h, i_fub = nb.var("fub", 1, -1.0, 1.0)
        push_h.append(fub_h)
    fr_h, i_fr = [], []
    for k, a in enumerate(params.ropes):
        v, idx = nb.var("fr" if k == 0 else f"fr{k}", n_intervals, -1.0, 0.0 - a.fr_min_N / a.fr_max_N)
        fr_h.append(v)
        i_fr.append(idx)
    sfu = params.fu_max_N
    return Controls(tf, push_h, fr_h, i_tf, i_fun, i_fut, i_fub, i_fr, [sfu * c for c in push_h],
                    np.array([a.fr_max_N for a in params.ropes], float))


PUSH_STAGE_PULSES = ("gaussian", "box")   # pulses on [0, Tth]: the push is a control interval of its own


def n_controls(pulse: str, n_intervals: int) -> int:
    """The number of control intervals (winch-force values per rope): N, and one more, the
    push [0, Tth], for a pulse of :data:`PUSH_STAGE_PULSES`."""
    return n_intervals + 1 if pulse in PUSH_STAGE_PULSES else n_intervals


def control_times_s(pulse: str, n_intervals: int, tth_s: float, tf_s: float) -> np.ndarray:
    """The boundaries [s] of the control intervals (fr_N[:, k] acts on [t_k, t_k+1]), the
    numbers of :func:`interval_grid`'s grid: for a pulse of :data:`PUSH_STAGE_PULSES` 0, Tth
    and N equal intervals of [Tth, tf]; else N equal intervals of [0, tf].  The last is tf."""
    if pulse in PUSH_STAGE_PULSES:
        return np.concatenate([[0.0], np.linspace(tth_s, tf_s, n_intervals + 1)])
    return equal_controls_s(tf_s, n_intervals)


def interval_grid(pulse: str, method, tth_s: float, tf, fr_of):
    """The intervals of the transcription: [(length [s], Fr [N] (exprs), push profile or None,
    tag)], and the control interval (the index of its winch forces) of each.  A profile is
    (start of the interval, its length), both in s (gaussian, box) or shares of tf
    (gaussian_fraction).  A pulse with a duration adds ``thrust_intervals`` intervals: for
    gaussian and box they are control interval 0, the push [0, Tth] (its own winch forces),
    and the N control intervals 1..N share [Tth, tf] (:func:`control_times_s`); for
    gaussian_fraction they split [0, 0.05 tf] within the N equal control intervals of [0, tf]
    (the authors' grid)."""
    N, M = method.n_intervals, method.thrust_intervals
    intervals, control_of = [], []
    if pulse in PUSH_STAGE_PULSES:
        h_th = tth_s / M
        for k in range(M):
            intervals.append((h_th, fr_of(0), (k * h_th, h_th), ("thrust", k)))
            control_of.append(0)
        for k in range(1, N + 1):
            intervals.append(((tf - tth_s) / N, fr_of(k), None, ("flight", k)))
            control_of.append(k)
    elif pulse == "gaussian_fraction":
        # breakpoints in normalised time: the control grid and M pieces of [0, 0.05]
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
    return intervals, control_of


# --- dynamics ------------------------------------------------------------------------------------


class Dynamics:
    """The flight dynamics, the winch power and a whole RK4 flight step as Functions of (x, Fr,
    h), built once and inlined into the NLP at every node: a call of an SX Function on SX
    arguments replays its operations, so the NLP is the one written out node by node,
    operation for operation, at a fraction of the Python calls (a build takes 2.3-3.5x less
    CPU: configs/paper.toml 0.18-0.21 s against 0.47-0.59 s, two-ropes.toml 0.25-0.32 s
    against 0.84-0.92 s, on a slow day; every planner, worker and `clio-reach solve` builds one
    or two, the full NLP and its far variant); and the dynamics during the push, a Function of
    (x, Fr, the push components, the surface frame's normal and tangent, the pulse's profile
    s(t) at that time, :func:`clio_reach.physics.leg.pulse_shape`)."""

    def __init__(self, params: RobotParams, pulse: str, comps: list, normal, tangent, energy: bool = False):
        self.pulse, self.tth_s = pulse, params.tth_s
        self.energy = energy  # the quadrature integrand also carries the winch power's smoothed |P_k| [W]
        ropes = params.ropes
        x_sym, fr_sym = ca.SX.sym("x", 6), ca.SX.sym("fr", len(ropes))
        fr_list = [fr_sym[j] for j in range(len(ropes))]
        self._ropes = ropes
        self._flight = ca.Function("flight_rhs", [x_sym, fr_sym],
                                   [ca.vertcat(*cartesian_rhs(x_sym, fr_list, params, sqrt=ca.sqrt))])
        self._power_sq = ca.Function("winch_power_sq", [x_sym, fr_sym], [self._power_sq_expr(x_sym, fr_list)])
        comps_sym, nrm_sym, tan_sym = ca.SX.sym("comps", len(comps)), ca.SX.sym("n", 3), ca.SX.sym("t", 3)
        factor_sym = ca.SX.sym("factor")
        push_sym = ca.vertcat(*push_world([comps_sym[i] for i in range(len(comps))], x_sym[0:3],
                                          params.push_frame, nrm_sym, tan_sym, ropes[0].position_m,
                                          sqrt=ca.sqrt)) * factor_sym
        self._thrust = ca.Function("thrust_rhs", [x_sym, fr_sym, comps_sym, nrm_sym, tan_sym, factor_sym],
                                   [ca.vertcat(*cartesian_rhs(x_sym, fr_list, params, push_sym, sqrt=ca.sqrt))])
        self._comps, self._normal, self._tangent = ca.vertcat(*comps), normal, tangent
        hs_sym = ca.SX.sym("hs")
        self.rk4_flight = ca.Function("rk4_flight", [x_sym, fr_sym, hs_sym],
                                      list(self.rk4_step(x_sym, fr_list, None, 0.0, hs_sym, 1)))

    def _power_sq_expr(self, x, fr):
        """(sum_k Fr_k l_dot_k)^2 [W^2]: the square of the total winch power; with ``energy`` the
        column of it and sum_k (sqrt(P_k^2 + eps^2) - eps) [W], P_k = Fr_k l_dot_k (the energy
        objective's integrand, :data:`POWER_SMOOTHING_W`)."""
        pos, vel = x[0:3], x[3:6]
        power, absolute = None, 0.0
        for a, f in zip(self._ropes, fr):
            r = ca.vertcat(*rope_vector(pos, a.position_m))
            term = f * ca.dot(r, vel) / ca.norm_2(r)
            power = term if power is None else power + term
            absolute = absolute + ca.sqrt(term ** 2 + POWER_SMOOTHING_W ** 2) - POWER_SMOOTHING_W
        return ca.vertcat(power ** 2, absolute) if self.energy else power ** 2

    def winch_power_sq(self, x, fr):
        """:meth:`_power_sq_expr` at the state x and winch forces fr."""
        return self._power_sq(x, ca.vertcat(*fr))

    def profile(self, push, t_loc) -> float:
        """The pulse's s(t) [-] at local time t_loc (share of the thrust interval ``push``), from
        :func:`clio_reach.physics.leg.pulse_shape` (gaussian_fraction in normalised time)."""
        t = push[0] + t_loc * push[1]
        return float(pulse_shape(self.pulse, t, self.tth_s, 1.0, exp=math.exp))

    def rhs(self, xx, fr, push, t_loc):
        """The state's time derivative at local time t_loc of an interval (``push``: its thrust
        profile, None in flight)."""
        if push is None:
            return self._flight(xx, ca.vertcat(*fr))
        return self._thrust(xx, ca.vertcat(*fr), self._comps, self._normal, self._tangent,
                            self.profile(push, t_loc))

    def rk4_step(self, x, fr, push, t0, hs, M):
        """One RK4 step of length hs [s] from the state x at the share t0 of its interval (of M
        steps): the next state and the step's share of the effort integral [W^2 s] (a
        quadrature state of the same RK4)."""
        k1 = self.rhs(x, fr, push, t0)
        x2 = x + hs / 2 * k1
        k2 = self.rhs(x2, fr, push, t0 + 0.5 / M)
        x3 = x + hs / 2 * k2
        k3 = self.rhs(x3, fr, push, t0 + 0.5 / M)
        x4 = x + hs * k3
        k4 = self.rhs(x4, fr, push, t0 + 1.0 / M)
        p = self.winch_power_sq
        term = hs / 6 * (p(x, fr) + 2 * p(x2, fr) + 2 * p(x3, fr) + p(x4, fr))
        return x + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4), term


# --- path rows -----------------------------------------------------------------------------------


class PathRows:
    """The path constraints at a point: clearance from every surface (relaxed near the landing
    point c, with relax_i = max(0, thr_i - d_i(c)) + slack and the landing weight w(|p - c|)),
    below the anchors (Z <= min_k a_k,Z - margin), every rope no shorter than l_min.  The rows
    of a point are a Function of (pos, c, thr, relax), one per ``curved``, built once and
    inlined at every point (as the flight step: the same operations, row for row)."""

    def __init__(self, scene: Scene, params: RobotParams, problem, land, thr, landing: bool,
                 landing_radius_m: float):
        self.surfaces = scene.surfaces
        self.ropes = params.ropes
        self.problem, self.landing, self.landing_radius_m = problem, landing, landing_radius_m
        self.z_top = min(float(a.position_m[2]) for a in self.ropes)  # the path stays below every anchor
        n_surf = len(self.surfaces)
        relax = [ca.fmax(thr[i] - s.signed_distance(land, sqrt=ca.sqrt), 0.0) + LANDING_SLACK_M
                 for i, s in enumerate(self.surfaces)]
        self._args = (land, thr, ca.vertcat(*relax) if n_surf else ca.SX(0, 1))
        self._sym = (ca.SX.sym("pos", 3), ca.SX.sym("c", 3), ca.SX.sym("thr", n_surf), ca.SX.sym("relax", n_surf))
        self._fns = {}

    def rows(self, pos, land, thr, relax, curved: bool) -> list:
        """(expression, lower bound, upper bound, in the far variant: "always" where the point
        is in it, "far_curved" where also the point's ``far_curved`` must hold) per row."""
        rows = []
        landing = self.landing
        near = landing_weight(ca.sumsqr(pos - land), self.landing_radius_m, fmax=ca.fmax) if landing else None
        for i, s in enumerate(self.surfaces):
            if curved or s.between_nodes:
                d = s.signed_distance(pos, sqrt=ca.sqrt) - thr[i]
                rows.append((d + relax[i] * near if landing else d, 0.0, ca.inf,
                             "always" if s.between_nodes else "far_curved"))
        rows.append((pos[2], -ca.inf, self.z_top - self.problem.anchor_margin_m, "always"))
        if curved:
            for a in self.ropes:  # every rope no shorter than l_min (the model is singular at l = 0)
                rows.append((ca.sumsqr(ca.vertcat(*rope_vector(pos, a.position_m))), self.problem.l_min_m**2,
                             ca.inf, "far_curved"))
        return rows

    def function(self, curved: bool):
        """(Function (pos, c, thr, relax) -> rows, [(lb, ub, far)] per row)."""
        if curved not in self._fns:
            pos, land, thr, relax = self._sym
            n = len(self.surfaces)
            rows = self.rows(pos, land, [thr[i] for i in range(n)], [relax[i] for i in range(n)], curved)
            fn = ca.Function(f"path_rows_{int(curved)}", list(self._sym), [ca.vertcat(*[r[0] for r in rows])])
            self._fns[curved] = (fn, [r[1:] for r in rows])
        return self._fns[curved]

    def add(self, nb: NLPBuffer, x, curved=True, far_curved=True):
        """The rows at the state x (``curved=False``: only the surfaces marked
        ``between_nodes`` and the anchors' height); ``far_curved``: the ``curved`` of this
        point in the far variant (None: the point is not in it)."""
        fn, bounds = self.function(bool(curved))
        values = fn(x[0:3], *self._args)
        for j, (lb, ub, far) in enumerate(bounds):
            nb.row(values[j], lb, ub, far=not (far_curved is None or (far == "far_curved" and not far_curved)))


# --- the intervals -------------------------------------------------------------------------------


@dataclass
class Nodes:
    """The states along the path: their indices in w, (interval, local time) and interval of
    each node, the nodes at the control intervals' ends and the gap rows closing them."""

    state_idx: list = field(default_factory=list)
    tau: list = field(default_factory=list)
    interval: list = field(default_factory=list)
    boundary: list = field(default_factory=lambda: [0])
    gap_rows: list = field(default_factory=list)
    ends: list = field(default_factory=list)  # the state at every interval's end

    def add(self, idx, ii: int, tau: float):
        self.state_idx.append(idx)
        self.tau.append((ii, tau))
        self.interval.append(ii)


def collocation_interval(nb, nodes, dyn, path, colloc, ii, Xk, h, fr, push, landing_approach):
    """The collocation rows of one interval from its start state Xk: (end state, effort terms)."""
    tau, C, D, B = colloc
    d = len(tau) - 1
    Xc, terms = [], []
    for j in range(d):
        xc, i_xc = nb.var(f"Xc_{ii}_{j}", 6, [-np.inf] * 6, [np.inf] * 6)
        Xc.append(xc)
        nodes.add(i_xc, ii, tau[j + 1])
    x_end = D[0] * Xk
    for j in range(1, d + 1):
        xp = C[0, j] * Xk
        for r in range(d):
            xp = xp + C[r + 1, j] * Xc[r]
        nb.row(h * dyn.rhs(Xc[j - 1], fr, push, tau[j]) - xp, 0.0, 0.0)
        terms.append(B[j] * h * dyn.winch_power_sq(Xc[j - 1], fr))
        x_end = x_end + D[j] * Xc[j - 1]
        path.add(nb, Xc[j - 1])
    if landing_approach:  # the landing approach: as in shooting, below
        for frac in np.arange(1, LANDING_POINTS + 1) / (LANDING_POINTS + 1):
            lag = _lagrange(tau, frac)
            path.add(nb, sum((lag[r] * (Xk if r == 0 else Xc[r - 1]) for r in range(d + 1)), ca.DM.zeros(6)),
                     far_curved=None)
    return x_end, terms


def shooting_interval(nb, dyn, path, substeps, Xk, h, fr, push, landing_approach):
    """RK4 on [0, h] in ``substeps`` steps from Xk, the effort integral a quadrature state of
    the same RK4: (end state, effort terms).  The anchor height and the surfaces marked
    between_nodes (planes: linear; height maps: rough, plans cut through bulges between nodes)
    hold at each step's middle too, estimated by the cubic Hermite interpolant: without it,
    wind-in plans rose up to 12 mm above the anchor between nodes on the replay.  The pillar
    stays at the nodes (measured: at the middles too, it costs 30 % more time per solve); the
    replay checks every constraint along the whole path.  In the last interval (the landing
    approach, where the path meets the target's surface) every surface is constrained at
    LANDING_POINTS points of each step: its nodes lie 0.8-2.5 m apart, and on Exp. 1-3 the
    replay passed up to 12 cm inside the pillar's clearance between them (with 3 points: still
    2 cm); the far variant has the middle alone, as in the other intervals."""
    M = substeps
    hs = h / M
    x, terms = Xk, []
    n_pts = LANDING_POINTS if landing_approach else 1
    for sub in range(M):
        if push is None and isinstance(hs, ca.SX):  # a flight step: the Function of it
            x_next, term = dyn.rk4_flight(x, ca.vertcat(*fr), hs)
        else:
            x_next, term = dyn.rk4_step(x, fr, push, sub / M, hs, M)
        terms.append(term)
        for frac in np.arange(1, n_pts + 1) / (n_pts + 1):
            path.add(nb, _hermite_point(x, x_next, hs, frac), curved=landing_approach,
                     far_curved=False if frac == 0.5 else None)
        x = x_next
        if sub < M - 1:
            path.add(nb, x)
    return x, terms


def transcribe_intervals(nb, nodes, dyn, path, method, intervals, control_of, X0, landing: bool):
    """The dynamics of every interval and the path rows along it, each interval closed by its
    end state X_{i+1} (gap rows x_end - X_{i+1}): (the last state, the effort integral [W^2 s]
    and its parts interval by interval)."""
    colloc = _collocation(method.degree)
    effort, effort_parts, Xk = 0.0, [], X0
    for ii, (h, fr, push, tag) in enumerate(intervals):
        last = landing and ii == len(intervals) - 1
        if method.transcription == "collocation":
            x_end, terms = collocation_interval(nb, nodes, dyn, path, colloc, ii, Xk, h, fr, push, last)
        else:
            x_end, terms = shooting_interval(nb, dyn, path, method.substeps, Xk, h, fr, push, last)
        part = 0.0
        for term in terms:
            effort = effort + term
            part = part + term
        effort_parts.append(part)
        Xk, i_xk = nb.var(f"X_{ii + 1}", 6, [-np.inf] * 6, [np.inf] * 6)
        if ii == len(intervals) - 1 or control_of[ii + 1] != control_of[ii]:  # a control interval ends
            nodes.boundary.append(len(nodes.state_idx))
            nodes.gap_rows.append(nb.n_g)
        nodes.add(i_xk, ii, 1.0)
        nb.row(x_end - Xk, 0.0, 0.0)
        path.add(nb, Xk)
        nodes.ends.append(Xk)
    return Xk, effort, effort_parts


def node_time_function(intervals, nodes: Nodes, tf) -> ca.Function:
    """(tf [s]) -> the times [s] of the nodes."""
    tf_s = ca.SX.sym("tf_s")
    starts, lengths = [], []
    t_acc = 0.0
    for (h, _, push, tag) in intervals:
        hh = ca.substitute(ca.SX(h), tf, tf_s) if isinstance(h, ca.SX) else ca.SX(h)
        starts.append(t_acc)
        lengths.append(hh)
        t_acc = t_acc + hh
    return ca.Function("node_time", [tf_s], [ca.vertcat(*[starts[ii] + tv * lengths[ii] for ii, tv in nodes.tau])])


# --- the rows of the push, mid-flight and landing ------------------------------------------------


def mid_jump_row(nb, scene: Scene, problem, nodes: Nodes, node_time: ca.Function):
    """The clearance from the first surface at the node at t = tf/2: node times are affine in
    tf (the thrust intervals have a fixed length), so the interval end whose time at tf = 1 s
    is nearest 0.5 s is the one for every tf."""
    if problem.mid_jump_clearance_m <= 0.0:
        return
    at_1s = np.asarray(node_time(1.0)).ravel()[[j for j, (_, tv) in enumerate(nodes.tau) if tv == 1.0]]
    k_mid = int(np.argmin(np.abs(at_1s - 0.5)))
    nb.row(scene.surfaces[0].signed_distance(nodes.ends[k_mid][0:3], sqrt=ca.sqrt),
           problem.mid_jump_clearance_m, ca.inf)


def push_rows(nb, params: RobotParams, pulse: str, ctrl: Controls, mu):
    """The friction cone and the push bound (scaled by Fu_max: the 2-D push's |Fut| <= mu Fun as two linear rows, the 3-D
    push's |(Fut, Fub)| <= mu Fun as one quadratic row; Fun >= 0 is a bound); with a cap,
    |F| T <= I_max (T grows with tf for gaussian_fraction)."""
    tf = ctrl.tf
    if len(ctrl.push_h) == 2:
        fun_h, fut_h = ctrl.push_h
        nb.row(ca.vertcat(fut_h - mu * fun_h, -fut_h - mu * fun_h, fun_h**2 + fut_h**2), -ca.inf, [0.0, 0.0, 1.0])
    else:
        fun_h, fut_h, fub_h = ctrl.push_h
        nb.row(ca.vertcat(fut_h**2 + fub_h**2 - mu**2 * fun_h**2, fun_h**2 + fut_h**2 + fub_h**2), -ca.inf, [0.0, 1.0])
    if params.impulse_max_Ns > 0.0:
        scale = params.fu_max_N * impulse_time_s(pulse, params.tth_s, tf) / params.impulse_max_Ns
        nb.row(scale**2 * ca.sumsqr(ca.vertcat(*ctrl.push_h)), -ca.inf, 1.0)


def landing_point(params: RobotParams, patch, P: dict):
    """The landing point c: pf itself, or for a patch the centre of mass above the foot point
    q = q_f + sig_1 e1 + sig_2 e2 + sig_3 e_X: (c, the foot point q or None, sig or None)."""
    if patch is None:
        return P["pf"], None, None
    sig = ca.SX.sym("patch", 3)
    foot = patch.foot_landing(P["q_f"], P["e1"], P["e2"], sig)  # the foot lands in the patch ...
    return com_point(params, foot, Symbolic()), foot, sig  # ... and the centre of mass above it


def terminal_rows(nb, scene: Scene, patch, X_end, land, foot, sig, tol_m: float = 0.0):
    """p(tf) - c (3), |p(tf) - c|^2 (1, free: the row of a soft terminal mode, gone; kept so
    that every NLP, and the cache key of its compiled library, stays as it was); with a
    tolerance ``tol_m`` [m] > 0 (``terminal_tol_m``) p(tf) - c is free and |p(tf) - c|^2 <=
    tol_m^2 instead (the same rows, other bounds); a patch: then the foot's distance
    d(q - standoff e_X) to its surface (1) and the offsets sig, last in the decision vector
    (|sig_1|, |sig_2| <= s/2; side 0: sig fixed, the row free).  Returns (p(tf) - c, the first
    terminal row, the indices of sig or None)."""
    first = nb.n_g
    miss_vec = X_end[0:3] - land
    nb.row(miss_vec, 0.0 if tol_m <= 0.0 else -ca.inf, 0.0 if tol_m <= 0.0 else ca.inf)
    nb.row(ca.sumsqr(miss_vec), -ca.inf, ca.inf if tol_m <= 0.0 else tol_m**2)
    i_sig = None
    if patch is not None:
        surf = scene.surfaces[patch.surface_index(scene)]
        row = surf.signed_distance(foot - ca.vertcat(patch.standoff_m, 0.0, 0.0), sqrt=ca.sqrt)
        h, t_f = patch.half_m, patch.foot_tol_m
        if h > 0.0:
            nb.row(row, -t_f, t_f)
            _, i_sig = nb.add_var(sig, [-h, -h, -ca.inf], [h, h, ca.inf])
        else:  # side 0: the point pf (sig fixed, the row free)
            nb.row(row, -ca.inf, ca.inf)
            _, i_sig = nb.add_var(sig, 0.0, 0.0)
    return miss_vec, first, i_sig


# --- the cost ------------------------------------------------------------------------------------


def cost(weights: Weights, params: RobotParams, X_end, tf, effort, effort_parts, miss_vec, a_cost, b_miss,
         fr_ends=None):
    """The objective a_cost J + b_miss sqrt(|p(tf) - c|^2 + eps^2) (mode "miss": a smoothed
    distance, an exact penalty, reachable targets get a miss of ~0, plus a small share of the
    jump cost, which keeps the KKT matrix regular once miss ~ 0), and the same as a sum of
    terms of one interval each (for the stage-wise layout).  ``fr_ends``: the winch forces [N]
    of the first and of the last control interval (lists over the ropes), for the term
    w_dFr sum_k (Fr_k,N-1 - Fr_k,0) (only with w_dFr > 0: the other NLPs stay as they were).
    With ``weights.objective`` "energy" or "time" J is the winch energy / ENERGY_SCALE_J (the
    second component of ``effort``: :meth:`Dynamics._power_sq_expr`) or tf / TIME_SCALE_S, plus
    OBJECTIVE_COST_SHARE times the jump cost (:class:`Weights`)."""
    m = params.mass_kg
    objective = weights.objective
    energy_parts = [e[1] for e in effort_parts] if objective == "energy" else []
    if objective == "energy":
        effort, effort_parts = effort[0], [e[0] for e in effort_parts]
    if weights.kinetic == "authors":
        r_f = ca.vertcat(*rope_vector(X_end[0:3], params.ropes[0].position_m))
        l_f = ca.norm_2(r_f)
        ld_f = ca.dot(r_f, X_end[3:6]) / l_f
        kf = 0.5 * m * (ld_f**2 + (ca.sumsqr(X_end[3:6]) - ld_f**2) / l_f)
    else:
        kf = 0.5 * m * ca.sumsqr(X_end[3:6])
    if weights.effort_time == "normalised":
        effort = effort / tf
    miss = b_miss * ca.sqrt(ca.sumsqr(miss_vec) + MISS_SMOOTHING_M**2)
    a_J = a_cost if objective == "cost" else a_cost * OBJECTIVE_COST_SHARE  # the jump cost's weight
    J = a_J * (weights.w_t * tf + weights.w_E * kf + weights.w_Fr * effort) + miss
    terms = [a_J * weights.w_t * tf, a_J * weights.w_E * kf, miss]
    terms += [a_J * weights.w_Fr * (e / tf if weights.effort_time == "normalised" else e) for e in effort_parts]
    if weights.w_dFr > 0.0:  # sum(diff(Fr)) per rope, telescoped: one term of the first interval, one of the last
        first, last = (a_J * weights.w_dFr * sgn * sum(f) for sgn, f in zip((-1.0, 1.0), fr_ends))
        J = J + first + last
        terms += [first, last]
    if objective == "time":
        J = J + a_cost * tf / TIME_SCALE_S
        terms.append(a_cost * tf / TIME_SCALE_S)
    elif objective == "energy":
        for e in energy_parts:  # one term per interval, as the effort's
            J = J + a_cost * e / ENERGY_SCALE_J
            terms.append(a_cost * e / ENERGY_SCALE_J)
    return J, terms


# --- the whole NLP -------------------------------------------------------------------------------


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
    pulse, N = settings.impulse_model, settings.n_intervals
    if pulse in PUSH_STAGE_PULSES and not settings.tf_min_s > params.tth_s:
        raise ValueError(f"tf_min_s must exceed tth_s = {params.tth_s} s for the {pulse} pulse (the push [0, Tth])")
    layout = ParameterLayout(len(scene.surfaces), patch is not None)
    P = ca.SX.sym("P", layout.size)
    par = layout.split(P)
    land, foot, sig = landing_point(params, patch, par)

    nb = NLPBuffer()
    ctrl = control_variables(nb, params, settings, n_controls(pulse, N))
    intervals, control_of = interval_grid(pulse, settings, params.tth_s, ctrl.tf, ctrl.fr_of)
    X0, i_x0 = nb.var("X0", 6, [-np.inf] * 6, [np.inf] * 6)  # states are unbounded (bounds would only add barrier terms)
    comps = ctrl.comps
    if pulse == "dirac":  # v(0+) = F Tth / m
        v0 = ca.vertcat(*push_world(comps, par["p0"], params.push_frame, par["normal"], par["tangent"],
                                    params.ropes[0].position_m, sqrt=ca.sqrt)) * params.tth_s / params.mass_kg
    else:
        v0 = ca.DM.zeros(3)
    nb.row(X0 - ca.vertcat(par["p0"], v0), 0.0, 0.0)
    nodes = Nodes()
    nodes.add(i_x0, 0, 0.0)

    dyn = Dynamics(params, pulse, comps, par["normal"], par["tangent"], energy=weights.objective == "energy")
    path = PathRows(scene, params, settings, land, par["thresholds"], landing, landing_radius_m)
    X_end, effort, effort_parts = transcribe_intervals(nb, nodes, dyn, path, settings, intervals, control_of,
                                                       X0, landing)
    node_time = node_time_function(intervals, nodes, ctrl.tf)
    mid_jump_row(nb, scene, settings, nodes, node_time)
    push_rows(nb, params, pulse, ctrl, par["mu"])
    miss_vec, first_terminal, i_sig = terminal_rows(nb, scene, patch, X_end, land, foot, sig,
                                                    settings.terminal_tol_m)
    J, cost_terms = cost(weights, params, X_end, ctrl.tf, effort, effort_parts, miss_vec,
                         par["a_cost"], par["b_miss"], (ctrl.fr_of(0), ctrl.fr_of(n_controls(pulse, N) - 1)))

    wv, gv = ca.vertcat(*nb.w), ca.vertcat(*nb.g)
    far_rows = np.ones(int(gv.numel()), bool)
    far_rows[nb.not_far] = False
    return Transcription(
        nlp={"x": wv, "p": P, "f": J, "g": gv},
        n_w=int(wv.numel()), n_g=int(gv.numel()), n_p=int(P.numel()),
        lbw=np.array(nb.lbw, float), ubw=np.array(nb.ubw, float),
        lbg_base=np.array(nb.lbg, float), ubg_base=np.array(nb.ubg, float),
        idx_tf=int(ctrl.i_tf[0]), idx_fun=int(ctrl.i_fun[0]), idx_fut=int(ctrl.i_fut[0]), idx_fr=np.array(ctrl.i_fr),
        idx_fub=None if ctrl.i_fub is None else int(ctrl.i_fub[0]),
        idx_states=np.array(nodes.state_idx), node_time=node_time,
        g_terminal=slice(first_terminal, first_terminal + 3),
        settings=settings, params=params, n_surfaces=len(scene.surfaces),
        force_scale_fr=ctrl.fr_scale, force_scale_fu=params.fu_max_N,
        interval_of_node=np.array(nodes.interval), idx_patch=i_sig, far_rows=far_rows,
        boundary_nodes=np.array(nodes.boundary), gap_rows=np.array(nodes.gap_rows), cost_terms=cost_terms,
        parameters=layout,
    )
