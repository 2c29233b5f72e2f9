"""What a warm-start chain carries from one target to the next, and the starts it predicts.

A chain (:mod:`clio_reach.sweeps.grid_chains`) plans its targets in order; after each, its
:class:`ChainState` holds the last reachable plan and the one before it, the last screening solve
and the one before it, and whether the target was reached.  From these the next target's
starts are predicted (:func:`clio_reach.jump.pipeline.plan_target` uses them; a sweep's chain,
``--refine``, ``--grow`` and ``solve --results`` give one): the last plan or screen moved
along the chain's line (a secant, as in continuation methods), or the last plan moved along the
tangent of the solution path (:meth:`~clio_reach.jump.solver.JumpSolver.path_tangent`).  It also
counts the plans in a row that fatrop stalled on (``stalled``): such a chain's next step starts
from a low barrier parameter.

Notation: targets and their ``*_at`` points [m]; ``sol`` / ``screen`` = (w, lam_x, lam_g), the
decision vector and multipliers in the transcription's layout.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

POLISH_LABEL = ">polish"   # appended to a start's label: IPOPT polished fatrop's unconverged iterate
LOW_LABEL = "~low"         # appended to a chain step's label: the low-barrier step of a stalled chain
#                            (pipeline._quick_starts)


def stalled_step(label: str) -> bool:
    """Did the start labelled ``label`` (a plan's ``warm_start``) need IPOPT's polish, or was it
    the low-barrier step of a stalled chain?"""
    return label.endswith(POLISH_LABEL) or LOW_LABEL in label


@dataclass(frozen=True)
class ChainState:
    """What a warm-start chain carries from one target to the next: the last reachable plan
    (``sol``, (w, lam_x, lam_g), planned for the target ``sol_at`` [m]), the primal of the
    reachable plan before it (``prev_w``, for ``prev_at``), the last screening solve, and whether
    the previous target's screen and plan reached it."""
    sol: tuple | None = None
    screen: tuple | None = None
    screen_hit: bool = False
    reached: bool = False
    sol_at: tuple | None = None
    prev_w: np.ndarray | None = None
    prev_at: tuple | None = None
    screen_at: tuple | None = None        # the target [m] of ``screen``
    screen_prev_w: np.ndarray | None = None  # the primal of the screen before it, for
    screen_prev_at: tuple | None = None      # the target screen_prev_at
    stopped: bool = False   # a clock stopped (or a crash lost) a target before on the chain: what
    #                         follows depends on the machine's speed (pipeline.plan_target: timeout)
    stalled: int = 0        # how many plans in a row, up to ``sol``, came from a step that fatrop
    #                         did not converge (IPOPT's polish finished it) or from the low-barrier
    #                         step that follows such steps (:func:`stalled_step`; pipeline._quick_starts)

    def after(self, r) -> "ChainState":
        """The state after the target of ``r`` (a :class:`~clio_reach.jump.pipeline.TargetOutcome`)."""
        target = r.target
        sol, sol_at, prev_w, prev_at = _shift(r.solution, target, self.sol, self.sol_at,
                                              self.prev_w, self.prev_at)
        screen, screen_at, s_prev_w, s_prev_at = _shift(r.screen, target, self.screen, self.screen_at,
                                                        self.screen_prev_w, self.screen_prev_at)
        stalled = self.stalled
        if r.solution is not None:
            stalled = self.stalled + 1 if stalled_step(r.best.warm_start) else 0
        return ChainState(sol, screen, r.screen_hit, r.reached, sol_at, prev_w, prev_at,
                          screen_at, s_prev_w, s_prev_at, self.stopped or bool(r.stopped), stalled)

    def predict(self, pf) -> tuple | None:
        """A start for target ``pf``: the last plan extrapolated linearly (a secant predictor,
        as in continuation methods) when ``prev_at``, ``sol_at`` and ``pf`` lie on one line in
        this order, with the last plan's duals; None when they do not."""
        return _secant(self.sol, self.sol_at, self.prev_w, self.prev_at, pf)

    def predict_screen(self, pf) -> tuple | None:
        """The same for the screening solve: the last screen extrapolated along the chain."""
        return _secant(self.screen, self.screen_at, self.screen_prev_w, self.screen_prev_at, pf)

    def tangent(self, fine, p0, mu, pvec) -> tuple | None:
        """A start for the parameters ``pvec`` (the next target's hard-terminal solve, from the
        lift-off centre of mass ``p0``): the last
        plan moved along the tangent of the solution path from its own target ``sol_at``
        (:meth:`~clio_reach.jump.solver.JumpSolver.path_tangent`, exact to first order; unlike the
        secant it needs one plan, not two on a line); None without a plan or when the KKT
        system is singular."""
        if self.sol is None or self.sol_at is None:
            return None
        at = fine.centre_of_mass(np.asarray(self.sol_at, float))  # sol_at: the row's (given) target
        frame = fine.frame(p0)
        pv_at = fine.solver.parameters(p0, at, mu, frame.normal, frame.tangent, fine.thresholds(p0, at), "hard")
        return fine.solver.path_tangent(pv_at, self.sol, pvec)

    def after_lost(self) -> "ChainState":
        """After a target that gave no result (its task's time limit, a crash)."""
        return dataclasses.replace(self, screen_hit=False, reached=False, stopped=True)


def _shift(new, target, last, last_at, prev_w, prev_at) -> tuple:
    """(last, last_at, prev_w, prev_at) of a plan or screen after a target's result ``new`` (None:
    the target gave none, all stays): ``new`` at ``target``, and the last one's primal before it."""
    if new is None:
        return last, last_at, prev_w, prev_at
    return (new, target) + ((last[0], last_at) if last is not None else (None, None))


def _secant(sol, sol_at, prev_w, prev_at, pf) -> tuple | None:
    """``sol`` = (w, lam_x, lam_g) at ``sol_at`` moved to ``pf`` along the line from ``prev_at``
    (where the primal was ``prev_w``), at most twice the step; None off that line."""
    if sol is None or prev_w is None or prev_at is None or sol_at is None:
        return None
    step = np.subtract(sol_at, prev_at)
    ahead = np.subtract(pf, sol_at)
    n_step, n_ahead = float(np.linalg.norm(step)), float(np.linalg.norm(ahead))
    (a0, a1, a2), (b0, b1, b2) = step.tolist(), ahead.tolist()
    cross = math.hypot(a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)  # (numpy's cross: ~0.1 ms)
    if n_step < 1e-9 or n_ahead < 1e-9 or a0 * b0 + a1 * b1 + a2 * b2 <= 0.0 \
            or cross > 1e-6 * n_step * n_ahead:
        return None
    w = np.asarray(sol[0], float)
    ratio = min(n_ahead / n_step, 2.0)
    return (w + ratio * (w - np.asarray(prev_w, float)), sol[1], sol[2])
