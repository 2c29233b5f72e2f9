"""The robot as data changes nothing for today's robot: one anchor at the origin, Fr_min = 0 and
the 2-D push give the plans stored by the single-rope code (tests/data/single_rope_reference.csv,
made by tests/data/make_single_rope_reference.py with main at 3e9ce64): the same NLP sizes and
iterations, every number to rounding."""

import csv
import sys

import pytest

from .conftest import ROOT

DATA = ROOT / "tests" / "data"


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
        for k in ("status", "n_w", "n_g", "iterations"):
            assert str(n[k]) == r[k], (where, k)
        for k in COLUMNS[9:19]:  # NaN (no replay of a failed plan) stays NaN
            assert float(n[k]) == pytest.approx(float(r[k]), rel=1e-7, abs=1e-9, nan_ok=True), (where, k)
        fr_new = [float(c) for c in n["fr_N"].split(";")]
        fr_ref = [float(c) for c in r["fr_N"].split(";")]
        assert fr_new == pytest.approx(fr_ref, rel=1e-7, abs=1e-7), where
