"""The compiled replay (clio_reach.jump.fast_replay) against scipy's: the same samples, the same
landing point and figures, for every pulse, push frame and rope count; the wall event still
decided by scipy."""

import dataclasses

import numpy as np
import pytest

from clio_reach.jump import fast_replay
from clio_reach.jump.simulate import _atol, plan_push, replay_plan, rollout
from clio_reach.physics.heightmap import HeightMap
from clio_reach.physics.model import Anchor, RobotParams
from clio_reach.physics.scene import HalfCone, Scene

P0 = (0.24, 0.0, -8.0)
TWO = RobotParams(mass_kg=10.08, fu_max_N=600.0, tth_s=0.05, push="3d",
                  anchors=(Anchor((0.0, 0.0, 0.0), 10.0, 90.0), Anchor((0.0, 5.0, 0.0), 10.0, 90.0)))


def a_plan(params, pulse, frame="surface", tf=1.6, seed=0, N=12, fun=420.0, fut=160.0, fub=0.0):
    """A plan with varied winch forces about the weight (winding in and braking: the energies'
    kinks), whose ropes stay longer than the OCP's l_min = 1 m."""
    rng = np.random.default_rng(seed)
    w = params.mass_kg * params.g_mps2 / len(params.ropes)
    fr = np.array([-np.clip(rng.uniform(0.3 * w, 2.0 * w, N), a.fr_min_N, a.fr_max_N) for a in params.ropes])
    return {"p0_m": list(P0), "target_m": [1.0, 1.0, -10.0], "normal": [1.0, 0.0, 0.0],
            "tangent": [0.0, 1.0, 0.0], "fun_N": fun, "fut_N": fut, "fub_N": fub,
            "push_frame": frame, "fr_N": list(fr[0]), "fr_ropes_N": [list(r) for r in fr],
            "tf_s": tf, "impulse_model": pulse}


def reference(plan, params):
    """scipy at tolerances 1000x tighter than the replay's: the truth to ~1e-11 m."""
    fr = np.asarray(plan["fr_ropes_N"], float)
    K = len(params.ropes)
    t, y, _ = rollout(np.asarray(plan["p0_m"]), plan_push(plan, params), fr, plan["tf_s"], params,
                      plan["impulse_model"], rtol=1e-12, atol=_atol(K) * 1e-4, stop_at_wall=False)
    return t, y


CASES = [
    ("dirac", "surface", RobotParams()),
    ("gaussian", "surface", RobotParams()),
    ("gaussian_fraction", "rope", RobotParams(push_frame="rope")),
    ("box", "surface", TWO),
    ("box", "rope", dataclasses.replace(TWO, push_frame="rope")),
    ("dirac", "rope", dataclasses.replace(TWO, push_frame="rope")),
]


@pytest.mark.parametrize("pulse,frame,params", CASES)
def test_fast_replay_matches_a_tight_scipy_replay(pulse, frame, params):
    for seed in range(2):
        plan = a_plan(params, pulse, frame, seed=seed, fub=60.0 if params.push == "3d" else 0.0)
        p0 = np.asarray(plan["p0_m"])
        push = plan_push(plan, params)
        fast = replay_plan(plan, Scene(), params)
        slow = replay_plan(plan, Scene(), params, integrator="scipy")
        t_ref, y_ref = reference(plan, params)
        fr = np.asarray(plan["fr_ropes_N"], float)
        v0 = np.zeros(3) if pulse != "dirac" else np.asarray(push(tuple(p0)) if callable(push) else push) \
            * params.tth_s / params.mass_kg
        vec = np.array([plan["fun_N"], plan["fut_N"], plan["fub_N"]]) if frame == "rope" else push
        out = fast_replay.fast_rollout(p0, v0, vec, fr, plan["tf_s"], params, pulse)
        assert out is not None, "the error estimate rejected an ordinary plan"
        t, y = out
        np.testing.assert_array_equal(t, t_ref)   # the same sample times as scipy's t_eval
        np.testing.assert_array_equal(fast.t_s, slow.t_s)
        assert np.abs(y[:, 0:3] - y_ref[:, 0:3]).max() < 1e-8   # positions [m]
        assert np.abs(y[:, 3:6] - y_ref[:, 3:6]).max() < 1e-8   # velocities [m/s]
        K = len(params.ropes)
        # the energies, exact from the rope lengths, against the truth [J]
        np.testing.assert_allclose(y[-1, 6:6 + 2 * K], y_ref[-1, 6:6 + 2 * K], atol=1e-6)
        np.testing.assert_allclose(y[-1, 6 + 2 * K:], y_ref[-1, 6 + 2 * K:], rtol=1e-8)
        # and the replay's figures against the scipy replay (its error: ~1e-7 m)
        assert np.linalg.norm(fast.x[-1, 0:3] - slow.x[-1, 0:3]) < 1e-6
        assert fast.min_clearance_m == pytest.approx(slow.min_clearance_m, abs=1e-6)
        assert fast.max_z_m == pytest.approx(slow.max_z_m, abs=1e-6)
        assert fast.mid_wall_distance_m == pytest.approx(slow.mid_wall_distance_m, abs=1e-6)
        assert fast.winch_energy_J == pytest.approx(slow.winch_energy_J, abs=2e-3)
        assert fast.winch_effort == pytest.approx(slow.winch_effort, rel=1e-6)


def test_a_plan_that_hits_the_wall_is_stopped_where_scipy_stops_it():
    params = RobotParams()
    plan = a_plan(params, "dirac", fun=120.0, fut=0.0, tf=3.0)
    plan["fr_N"] = [-200.0] * 12       # wound in hard: the mass swings back into the wall
    plan["fr_ropes_N"] = [plan["fr_N"]]
    fast = replay_plan(plan, Scene(), params)
    slow = replay_plan(plan, Scene(), params, integrator="scipy")
    assert slow.wall_contact_s is not None
    assert fast.wall_contact_s == slow.wall_contact_s
    np.testing.assert_array_equal(fast.x, slow.x)


@pytest.mark.parametrize("surface", [HalfCone(apex_m=(0.0, 1.2, 0.0)),
                                     "height_map"])
def test_obstacles_and_height_maps_get_the_same_checks(surface):
    params = RobotParams()
    if surface == "height_map":  # a rough wall X = h(Y, Z) around the plane X = 0
        y, z = np.linspace(-6.0, 6.0, 25), np.linspace(-20.0, 0.0, 21)
        surface = HeightMap(y, z, 0.1 * np.sin(y)[None, :] * np.cos(0.5 * z)[:, None])
    scene = Scene(obstacles=(surface,)) if isinstance(surface, HalfCone) else Scene(wall=surface)
    for seed in range(3):
        plan = a_plan(params, "dirac", seed=seed, fun=300.0, fut=200.0 * (seed - 1))
        thr = np.zeros(len(scene.surfaces))
        fast = replay_plan(plan, scene, params, thr, landing_radius_m=0.3)
        slow = replay_plan(plan, scene, params, thr, landing_radius_m=0.3, integrator="scipy")
        assert fast.wall_contact_s == slow.wall_contact_s
        assert np.linalg.norm(fast.x[-1, 0:3] - slow.x[-1, 0:3]) < 1e-6
        np.testing.assert_allclose(fast.min_distance_m, slow.min_distance_m, atol=1e-6)
        assert fast.min_clearance_m == pytest.approx(slow.min_clearance_m, abs=1e-6)


def test_an_estimate_beyond_the_tolerance_falls_back_to_scipy(monkeypatch):
    params = RobotParams()
    plan = a_plan(params, "dirac")
    monkeypatch.setattr(fast_replay, "POSITION_TOL_M", 1e-30)
    p0 = np.asarray(plan["p0_m"])
    push = plan_push(plan, params)
    assert fast_replay.fast_rollout(p0, push * params.tth_s / params.mass_kg, push, [plan["fr_N"]],
                                    plan["tf_s"], params) is None
    rep = replay_plan(plan, Scene(), params)
    slow = replay_plan(plan, Scene(), params, integrator="scipy")
    np.testing.assert_array_equal(rep.x, slow.x)   # the replay is scipy's itself


def test_a_replay_that_meets_the_wall_before_a_segment_s_first_sample_ends_there():
    """scipy's solve_ivp leaves ``t`` and ``y`` as empty lists when its event ends the
    integration before the first sample asked for (the replay of a plan on a rough wall raised
    AttributeError there, and its target was stored as 'error'): a push into the wall from 1 cm
    off it meets it after ~2 ms, before the first sample at 31 ms, and the replay ends there."""
    params = RobotParams()
    t, y, contact = rollout(np.array([0.01, 0.0, -8.0]), np.array([-1000.0, 0.0, 0.0]), np.full(4, -50.0),
                            1.0, params, "dirac")
    assert contact is not None and 0.0 < contact < 1.0 / 4 / 8
    assert t[-1] == pytest.approx(contact) and y.shape == (len(t), y.shape[1])
    assert abs(y[-1, 0]) < 1e-6   # on the wall plane X = 0
