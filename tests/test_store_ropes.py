"""The store keeps the K-rope, 3-D push plan: a two-rope row replays from the dataset alone, and
datasets written before the per-rope columns read them as nulls."""

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from clio_reach.config import load_config_text
from clio_reach.fullbody.validate import plan_from_row
from clio_reach.jump.plan_check import check_plan
from clio_reach.sweeps.runner import run_sweep
from clio_reach.jump.simulate import replay_plan
from clio_reach.sweeps.store import COLUMN_NAMES, SCHEMA, load_results

from .conftest import ROOT

ROPE_COLUMNS = ("fub_N", "push_frame", "fr_ropes_N", "winch_energy_ropes_J", "winch_motor_ropes_J",
                "winch_brake_ropes_J", "winch_effort_ropes")


@pytest.fixture(scope="module")
def two_rope_sweep(tmp_path_factory):
    """configs/two-ropes.toml at N = 12 on four targets."""
    text = (ROOT / "configs" / "two-ropes.toml").read_text()
    for old, new in (("n_intervals = 30", "n_intervals = 12"),
                     ("y_m = { start = 0.0, stop = 6.0, step = 1.0 }", "y_m = [3.0, 4.0]"),
                     ("z_m = { start = -12.0, stop = -2.0, step = 1.0 }", "z_m = [-5.0, -4.0]")):
        assert old in text, old
        text = text.replace(old, new)
    cfg = load_config_text(text, "two-ropes-small")
    out = tmp_path_factory.mktemp("two-ropes") / "out"
    run_sweep(cfg, out, jobs=1, progress=False)
    return cfg, out, load_results(out)


def test_two_rope_rows_replay_from_the_store_alone(two_rope_sweep):
    cfg, _, df = two_rope_sweep
    reach = df[df["status"] == "reachable"]
    assert len(reach) >= 2, df[["y_m", "z_m", "status", "reason"]]
    for _, row in reach.iterrows():
        plan = check_plan(plan_from_row(row))
        # N = 12 and the push [0, Tth] of the box pulse: 13 controls per rope
        assert len(plan["fr_ropes_N"]) == 2 and all(len(r) == 13 for r in plan["fr_ropes_N"]), [len(r) for r in plan["fr_ropes_N"]]
        assert list(plan["fr_ropes_N"][0]) == list(plan["fr_N"])
        assert plan["push_frame"] == "surface" and plan["impulse_model"] == "box"
        rep = replay_plan(plan, cfg.scene, cfg.robot)
        assert rep.final_error_m == pytest.approx(row["final_error_m"], abs=1e-9)
        # with the first rope's forces for the second too, the same row does not replay to its target
        one = dict(plan, fr_ropes_N=[plan["fr_N"], plan["fr_N"]])
        assert abs(replay_plan(one, cfg.scene, cfg.robot).final_error_m - row["final_error_m"]) > 1e-3
        # per-rope energies, and their totals in the single-rope columns
        for name, total in (("winch_motor_ropes_J", "winch_motor_J"), ("winch_brake_ropes_J", "winch_brake_J"),
                            ("winch_energy_ropes_J", "winch_energy_J")):
            assert len(row[name]) == 2
            assert float(np.sum(row[name])) == pytest.approx(row[total], rel=1e-9, abs=1e-9), name
        # per-rope efforts; the total is that of the total winch power (not their sum), as replayed
        assert len(row["winch_effort_ropes"]) == 2 and min(row["winch_effort_ropes"]) >= 0.0
        assert np.allclose(row["winch_effort_ropes"], rep.winch_effort_ropes, rtol=1e-9, atol=1e-9)
        assert row["winch_effort"] == pytest.approx(rep.winch_effort, rel=1e-9)
        assert np.allclose(row["winch_motor_ropes_J"], rep.winch_motor_ropes_J, rtol=1e-9, atol=1e-9)
        assert np.isfinite(row["fub_N"])


def test_old_datasets_without_the_rope_columns_read_them_as_nulls(tmp_path, two_rope_sweep):
    """A part file written with the schema before the per-rope columns: they read as nulls, and
    its rows still give plans that check (the single-rope, 2-D push defaults)."""
    _, out, df = two_rope_sweep
    old = tmp_path / "old"
    import shutil

    shutil.copytree(out, old)
    for part in old.rglob("part-*.parquet"):
        t = pq.read_table(part)
        keep = [n for n in t.column_names if n not in ROPE_COLUMNS]
        pq.write_table(t.select(keep).replace_schema_metadata(t.schema.metadata), part)
    back = load_results(old)
    assert list(back.columns) == COLUMN_NAMES and len(back) == len(df)
    for name in ROPE_COLUMNS:
        assert back[name].isna().all(), name
    row = back[back["status"] == "reachable"].iloc[0]
    plan = check_plan(plan_from_row(row))
    assert "fr_ropes_N" not in plan and "fub_N" not in plan


def test_the_schema_types_of_the_rope_columns():
    assert str(SCHEMA.field("fr_ropes_N").type) == "list<item: list<item: double>>"
    assert SCHEMA.field("winch_effort_ropes").type == pa.list_(pa.float64())
    assert SCHEMA.field("fub_N").type == pa.float64() and SCHEMA.field("push_frame").type == pa.string()
