"""The tangent of the solution path: how a jump's optimal plan moves with its target.

Notation (CasADi's): the NLP  min_w f(w, p)  s.t.  lbg <= g(w, p) <= ubg,  lbw <= w <= ubw  has the
Lagrangian L = f + lam_g' g + lam_x' w.  At a solution (w, lam_g, lam_x) with active set A (the
equality rows, the inequality rows and bounds whose multiplier is not zero), the KKT conditions

    grad_w L(w, p) = 0,   g_A(w, p) = b_A,   w_B = bound_B

hold along the solution path p -> (w(p), lam(p)) while A stays the same; differentiating them
along the parameter direction dp gives the linear system

    [ H     J_A'  I_B' ] [ dw     ]     [ -d/dp grad_w L . dp ]
    [ J_A   0     0    ] [ dlam_A ]  =  [ -d/dp g_A . dp      ]
    [ I_B   0     0    ] [ dlam_B ]     [  0                  ]

with H = hess_ww L and J_A = d g_A / dw.  Its solution (dw, dlam) is the tangent: a predictor
w + dw, lam + dlam for the target moved by dp (the parameters p0, pf, mu, ... of
:meth:`~clio_reach.jump.ocp.JumpSolver.parameters`; along a sweep's chains only pf moves),
exact to first order, where a secant through the two previous plans is exact only on a
straight, evenly stepped path and needs two plans.

The functions are built once per NLP variant (SX, like the NLP) and evaluated at the solution;
the system is solved by scipy's sparse LU (measured: CasADi's CSparse on the same system with
every row, inactive ones as dlam = 0, took 40x longer).  A singular system (a degenerate active
set) gives no tangent (None).  Measured cost: ~4 ms of CPU per tangent on configs/paper.toml.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

ACTIVE_MULTIPLIER = 1e-6  # |lam| above which an inequality row or bound counts as active [-]


def kkt_functions(nlp: dict) -> ca.Function:
    """(w, p, lam_g, dp) -> (H, J, d/dp grad_w L . dp, d/dp g . dp) of the NLP ``nlp``."""
    w, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
    lam = ca.SX.sym("lam_g", g.numel())
    dp = ca.SX.sym("dp", p.numel())
    grad = ca.gradient(f + ca.dot(lam, g), w)
    return ca.Function("kkt_tangent", [w, p, lam, dp],
                       [ca.jacobian(grad, w), ca.jacobian(g, w), ca.jtimes(grad, p, dp), ca.jtimes(g, p, dp)])


def tangent(fn: ca.Function, w, p, lam_g, lam_x, dp, lbg, ubg, lbw, ubw):
    """(dw, dlam_g, dlam_x) of the solution (w, lam_g, lam_x) at the parameters p for the
    parameter step dp (see the module docstring), or None when the KKT system is singular."""
    import warnings

    from scipy.sparse import bmat, csc_matrix, identity
    from scipy.sparse.linalg import MatrixRankWarning, spsolve

    hess, jac, dgrad, dg = fn(w, p, lam_g, dp)
    hess, jac = csc_matrix(hess.sparse()), csc_matrix(jac.sparse())
    dgrad, dg = np.asarray(dgrad).ravel(), np.asarray(dg).ravel()
    lam_g, lam_x = np.asarray(lam_g, float), np.asarray(lam_x, float)
    rows = np.flatnonzero((lbg == ubg) | (np.abs(lam_g) > ACTIVE_MULTIPLIER))
    bnds = np.flatnonzero((np.isfinite(lbw) | np.isfinite(ubw)) & (np.abs(lam_x) > ACTIVE_MULTIPLIER))
    n = len(w)
    fix = identity(n, format="csr")[bnds]
    kkt = bmat([[hess, jac[rows].T, fix.T], [jac[rows], None, None], [fix, None, None]], format="csc")
    rhs = np.concatenate([-dgrad, -dg[rows], np.zeros(len(bnds))])
    with warnings.catch_warnings():
        warnings.simplefilter("error", MatrixRankWarning)
        try:
            sol = spsolve(kkt, rhs)
        except (MatrixRankWarning, RuntimeError, ValueError):
            return None
    if not np.all(np.isfinite(sol)):
        return None
    dw = sol[:n]
    dlam_g = np.zeros(len(lam_g))
    dlam_g[rows] = sol[n:n + len(rows)]
    dlam_x = np.zeros(n)
    dlam_x[bnds] = sol[n + len(rows):]
    return dw, dlam_g, dlam_x
