"""The replay check keeps what the OCP's path rows ask (jump/ocp.py ``path_rows``) where the OCP asks
it, at the plan's nodes: Z at most the lowest anchor's less ``ocp.anchor_margin_m``, every rope at
least ``ocp.l_min_m`` long; along the whole path Z at most the anchor's.  Each
plan below is replayed for real (a free fall from rest, no push, no winch force); its target is
its own replayed landing, so only the path row it breaks can fail it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from clio_reach.jump.ocp import OCPSettings
from clio_reach.jump.planner import CheckSettings, replay_and_verify
from clio_reach.jump.simulate import plan_nodes_s, replay_plan
from clio_reach.physics.model import Anchor, RobotParams
from clio_reach.physics.scene import Scene

TWO_ROPES = RobotParams(anchors=(Anchor((0.0, 0.0, 0.0)), Anchor((0.0, 2.0, 0.0))))


def _fall(p0, params: RobotParams, tf_s=0.1):
    """A plan that drops from rest at p0 for tf_s [s], its target where the replay lands."""
    plan = {"p0_m": list(p0), "target_m": list(p0), "normal": [1.0, 0.0, 0.0], "tangent": [0.0, 1.0, 0.0],
            "fun_N": 0.0, "fut_N": 0.0, "fr_N": [0.0] * 4, "tf_s": tf_s, "tth_s": params.tth_s,
            "mass_kg": params.mass_kg, "impulse_model": "dirac"}
    if len(params.ropes) > 1:
        plan["fr_ropes_N"] = [[0.0] * 4 for _ in params.ropes]
    end = replay_plan(plan, Scene(), params).x[-1, 0:3]
    return {**plan, "target_m": [float(c) for c in end]}


def _check(plan, params, ocp=OCPSettings()):
    rep, status, reason = replay_and_verify(plan, Scene(), params, CheckSettings(), ocp, None)
    return rep, status, reason


@pytest.mark.parametrize("params", [RobotParams(), TWO_ROPES], ids=["one rope", "two ropes"])
def test_a_fall_clear_of_both_rows_is_verified(params):
    rep, status, reason = _check(_fall((3.0, 1.0, -2.0), params), params)
    assert status == "verified", reason
    assert rep.node_max_z_m <= rep.max_z_m < -OCPSettings().anchor_margin_m
    assert rep.min_rope_m > OCPSettings().l_min_m


def test_the_nodes_are_the_plans_own_or_its_control_grid():
    plan = _fall((3.0, 1.0, -2.0), RobotParams())
    assert plan_nodes_s(plan) == pytest.approx([0.0, 0.025, 0.05, 0.075, 0.1])
    assert list(plan_nodes_s({**plan, "path_t_s": [0.0, 0.03, 0.1]})) == [0.0, 0.03, 0.1]


def test_a_path_above_the_anchor_less_its_margin_fails():
    """Z = -5 mm: below the anchor (the old check, Z <= anchor + 1 mm, let it pass), but above
    the anchor less its 1 cm margin that the OCP imposes."""
    params = RobotParams()
    plan = _fall((3.0, 0.0, -0.005), params, tf_s=0.02)
    rep, status, reason = _check(plan, params)
    assert -0.01 < rep.node_max_z_m <= rep.max_z_m < 0.0
    assert status == "unverified" and "anchor_margin_m" in reason, reason
    # the same path under a margin it keeps is verified: the margin is the config's
    rep, status, reason = _check(plan, params, replace(OCPSettings(), anchor_margin_m=0.001))
    assert status == "verified", reason


@pytest.mark.parametrize("params, p0", [(RobotParams(), (0.5, 0.0, -0.6)),
                                        (TWO_ROPES, (0.5, 2.0, -0.6))], ids=["one rope", "the second rope"])
def test_a_rope_shorter_than_l_min_fails(params, p0):
    plan = _fall(p0, params)
    rep, status, reason = _check(plan, params)
    assert rep.min_rope_m < OCPSettings().l_min_m
    assert status == "unverified" and "l_min_m" in reason, reason
    rep, status, reason = _check(plan, params, replace(OCPSettings(), l_min_m=0.5))
    assert status == "verified", reason
