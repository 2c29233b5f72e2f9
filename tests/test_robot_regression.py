"""The robot as data changes nothing for today's robot: one anchor at the origin, Fr_min = 0 and
the 2-D push give the plans stored by the single-rope code (tests/data/single_rope_reference.csv,
made by tests/data/make_single_rope_reference.py with main at 3e9ce64): the same NLP sizes and
iterations, every number to rounding (the replay's to the accuracy of the stored scipy replay);
a row that no start solves, its status, NLP size and iterations within 5 % (FAILED_ITERATIONS);
a gaussian row its status only (its push has its own control interval since issue 33).
Three gaussian rows that no start solves (status failed) carry the iteration counts of the
corrected push window (jump/simulate.rollout, h-replay): their "wind in" starts are rolled out
without the push at the first RK45 stage after its end (963 -> 1051, 996 -> 863, 845 -> 951)."""

import csv
import sys

import pytest

from clio_reach.jump.ocp import PUSH_STAGE_PULSES

from .conftest import ROOT

DATA = ROOT / "tests" / "data"


# the replay's figures, stored from scipy's RK45 replay at 3e9ce64 and now replayed by the compiled
# RK4 (clio_reach.jump.fast_replay): equal to the accuracy of scipy's replay, whose winch energies
# integrate the kinks of max(0, +-Fr l_dot) to ~1e-4 J (the compiled replay's are exact to 1e-6 J);
# the dirac plans land within 4.3e-9 m of the stored replay's point; the gaussian ones moved by up to
# 2.8e-6 m: the stored replay also pushed at the first RK45 stage after the push's end (e.g.
# 1.652e-5 m from the target, now 1.5018e-5 m, as scipy itself at rtol 1e-12 has it)
REPLAYED = {"kf_J": (1e-6, 1e-6), "winch_energy_J": (0.0, 2e-3), "winch_motor_J": (0.0, 2e-3),
            "winch_brake_J": (0.0, 2e-3), "winch_effort": (1e-5, 1e-3), "final_error_m": (0.0, 5e-6)}


# The failed rows' iterations are the sum of every start's solve, none of which converges: where
# each ends depends on the last bits of the arithmetic, i.e. on the CPU that runs MUMPS and BLAS.
# On the AMD EPYC host of 2026-12-22 they were 1098, 1328 and 1116 against the stored 1084, 1334
# and 1151 (made on an Intel host), and the unconverged plan they keep was another one (tf 3.46
# against 4.09 s); every verified row took the stored iterations and plan exactly.  So a failed
# row is checked by its status, its NLP's size and its iterations within this share.
FAILED_ITERATIONS = 0.05


def test_single_rope_plans_are_the_stored_ones():
    sys.path.insert(0, str(DATA))
    try:
        from make_single_rope_reference import COLUMNS, TARGETS, rows
    finally:
        sys.path.remove(str(DATA))
    with open(DATA / "single_rope_reference.csv", newline="") as fh:
        ref = list(csv.DictReader(fh))
    # four of the six targets (three reachable, one not) keep the test short
    targets = TARGETS[0:4]
    ref = [r for r in ref if (float(r["x_m"]), float(r["y_m"]), float(r["z_m"])) in targets]
    new = list(rows(targets))
    assert len(new) == len(ref) == 12
    for r, n in zip(ref, new):
        where = (r["transcription"], r["impulse_model"], r["x_m"], r["y_m"], r["z_m"])
        if r["impulse_model"] in PUSH_STAGE_PULSES:
            # since issue 33 the gaussian push [0, Tth] is a control interval of its own: another
            # NLP (N + 1 controls), other plans; the same targets are reached
            assert n["status"] == r["status"], where
            continue
        for k in ("status", "n_w", "n_g"):
            assert str(n[k]) == r[k], (where, k)
        if r["status"] == "failed":  # solves that never converge: see FAILED_ITERATIONS
            assert int(n["iterations"]) == pytest.approx(int(r["iterations"]), rel=FAILED_ITERATIONS), where
            continue
        assert str(n["iterations"]) == r["iterations"], where
        for k in COLUMNS[9:19]:  # NaN (no replay of a failed plan) stays NaN
            rel, tol = REPLAYED.get(k, (1e-7, 1e-9))
            assert float(n[k]) == pytest.approx(float(r[k]), rel=rel, abs=tol, nan_ok=True), (where, k)
        fr_new = [float(c) for c in n["fr_N"].split(";")]
        fr_ref = [float(c) for c in r["fr_N"].split(";")]
        assert fr_new == pytest.approx(fr_ref, rel=1e-7, abs=1e-7), where
