"""The jump NLP written stage by stage, for a structure-exploiting solver (fatrop).

Notation (that of :mod:`clio_reach.jump.ocp`; S intervals, X_k the state [m, m/s] at the end of
interval k-1, i.e. at the interval boundary k = 0..S)::

    stage k = 0..S:  x_k = (X_k, c_k)        the boundary state and a copy c_k of the carried
                                             variables: tf [s], and a patch's offsets sig [m]
                                             (they enter the rows of every stage)  (7 or 10)
                     u_k = every other decision variable that the rows of interval k use: its
                           winch forces, on interval 0 the push (and a pulse's thrust-interval
                           states), in collocation the states at its collocation points
    rows, in order:  for k < S:  X_{k+1} - F_k(x_k, u_k)  (the transcription's gap rows
                                 x_end - X_{k+1}, negated),  c_{k+1} - c_k,
                                 then the rows of stage k (functions of x_k, u_k alone)
                     stage S:    its rows (the landing, the terminal rows)
    cost:            sum_k f_k(x_k, u_k)  (the transcription's ``cost_terms``, each of one stage)

Every row and every Hessian block then belongs to one stage, which fatrop needs (a block-
diagonal Hessian, gap rows with an identity on x_{k+1}).  The layout is derived from any
:class:`~clio_reach.jump.ocp.Transcription` (either variant, any robot, scene, patch or
pulse) by the rows' dependencies, not written a second time: the transcription names its gap
rows (``gap_rows``) and its stage boundaries (``boundary_nodes``: the ends of the control
intervals, so that the thrust intervals of a gaussian or box pulse, which share Fr_0, and their
inner states are all of stage 0); any other row belongs to the one boundary it touches, a
variable to the first stage whose rows use it, a row without a boundary to the stage of its
variables, and a variable that rows of several stages use is carried (tf, sig): replaced by the
copy of the row's stage.  :func:`stage_layout` raises
:class:`NotStageWise` when some row or cost term mixes stages.

At a solution both NLPs have the same primal optimum and multipliers: ``to_w`` / ``to_z``
map decision vectors, ``lam_g_to_w`` the constraint multipliers (the gap rows' change sign),
``lam_x_to_w`` the bound multipliers (a carried variable's is that of its copy in stage 0,
which alone has its bounds).
"""

from __future__ import annotations

import functools
import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np


class NotStageWise(ValueError):
    """The transcription's rows or cost couple two stages other than by a gap row."""


@dataclass
class StageLayout:
    """The stage-wise NLP of one transcription and the maps to and from its layout."""

    tr: object              # the transcription
    plan: dict              # the stage of every row, variable and cost term (STAGE_PLAN arrays)
    N: int                  # stages 0..N
    nx: list
    nu: list
    ng: list                # rows of each stage other than its gap rows
    z_src: np.ndarray       # (n_z,) the index in w of every entry of z (the tf copies: tf's)
    w_pos: np.ndarray       # (n_w,) the index in z of every entry of w (tf: tf_0)
    row_pos: np.ndarray     # (n_g,) the index in the stage g of every row of the transcription
    row_sign: np.ndarray    # (n_g,) +1, or -1 for the gap rows
    lbz: np.ndarray
    ubz: np.ndarray
    n_gz: int
    key: str | None = None  # the stage NLP's cache key (compiled.nlp_key of ``nlp``), when known
    _nlp: dict | None = None

    @property
    def nlp(self) -> dict:
        """x: z, p: the transcription's parameters, f, g (SX; built when first asked for: a
        compiled library of the stage NLP needs only the numbers above)."""
        if self._nlp is None:
            self._nlp = _assemble(self.tr, self.plan, expressions=True).nlp
        return self._nlp

    def to_z(self, w: np.ndarray) -> np.ndarray:
        return np.asarray(w, float)[self.z_src]

    def to_w(self, z: np.ndarray) -> np.ndarray:
        return np.asarray(z, float)[self.w_pos]

    def lam_x_to_w(self, lam_z: np.ndarray) -> np.ndarray:
        return np.asarray(lam_z, float)[self.w_pos]

    def lam_g_to_w(self, lam_gz: np.ndarray) -> np.ndarray:
        return self.row_sign * np.asarray(lam_gz, float)[self.row_pos]

    def bounds_g(self, lbg: np.ndarray, ubg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The stage rows' bounds from the transcription's (the tf gap rows: 0)."""
        lo, hi = np.zeros(self.n_gz), np.zeros(self.n_gz)
        neg = self.row_sign < 0
        lo[self.row_pos] = np.where(neg, -np.asarray(ubg, float), lbg)
        hi[self.row_pos] = np.where(neg, -np.asarray(lbg, float), ubg)
        return lo, hi


def _dependencies(exprs: ca.SX, w: ca.SX) -> list[np.ndarray]:
    """The columns of w that each entry of ``exprs`` depends on (structurally)."""
    sp = ca.jacobian_sparsity(exprs, w)
    rows, cols = (np.asarray(a) for a in sp.get_triplet())
    order = np.argsort(rows, kind="stable")
    rows, cols = rows[order], cols[order]
    splits = np.searchsorted(rows, np.arange(exprs.numel() + 1))
    return [cols[splits[i]:splits[i + 1]] for i in range(exprs.numel())]


def _assign_stages(deps, row_base, node_of, i_tf, n_w, n_g):
    """The stage of every row and free variable by propagation: a variable to the (first) stage
    of the rows that use it, a row to the stage of its variables (the friction cone, the states
    inside a control interval: the thrust intervals of a pulse); a variable that rows of several
    stages use (tf; a patch's offsets, which move the landing point of every stage's landing
    rule) is carried along as a state, copied in every stage.  Returns (row_stage, var_stage,
    free, carried)."""
    carried = [i_tf]
    while True:
        free = (node_of < 0) & ~np.isin(np.arange(n_w), carried)
        row_stage = row_base.copy()
        var_stage = np.full(n_w, -1)
        changed = True
        while changed:
            changed = False
            for r in np.argsort(np.where(row_stage >= 0, row_stage, n_g), kind="stable"):
                if row_stage[r] < 0:
                    break
                for c in deps[r]:
                    if free[c] and var_stage[c] < 0:
                        var_stage[c], changed = row_stage[r], True
            for r, cols in enumerate(deps):
                if row_stage[r] < 0:
                    st = [int(var_stage[c]) for c in cols if free[c] and var_stage[c] >= 0]
                    if st:
                        row_stage[r], changed = min(st), True
        row_stage[row_stage < 0] = 0                   # rows of carried variables and parameters alone
        var_stage[free & (var_stage < 0)] = 0          # used by no row: stage 0
        used = {}
        for r, cols in enumerate(deps):
            for c in cols:
                if free[c]:
                    used.setdefault(int(c), set()).add(int(row_stage[r]))
        shared = sorted(c for c, st in used.items() if len(st) > 1)
        if not shared:
            return row_stage, var_stage, free, carried
        carried += shared


def _check_gaps(tr, g, w, P, nodes) -> None:
    """Raises NotStageWise unless each stage's gap rows (x_end - X_{k+1}, in the order of
    X_{k+1}'s components) depend on X_{k+1} by -identity."""
    S, n_s = len(nodes) - 1, nodes.shape[1]
    if len(tr.gap_rows) != S:
        raise NotStageWise(f"{len(tr.gap_rows)} gap rows for {S} control intervals")
    gaps = [list(range(r0, r0 + n_s)) for r0 in tr.gap_rows]
    coeff = ca.jacobian(g[[r for gk in gaps for r in gk]], w[nodes[1:].ravel().tolist()])
    probe = ca.Function("gap_coefficients", [w, P], [coeff])(np.linspace(0.3, 0.7, tr.n_w), np.linspace(0.4, 0.6, tr.n_p))
    probe = np.array(ca.densify(probe)).reshape(S, n_s, S, n_s)
    if not all(np.array_equal(probe[k, :, k, :], -np.eye(n_s)) for k in range(S)):
        raise NotStageWise("a gap row's dependence on the next state is not -identity")


STAGE_PLAN = ("carried", "free", "var_stage", "row_stage", "gap", "cost_stage")   # :func:`stage_plan`'s arrays


def plan_file_key(tr, tr_key: str) -> str:
    """The key of the stored :func:`stage_plan` of the transcription ``tr`` whose NLP's cache key
    is ``tr_key``: that key, the indices the plan starts from, and the code that derives it (this
    module and :mod:`clio_reach.jump.ocp`, which orders the rows and splits the cost)."""
    h = hashlib.sha256(f"{tr_key}\0{tr.n_w}\0{tr.n_g}\0{len(tr.cost_terms)}\0{_code_digest()}\0".encode())
    for a in (tr.idx_states[tr.boundary_nodes], np.asarray(tr.gap_rows), np.asarray([tr.idx_tf])):
        h.update(np.ascontiguousarray(a, dtype=np.int64).tobytes())
    return h.hexdigest()[:24]


@functools.lru_cache(maxsize=1)
def _code_digest() -> str:
    """The SHA-256 of the code a stage plan comes from: this module and jump/ocp.py (read once)."""
    here = Path(__file__)
    return hashlib.sha256(here.read_bytes() + b"\0" + here.with_name("ocp.py").read_bytes()).hexdigest()


def save_plan(path: Path, plan: dict, stage_key: str) -> None:
    """Store a :func:`stage_plan` and its stage NLP's cache key in ``path`` (written aside, then
    renamed into place: a reader sees the whole file or none); a write that fails is skipped."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, stage_key=np.array(stage_key), **plan)
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)


def load_plan(path: Path, tr) -> tuple[dict, str] | None:
    """(plan, stage NLP key) stored by :func:`save_plan` for the transcription ``tr``, or None
    (no file, or one that does not read or does not fit ``tr``: sizes, types, stages out of
    range, tf not carried; then derived again)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            plan = {k: data[k] for k in STAGE_PLAN}
            key = str(data["stage_key"])
    except Exception:  # noqa: BLE001 - a missing or damaged file (zip, CRC, names): derived again
        return None
    sizes = {"free": tr.n_w, "var_stage": tr.n_w, "row_stage": tr.n_g, "gap": tr.n_g,
             "cost_stage": len(tr.cost_terms)}
    if any(plan[k].ndim != 1 or len(plan[k]) != n for k, n in sizes.items()):
        return None
    S = len(tr.boundary_nodes) - 1
    kinds = {"carried": "i", "free": "b", "var_stage": "i", "row_stage": "i", "gap": "b", "cost_stage": "i"}
    if any(plan[k].dtype.kind != kind for k, kind in kinds.items()):
        return None
    stages_ok = all(a.size == 0 or (a.min() >= 0 and a.max() <= S)   # (a variable not free has none)
                    for a in (plan["var_stage"][plan["free"]], plan["row_stage"], plan["cost_stage"]))
    carried = plan["carried"]
    if not stages_ok or tr.idx_tf not in carried or carried.min() < 0 or carried.max() >= tr.n_w:
        return None
    return plan, key


def stage_layout(tr, plan: dict | None = None) -> StageLayout:
    """The stage-wise NLP of the transcription ``tr`` (see the module docstring); ``plan``: its
    :func:`stage_plan` when known (stored from an earlier build of the same transcription), else
    derived here."""
    return _assemble(tr, stage_plan(tr) if plan is None else plan, expressions=False)


def stage_plan(tr) -> dict:
    """The stage of every row, variable and cost term of the transcription ``tr`` (the arrays
    STAGE_PLAN, from the rows' dependencies); raises NotStageWise."""
    w, g, P = tr.nlp["x"], tr.nlp["g"], tr.nlp["p"]
    n_w, n_g = tr.n_w, tr.n_g
    nodes = tr.idx_states[tr.boundary_nodes]        # (S+1, 6) w indices of X_k
    S = len(nodes) - 1
    node_of = np.full(n_w, -1)
    for k, idx in enumerate(nodes):
        node_of[idx] = k
    deps = _dependencies(g, w)
    costs = ca.vertcat(*[ca.SX(c) for c in tr.cost_terms])
    cdeps = _dependencies(costs, w)

    def boundaries(cols):
        return sorted(set(int(k) for k in node_of[cols] if k >= 0))

    # 1. the gap rows (given by the transcription), then the rows that touch one boundary
    row_base = np.full(n_g, -1)
    gap = np.zeros(n_g, bool)
    for k, r0 in enumerate(tr.gap_rows):
        row_base[r0:r0 + nodes.shape[1]], gap[r0:r0 + nodes.shape[1]] = k, True
    for r, cols in enumerate(deps):
        if gap[r]:
            continue
        b = boundaries(cols)
        if len(b) == 1:
            row_base[r] = b[0]
        elif len(b) > 1:
            raise NotStageWise(f"row {r} of the NLP couples the boundaries {b}")
    # 2. the other variables and rows
    row_stage, var_stage, free, carried = _assign_stages(deps, row_base, node_of, tr.idx_tf, n_w, n_g)
    is_carried = np.isin(np.arange(n_w), carried)
    # 3. every row within its stage (a gap row also reaches X_{k+1} by an identity)
    for r, cols in enumerate(deps):
        k = row_stage[r]
        for c in cols:
            ok = (is_carried[c] or (free[c] and var_stage[c] == k) or node_of[c] == k
                  or (gap[r] and node_of[c] == k + 1))
            if not ok:
                raise NotStageWise(f"row {r} of stage {k} uses the variable {c} of another stage")
    cost_stage = []
    for t, cols in enumerate(cdeps):
        b = boundaries(cols)
        st = set(b) | {int(var_stage[c]) for c in cols if free[c]}
        if len(st) > 1:
            raise NotStageWise(f"cost term {t} couples the stages {sorted(st)}")
        cost_stage.append(st.pop() if st else S)
    _check_gaps(tr, g, w, P, nodes)
    return {"carried": np.asarray(carried, int), "free": np.asarray(free, bool), "var_stage": np.asarray(var_stage, int),
            "row_stage": np.asarray(row_stage, int), "gap": gap, "cost_stage": np.asarray(cost_stage, int)}


def _assemble(tr, plan: dict, expressions: bool) -> StageLayout:
    """The stage NLP from the stage of every row, variable and cost term (``plan``); its
    expressions only with ``expressions`` (else the layout's numbers alone)."""
    w, g, P = tr.nlp["x"], tr.nlp["g"], tr.nlp["p"]
    n_w, n_g = tr.n_w, tr.n_g
    nodes = tr.idx_states[tr.boundary_nodes]
    S = len(nodes) - 1
    carried, free, var_stage, row_stage, gap, cost_stage = (plan[k] for k in STAGE_PLAN)
    gaps = [list(range(r0, r0 + nodes.shape[1])) for r0 in tr.gap_rows]   # negated below
    orig = [w[int(c)] for c in carried]
    copies = [[ca.SX.sym(f"c{c}_{k}") for c in carried] for k in range(S + 1)] if expressions else None
    z, z_src, w_pos = [], [], np.full(n_w, -1)   # z: the stage NLP's variables (expressions only)
    lbz, ubz = [], []
    rows, n_rows, row_pos, row_sign = [], 0, np.full(n_g, -1), np.ones(n_g)
    ng, nu, f = [], [], 0
    for k in range(S + 1):
        u_idx = np.flatnonzero(free & (var_stage == k))
        for c in nodes[k]:
            w_pos[c] = len(z_src)
            z_src.append(c), lbz.append(tr.lbw[c]), ubz.append(tr.ubw[c])
        for c in carried:   # bounded in stage 0, equal to it after
            if k == 0:
                w_pos[c] = len(z_src)
            z_src.append(c)
            lbz.append(tr.lbw[c] if k == 0 else -np.inf), ubz.append(tr.ubw[c] if k == 0 else np.inf)
        for c in u_idx:
            w_pos[c] = len(z_src)
            z_src.append(c), lbz.append(tr.lbw[c]), ubz.append(tr.ubw[c])
        nu.append(len(u_idx))
        own = [r for r in range(n_g) if row_stage[r] == k and not gap[r]]
        gap_k = gaps[k] if k < S else []
        for r in gap_k:
            row_pos[r], row_sign[r] = n_rows, -1.0
            n_rows += 1
        n_rows += len(carried) if k < S else 0   # c_{k+1} - c_k
        for r in own:
            row_pos[r] = n_rows
            n_rows += 1
        ng.append(len(own))
        if expressions:
            z += [w[int(c)] for c in nodes[k]] + copies[k] + [w[int(c)] for c in u_idx]
            mine = [t for t, st in enumerate(cost_stage) if st == k]
            exprs = [-g[r] for r in gap_k] + [g[r] for r in own] + [ca.SX(tr.cost_terms[t]) for t in mine]
            exprs = ca.substitute(exprs, orig, copies[k]) if exprs else []
            rows += exprs[:len(gap_k)]
            if k < S:
                rows += [a - b for a, b in zip(copies[k + 1], copies[k])]
            rows += exprs[len(gap_k):len(gap_k) + len(own)]
            for e in exprs[len(gap_k) + len(own):]:
                f = f + e
    assert (w_pos >= 0).all() and (row_pos >= 0).all()
    nlp = {"x": ca.vertcat(*z), "p": P, "f": f, "g": ca.vertcat(*rows)} if expressions else None
    return StageLayout(tr, plan, S, [nodes.shape[1] + len(carried)] * (S + 1), nu, ng, np.array(z_src), w_pos,
                       row_pos, row_sign, np.array(lbz, float), np.array(ubz, float), n_rows, _nlp=nlp)
