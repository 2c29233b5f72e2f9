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

from dataclasses import dataclass

import casadi as ca
import numpy as np


class NotStageWise(ValueError):
    """The transcription's rows or cost couple two stages other than by a gap row."""


@dataclass
class StageLayout:
    """The stage-wise NLP of one transcription and the maps to and from its layout."""

    nlp: dict               # x: z, p: the transcription's parameters, f, g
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


def _check_gaps(tr, g, w, P, nodes):
    """The gap rows of each stage (x_end - X_{k+1}, in the order of X_{k+1}'s components);
    raises NotStageWise unless each depends on X_{k+1} by -identity."""
    S, n_s = len(nodes) - 1, nodes.shape[1]
    if len(tr.gap_rows) != S:
        raise NotStageWise(f"{len(tr.gap_rows)} gap rows for {S} control intervals")
    gaps = [list(range(r0, r0 + n_s)) for r0 in tr.gap_rows]
    coeff = ca.jacobian(g[[r for gk in gaps for r in gk]], w[nodes[1:].ravel().tolist()])
    probe = ca.Function("gap_coefficients", [w, P], [coeff])(np.linspace(0.3, 0.7, tr.n_w), np.linspace(0.4, 0.6, tr.n_p))
    probe = np.array(ca.densify(probe)).reshape(S, n_s, S, n_s)
    if not all(np.array_equal(probe[k, :, k, :], -np.eye(n_s)) for k in range(S)):
        raise NotStageWise("a gap row's dependence on the next state is not -identity")
    return gaps


def stage_layout(tr) -> StageLayout:
    """The stage-wise NLP of the transcription ``tr`` (see the module docstring)."""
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
    gaps = _check_gaps(tr, g, w, P, nodes)  # negated below
    return _assemble(tr, nodes, carried, free, var_stage, row_stage, gap, gaps, cost_stage)


def _assemble(tr, nodes, carried, free, var_stage, row_stage, gap, gaps, cost_stage) -> StageLayout:
    """The stage NLP from the stage of every row, variable and cost term."""
    w, g, P = tr.nlp["x"], tr.nlp["g"], tr.nlp["p"]
    n_w, n_g = tr.n_w, tr.n_g
    S = len(nodes) - 1
    # the stage NLP
    orig = [w[int(c)] for c in carried]
    copies = [[ca.SX.sym(f"c{c}_{k}") for c in carried] for k in range(S + 1)]
    z, z_src, w_pos = [], [], np.full(n_w, -1)
    lbz, ubz = [], []
    rows, row_pos, row_sign = [], np.full(n_g, -1), np.ones(n_g)
    ng, nu, f = [], [], 0
    for k in range(S + 1):
        u_idx = np.flatnonzero(free & (var_stage == k))
        for c in nodes[k]:
            w_pos[c] = len(z)
            z.append(w[int(c)]), z_src.append(c), lbz.append(tr.lbw[c]), ubz.append(tr.ubw[c])
        for c, sym in zip(carried, copies[k]):   # bounded in stage 0, equal to it after
            if k == 0:
                w_pos[c] = len(z)
            z.append(sym), z_src.append(c)
            lbz.append(tr.lbw[c] if k == 0 else -np.inf), ubz.append(tr.ubw[c] if k == 0 else np.inf)
        for c in u_idx:
            w_pos[c] = len(z)
            z.append(w[int(c)]), z_src.append(c), lbz.append(tr.lbw[c]), ubz.append(tr.ubw[c])
        nu.append(len(u_idx))
        own = [r for r in range(n_g) if row_stage[r] == k and not gap[r]]
        mine = [t for t, st in enumerate(cost_stage) if st == k]
        exprs = [-g[r] for r in (gaps[k] if k < S else [])] + [g[r] for r in own] \
            + [ca.SX(tr.cost_terms[t]) for t in mine]
        exprs = ca.substitute(exprs, orig, copies[k]) if exprs else []
        n_gap = len(gaps[k]) if k < S else 0
        for j, r in enumerate(gaps[k] if k < S else []):
            row_pos[r], row_sign[r] = len(rows), -1.0
            rows.append(exprs[j])
        if k < S:
            rows += [a - b for a, b in zip(copies[k + 1], copies[k])]
        for j, r in enumerate(own):
            row_pos[r] = len(rows)
            rows.append(exprs[n_gap + j])
        ng.append(len(own))
        for e in exprs[n_gap + len(own):]:
            f = f + e
    assert (w_pos >= 0).all() and (row_pos >= 0).all()
    nlp = {"x": ca.vertcat(*z), "p": P, "f": f, "g": ca.vertcat(*rows)}
    return StageLayout(nlp, S, [nodes.shape[1] + len(carried)] * (S + 1), nu, ng, np.array(z_src), w_pos, row_pos,
                       row_sign, np.array(lbz, float), np.array(ubz, float), len(rows))
