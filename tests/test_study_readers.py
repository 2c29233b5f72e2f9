"""A study over a field of every kind (robot, leg, anchor, ocp, weights, checks, sweep) is read by
every reader -- pandas, pyarrow.dataset, load_study and DuckDB -- with the study's value as a
float64 column that clashes with no dataset column; a study stored before (Hive folders, the
value not in the files) is still read and resumed in place."""

import duckdb
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pytest

import clio_reach
from clio_reach.config import load_config_text
from clio_reach.config.study import TAKEN_COLUMNS
from clio_reach.sweeps.dataset import COLUMN_NAMES, WARM_NAMES
from clio_reach.sweeps.runner import run_sweep
from clio_reach.sweeps.study import STUDY_FILE, load_study, study_root_metadata, write_study_root

BASE = """
name = "readers"
{robot}
[ocp]
n_intervals = 12
transcription = "shooting"
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
[sweep.grid]
x_m = [0.754]
y_m = [0.0]
z_m = [-12.0]
[sweep.study]
parameter = "{parameter}"
values = {values}
"""
ANCHOR = "[[robot.anchors]]\nposition_m = [0.0, 0.0, 0.0]\nfr_max_N = 200.0"

KINDS = [  # (kind, parameter, values, robot table, the column)
    ("robot", "robot.mass_kg", [5.0, 6.0], "", "study_mass_kg"),
    ("leg", "robot.leg.fu_max_N", [500.0, 600.0], "", "leg_fu_max_N"),
    ("anchor", "robot.anchors[0].fr_max_N", [150.0, 200.0], ANCHOR, "anchors_0_fr_max_N"),
    ("ocp", "ocp.n_intervals", [10, 12], "", "n_intervals"),
    ("weights", "weights.w_t", [0.5, 1.0], "", "w_t"),
    ("checks", "checks.verify_tol_m", [0.01, 0.02], "", "verify_tol_m"),
    ("sweep", "sweep.retry_miss_m", [0.1, 0.15], "", "retry_miss_m"),
]


def test_no_study_column_can_take_a_dataset_column_name():
    assert set(TAKEN_COLUMNS) == set(COLUMN_NAMES) | set(WARM_NAMES)
    cfg = load_config_text(BASE.format(robot="", parameter="robot.tth_s", values="[0.02, 0.025]"))
    assert cfg.study.column == "study_tth_s"
    from clio_reach.errors import InputError

    with pytest.raises(InputError) as e:
        load_config_text(BASE.format(robot="", parameter="robot.mass_kg", values="[5.0]")
                         + 'name = "mass_kg"\n')
    assert e.value.field == "sweep.study.name" and "mass_kg" in str(e.value)


@pytest.mark.parametrize("kind, parameter, values, robot, column", KINDS, ids=[k[0] for k in KINDS])
def test_a_study_over_a_field_of_every_kind_is_a_number_in_every_reader(tmp_path, kind, parameter, values, robot,
                                                                         column):
    cfg = tmp_path / f"{kind}.toml"
    cfg.write_text(BASE.format(robot=robot, parameter=parameter, values=values))
    out = tmp_path / "study"
    rep = clio_reach.sweep(cfg, out, jobs=1)
    assert rep.column == column and rep.no_result is None
    want = sorted(float(v) for v in values)
    # 1. the supported reader
    df = load_study(out)
    assert df[column].dtype == np.float64 and sorted(set(df[column])) == want
    n = len(df)
    # 2. pandas, no type given
    pdf = pd.read_parquet(out)
    assert pdf[column].dtype == np.float64 and sorted(set(pdf[column])) == want and len(pdf) == n
    # 3. pyarrow.dataset, Hive partitioning asked for: nothing to clash with
    t = ds.dataset(out, partitioning="hive").to_table()
    assert t.schema.field(column).type == pa.float64() and t.num_rows == n
    assert sorted(set(t.column(column).to_pylist())) == want
    # 4. DuckDB, Hive partitioning asked for, no type given
    q = duckdb.sql(f"select typeof({column}), {column}, count(*) from read_parquet('{out}/**/*.parquet', "
                   "hive_partitioning=true) group by all order by 2").fetchall()
    assert [(r[0], r[1]) for r in q] == [("DOUBLE", v) for v in want] and sum(r[2] for r in q) == n
    if kind == "robot":  # the data column stays the model's
        assert sorted(set(pdf["mass_kg"])) == want


def test_a_study_stored_in_hive_folders_is_still_read_and_resumed_in_place(tmp_path):
    cfg_file = tmp_path / "old.toml"
    cfg_file.write_text(BASE.format(robot="", parameter="robot.fr_max_N", values="[150.0, 200.0]"))
    from clio_reach.config import load_config

    cfg = load_config(cfg_file)
    out = tmp_path / "study"
    folders = [f"fr_max_N={v!r}" for v in cfg.study.values]  # how clio-reach stored a study before
    for (v, vcfg), f in zip(cfg.study.variants, folders):
        run_sweep(vcfg, out / f, jobs=1, progress=False)
    write_study_root(out, study_root_metadata(cfg, folders))
    df = load_study(out)
    assert sorted(set(df["fr_max_N"])) == [150.0, 200.0] and len(df) == 2
    rep = clio_reach.sweep(cfg_file, out, jobs=1)  # resumed in its Hive folders: nothing planned again
    assert [o.name for _, o, _ in rep.sweeps] == folders
    assert sum(m.solved_now for _, _, s in rep.sweeps for m in s.per_mu) == 0
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == folders
    assert (out / STUDY_FILE).is_file() and len(load_study(out)) == 2
