"""The Lagrangian's gradient and Hessian of a stage-wise NLP, built stage by stage.

fatrop asks every iteration for the gradient and the Hessian of the Lagrangian
sigma f(x) + lam' g(x) of the stage-wise NLP (:class:`~clio_reach.jump.stages.StageLayout`).
CasADi derives them (``nlp_hess_l``) from the NLP as one expression: compiled, one straight-line
function of an operation a line (the two-rope wall's fine NLP: 378 231 operations, ~4 MB of
machine code), whose time in a solve is mostly its code fetched from memory (a warm step of that
NLP: ~2.3 ms of its ~3.2 ms iteration, where the same function alone in a loop takes 0.22 ms;
``benchmarks/bench_hessian.py``).

Notation: stage k's variables z_k = (x_k, u_k) (fatrop's order), its rows g_k (the gap rows
x_{k+1} = F(x_k, u_k), then its path rows), their multipliers lam_k; y_k = x_{k+1}, the next
stage's states, which only the gap rows use.  Here the same quantities are built per stage:

- the Hessian is block diagonal (fatrop's structure: its blocks are the stages'), each block
  d2/dz_k2 (lam_k' g_k + sigma f), a function of z_k alone (the cost is a sum of stage terms);
- the gradient's part of stage k is d/dz_k (lam_k' g_k + sigma f) + d/dz_k (lam_{k-1}' g_{k-1})
  (the gap rows of the stage before, through y_{k-1} = x_k).

One SX function per stage gives both (z_k, y_k, lam_k, sigma, p) -> (block, d/dz_k, d/dy_k); the
stages whose functions are the same algorithm (every flight interval: their rows are the same
expressions of their own variables) share one, called for each of them through ``map`` (one
copy of its code, a loop), and an MX function assembles the two outputs.  The result is the
same function as CasADi's to rounding (``tests/test_staged.py``: 1e-15 relative) in a fraction
of the code: configs/paper.toml's fine NLP 3 functions of 9 004 operations for its 31 stages.

:func:`staged_lagrangian` returns None where the NLP is not so structured (a block depending
on another stage's variables, rows on variables beyond the next stage's states): then the
derived function stays.
"""

from __future__ import annotations

import casadi as ca

NAME = "nlp_hess_l"   # the name fatrop's interface asks for (its ``cache`` option, a library's symbol)


def _stage_function(x, p, g, grad_f, sigma, k, col, row, nz, nr, ny):
    """Stage k's (z, y, lam, sigma, p) -> (block, d/dz, d/dy) as an SX function of its own
    variables (``grad_f``: the cost's gradient, its slice of stage k a function of z_k where the
    cost is a sum of stage terms), or None where its expressions reach other variables."""
    zk, yk = x[col:col + nz], x[col + nz:col + nz + ny]
    lam = ca.SX.sym("lam", nr)
    ell = ca.dot(lam, g[row:row + nr])
    grad_z = ca.gradient(ell, zk) + sigma * grad_f[col:col + nz]
    hess = ca.jacobian(grad_z, zk, {"symmetric": True})
    grad_y = ca.gradient(ell, yk) if ny else ca.SX(0, 1)
    local = ca.vertcat(zk, yk)
    rest = ca.vertcat(x[:col], x[col + nz + ny:])
    outs = [hess, grad_z, grad_y]
    if rest.numel() and any(ca.depends_on(ca.vec(o), rest) for o in outs if o.numel()):
        return None
    if ny and ca.depends_on(ca.vertcat(ca.vec(hess), grad_z), yk):
        return None
    z, y = ca.SX.sym("z", nz), ca.SX.sym("y", ny)
    outs = ca.substitute(outs, [local], [ca.vertcat(z, y)])
    return ca.Function("stage", [z, y, lam, sigma, p], outs)   # one name: the serialisation compares


def staged_lagrangian(nlp: dict, nx, nu, ng) -> ca.Function | None:
    """``nlp_hess_l`` of the stage-wise NLP ``nlp`` (SX x, p, f, g in fatrop's order, stages of
    ``nx`` / ``nu`` variables and ``nx[k+1]`` + ``ng[k]`` rows): (x, p, lam_f, lam_g) ->
    (gradient of the Lagrangian, its Hessian), built stage by stage (module docstring); None
    where the NLP is not block structured."""
    x, p, g, f = nlp["x"], nlp["p"], nlp["g"], nlp["f"]
    n = len(nx) - 1
    sigma = ca.SX.sym("sigma")
    grad_f = ca.gradient(f, x)   # one sweep through the cost, sliced by stage
    groups: dict = {}
    col = row = 0
    for k in range(n + 1):
        nz, ny = nx[k] + nu[k], (nx[k + 1] if k < n else 0)
        nr = ny + ng[k]
        fn = _stage_function(x, p, g, grad_f, sigma, k, col, row, nz, nr, ny)
        if fn is None:
            return None
        groups.setdefault((fn.n_instructions(), fn.serialize()), [fn, []])[1].append((k, col, row))
        col, row = col + nz, row + nr
    if col != x.numel() or row != g.numel():
        return None
    X, P = ca.MX.sym("x", x.numel()), ca.MX.sym("p", p.numel())
    LF, LG = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
    blocks, grads_z, grads_y = {}, {}, {}
    for fn, members in groups.values():
        nz, ny, nr = fn.size1_in(0), fn.size1_in(1), fn.size1_in(2)
        cols = [(X[c:c + nz], X[c + nz:c + nz + ny], LG[r:r + nr]) for _, c, r in members]
        args = [ca.horzcat(*[a[i] for a in cols]) if fn.size1_in(i) else ca.MX(0, len(members)) for i in range(3)]
        hess, gz, gy = fn.map(len(members), "serial")(*args, LF, P)
        for j, (k, _, _) in enumerate(members):
            blocks[k] = hess[:, j * nz:(j + 1) * nz]
            grads_z[k], grads_y[k] = gz[:, j], gy[:, j]
    parts = []
    for k in range(n + 1):
        part = grads_z[k]
        if k > 0 and nx[k]:
            part = part + ca.vertcat(grads_y[k - 1], ca.MX(nu[k], 1))
        parts.append(part)
    hess = ca.diagcat(*[blocks[k] for k in range(n + 1)])
    return ca.Function(NAME, [X, P, LF, LG], [ca.vertcat(*parts), hess],
                       ["x", "p", "lam_f", "lam_g"], ["grad_gamma_x", "hess_gamma_x_x"])


def with_staged(nlp: dict, opts: dict, compact: bool = False) -> dict:
    """The nlpsol options ``opts`` of a fatrop solver of the stage-wise NLP ``nlp`` with its
    Lagrangian built stage by stage (:func:`staged_lagrangian`) in CasADi's ``cache`` option:
    the interface takes it in place of the one it would derive.  ``compact``: the MX function
    (its stage functions called through ``map``: the code a library compiles); else that
    function expanded to SX (the same operations in the same order, so the same bits, at the
    interpreter's speed: it runs the MX function's calls ~40 % slower).  ``opts`` as they are
    where the NLP is not block structured or already has a cache."""
    if "cache" in opts:
        return opts
    staged = staged_lagrangian(nlp, list(opts["nx"]), list(opts["nu"]), list(opts["ng"]))
    if staged is None:
        return opts
    return {**opts, "cache": {NAME: staged if compact else staged.expand()}}
