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
:meth:`~clio_reach.jump.solver.JumpSolver.parameters`; along a sweep's chains only pf moves),
exact to first order, where a secant through the two previous plans is exact only on a
straight, evenly stepped path and needs two plans.

H and J are the NLP solver's own derivative functions (compiled with ``[ocp] compiled``), the
parametric terms are derived once per NLP variant (SX, like the NLP), all evaluated at the solution
through their buffer interface (:mod:`clio_reach.jump.buffered`), their nonzeros scattered into
dense matrices (2 ms a tangent against 6 ms through DMs); the system is solved by a dense LU
(LAPACK, 4-18 ms at n ~ 530; scipy's sparse SuperLU, used before, called BLAS with illegal
arguments on singular systems and printed it; CasADi's CSparse on the same system with every
row, inactive ones as dlam = 0, took 40x longer).  A singular system
(a degenerate active set: a pivot below ``SINGULAR_PIVOT`` of the largest) gives no tangent (None).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .buffered import BufferedCall

ACTIVE_MULTIPLIER = 1e-6  # |lam| above which an inequality row or bound counts as active [-]
SINGULAR_PIVOT = 1e-12  # |U_ii| / max |U_jj| of the KKT LU at or below which the system counts as singular


def kkt_functions(nlp: dict, derivatives: dict | None = None):
    """(w, p, lam_g, dp) -> (H, J, d/dp grad_w L . dp, d/dp g . dp) of the NLP ``nlp``, H and J
    dense.  ``derivatives``: the NLP's ``hess_lag`` and ``jac_g`` functions as
    its solvers have them (CasADi's nlp_hess_l: (w, p, lam_f, lam_g) -> the upper triangle of
    hess_ww(lam_f f + lam_g' g); nlp_jac_g: (w, p) -> (g, dg/dw); compiled ones too, see
    :mod:`clio_reach.jump.compiled`); None: built here.  Only the parametric terms are derived
    here (a gradient and two forward derivatives, ~0.04 s): deriving the Hessian again took
    ~1.2-1.9 s of every sweep worker (configs/paper.toml's fine NLP)."""
    w, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
    lam = ca.SX.sym("lam_g", g.numel())
    dp = ca.SX.sym("dp", p.numel())
    grad = ca.gradient(f + ca.dot(lam, g), w)
    if derivatives is None:
        lam_f = ca.SX.sym("lam_f")
        derivatives = {
            "hess_lag": ca.Function("nlp_hess_l", [w, p, lam_f, lam],
                                    [ca.triu(ca.hessian(lam_f * f + ca.dot(lam, g), w)[0])]),
            "jac_g": ca.Function("nlp_jac_g", [w, p], [g, ca.jacobian(g, w)]),
        }
    hess_lag, jac_g = BufferedCall(derivatives["hess_lag"]), BufferedCall(derivatives["jac_g"])
    along_p = BufferedCall(ca.Function("kkt_along_p", [w, p, lam, dp],
                                       [ca.jtimes(grad, p, dp), ca.jtimes(g, p, dp)]))
    n, m = w.numel(), g.numel()
    h_rows, h_cols = (np.array(i, int) for i in derivatives["hess_lag"].sparsity_out(0).get_triplet())
    j_rows, j_cols = (np.array(i, int) for i in derivatives["jac_g"].sparsity_out(1).get_triplet())

    def kkt(w_, p_, lam_g_, dp_):
        # the nonzeros scattered into dense matrices (no DM: a dense DM copy goes through a
        # Python list, 25 ms a call)
        upper = np.zeros((n, n))
        upper[h_rows, h_cols] = hess_lag.positional(w_, p_, 1.0, lam_g_)[0]
        hess = upper + upper.T - np.diag(np.diag(upper))
        jac = np.zeros((m, n))
        jac[j_rows, j_cols] = jac_g.positional(w_, p_)[1]
        dgrad, dg = along_p.positional(w_, p_, lam_g_, dp_)
        return hess, jac, dgrad, dg

    return kkt


def tangent(fn, w, p, lam_g, lam_x, dp, lbg, ubg, lbw, ubw):
    """(dw, dlam_g, dlam_x) of the solution (w, lam_g, lam_x) at the parameters p for the
    parameter step dp (see the module docstring), or None when the KKT system is singular;
    ``fn``: the NLP's :func:`kkt_functions`."""
    import warnings

    from scipy.linalg import LinAlgWarning, lu_factor, lu_solve

    hess, jac, dgrad, dg = fn(w, p, lam_g, dp)
    dgrad, dg = np.asarray(dgrad).ravel(), np.asarray(dg).ravel()
    lam_g, lam_x = np.asarray(lam_g, float), np.asarray(lam_x, float)
    rows = np.flatnonzero((lbg == ubg) | (np.abs(lam_g) > ACTIVE_MULTIPLIER))
    bnds = np.flatnonzero((np.isfinite(lbw) | np.isfinite(ubw)) & (np.abs(lam_x) > ACTIVE_MULTIPLIER))
    n, r, b = len(w), len(rows), len(bnds)
    kkt = np.zeros((n + r + b, n + r + b))  # [[H, J_A', I_B'], [J_A, 0, 0], [I_B, 0, 0]]
    kkt[:n, :n] = hess
    kkt[n:n + r, :n] = jac[rows]
    kkt[:n, n:n + r] = jac[rows].T
    kkt[bnds, n + r + np.arange(b)] = 1.0
    kkt[n + r + np.arange(b), bnds] = 1.0
    rhs = np.concatenate([-dgrad, -dg[rows], np.zeros(b)])
    # a dense LU (LAPACK, 4-18 ms at n ~ 530): scipy's sparse SuperLU called BLAS with illegal
    # arguments on the singular KKT systems of wall sweeps ("On entry to DGEMV parameter number
    # 2 had an illegal value" on stderr, 18-27 times per sweep of 985 wall targets; SuperLU
    # issue 46 reports such calls aborting programs).  Singular: a pivot below SINGULAR_PIVOT
    # of the largest (measured on those systems: <= 1.5e-19 singular, >= 6.7e-5 regular)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LinAlgWarning)
        try:
            lu, piv = lu_factor(kkt, overwrite_a=True, check_finite=False)
        except (LinAlgWarning, ValueError, np.linalg.LinAlgError):
            return None
    pivots = np.abs(np.diag(lu))
    if not np.all(np.isfinite(pivots)) or pivots.min() <= SINGULAR_PIVOT * pivots.max():
        return None
    sol = lu_solve((lu, piv), rhs, check_finite=False)
    if not np.all(np.isfinite(sol)):
        return None
    dw = sol[:n]
    dlam_g = np.zeros(len(lam_g))
    dlam_g[rows] = sol[n:n + len(rows)]
    dlam_x = np.zeros(n)
    dlam_x[bnds] = sol[n + len(rows):]
    return dw, dlam_g, dlam_x
