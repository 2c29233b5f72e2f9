"""Studies over any config field ([sweep.study], clio_reach.sweeps.study): validation, the variant
configs, one dataset per value with the value as a column every reader sees, resume, seeding
from the nearest value and the summary of one row per value."""

import tomllib

import numpy as np
import pytest

from clio_reach.config import load_config, load_config_text
from clio_reach.errors import InputError
from clio_reach.sweeps.study import load_study, run_study, summarise_study, to_toml, variant_configs

from .conftest import ROOT
from .test_robot_config import JUMP, TWO as TWO_ANCHORS

TINY = """
name = "tiny-study"
[ocp]
n_intervals = 12
transcription = "shooting"
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
[sweep.grid]
x_m = [0.754]
y_m = [0.0, 0.5]
z_m = [-12.0, -13.0]
[sweep.study]
parameter = "robot.fr_max_N"
values = [150.0, 200.0]
"""

TWO = "[robot]" + TWO_ANCHORS + JUMP + """
[sweep]
mu = [0.8]
[sweep.grid]
x_m = [0.24]
y_m = [3.0]
z_m = [-4.0]
"""


def test_a_study_of_the_anchor_y_and_of_the_ropes_makes_one_config_per_value():
    cfg = load_config_text(TWO + '[sweep.study]\nparameter = "robot.anchors[1].position_m[1]"\n'
                           'values = [2.0, 4.0]\nname = "anchor_spacing_m"\n')
    (v0, c0), (v1, c1) = variant_configs(cfg)
    assert (v0, v1) == (2.0, 4.0) and cfg.study.column == "anchor_spacing_m"
    assert [a.position_m for a in c1.robot.ropes] == [(0.0, 0.0, 0.0), (0.0, 4.0, 0.0)]
    assert c0.result_hash() != c1.result_hash() and c0.study is None
    # the workers parse the variant's own text: it gives the same config
    assert load_config_text(c1.source_text, cfg.name).result_hash() == c1.result_hash()
    ropes = load_config_text(TWO + '[sweep.study]\nparameter = "ropes"\nvalues = [1, 2]\n')
    assert [len(c.robot.ropes) for _, c in variant_configs(ropes)] == [1, 2]


def test_to_toml_round_trips_the_shipped_configs():
    for path in ("two-ropes.toml", "friction-study.toml", "anchor-spacing.toml"):
        data = tomllib.loads((ROOT / "configs" / path).read_text())
        assert tomllib.loads(to_toml(data)) == data


def test_friction_study_is_no_study_and_keeps_its_hash():
    cfg = load_config(ROOT / "configs" / "friction-study.toml")
    assert cfg.study is None and len(cfg.sweep.mu) == 8


@pytest.mark.parametrize("study, field, allowed", [
    ('parameter = "robot.mass"\nvalues = [1.0]', "sweep.study.values[0]", "robot.mass"),
    ('parameter = "robot.mass_kg"\nvalues = [5.0, -1.0]', "sweep.study.values[1]", "robot.mass_kg"),
    ('parameter = "sweep.mu"\nvalues = [0.5]', "sweep.study.parameter", "robot.leg.fu_max_N"),
    ('parameter = "robot.fr_max_N"\nvalues = []', "sweep.study.values", "1 to 100"),
    ('parameter = "robot.fr_max_N"\nvalues = [1.0, 1.0]', "sweep.study.values", "distinct"),
    ('parameter = "robot.fr_max_N"\nvalues = ["a"]', "sweep.study.values[0]", "finite number"),
    ('parameter = "robot.fr_max_N"\nvalues = [100.0]\nname = "mu"', "sweep.study.name", "column name"),
    ('parameter = "robot.fr_max_N"\nvalue = [100.0]', "sweep.study.value", "parameter, values"),
    ('parameter = "ropes"\nvalues = [1]', "sweep.study.parameter", "[[robot.anchors]]"),
    ('parameter = "jump.p0_m[7]"\nvalues = [1.0]', "sweep.study.parameter", "not in it"),
])
def test_bad_studies_name_the_field_the_value_and_what_is_allowed(study, field, allowed):
    base = TINY.split("[sweep.study]")[0]
    with pytest.raises(InputError) as e:
        load_config_text(base + "[sweep.study]\n" + study + "\n")
    assert e.value.field == field and allowed in str(e.value)


def test_bad_study_on_the_command_line_exits_2_with_one_line(tmp_path):
    from click.testing import CliRunner

    from clio_reach.cli import main

    p = tmp_path / "bad.toml"
    p.write_text(TINY.replace("values = [150.0, 200.0]", "values = [150.0, 1e9]"))
    r = CliRunner().invoke(main, ["sweep", "--config", str(p), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "sweep.study.values[1]" in r.output and "robot.fr_max_N" in r.output
    assert "Traceback" not in r.output and not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory):
    d = tmp_path_factory.mktemp("study")
    cfg = load_config_text(TINY, "tiny")
    out = d / "tiny"
    reports = run_study(cfg, out, echo=lambda s: None, jobs=1, progress=False)
    return cfg, out, reports


def test_each_value_is_a_dataset_and_the_value_a_column_of_every_reader(tiny_study):
    import duckdb
    import pandas as pd
    import pyarrow as pa
    import pyarrow.dataset as ds

    cfg, out, _ = tiny_study
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["fr_max_N_150.0", "fr_max_N_200.0"]
    df = load_study(out)
    assert df["fr_max_N"].dtype == np.float64 and sorted(set(df["fr_max_N"])) == [150.0, 200.0]
    assert len(df) == 2 * 6  # 2 values x (4 targets + the 2 mirrored at Y = -0.5)
    pdf = pd.read_parquet(out)
    assert sorted(set(pdf["fr_max_N"].astype(float))) == [150.0, 200.0] and len(pdf) == len(df)
    assert pdf["fr_max_N"].dtype == np.float64  # a column of the files: no type to give
    t = ds.dataset(out, partitioning="hive").to_table(columns=["fr_max_N", "mu", "status"])
    assert t.schema.field("fr_max_N").type == pa.float64() and t.num_rows == len(df)
    q = duckdb.sql(f"select fr_max_N, count(*) n from read_parquet('{out}/**/*.parquet', "
                   "hive_partitioning=true) group by 1 order by 1").fetchall()
    assert q == [(150.0, 6), (200.0, 6)]


def test_the_second_value_is_seeded_from_the_first(tiny_study):
    cfg, out, _ = tiny_study
    df = load_study(out)
    reach = df[(df["status"] == "reachable") & ~df["mirrored"].astype(bool)]
    first = reach[reach["fr_max_N"] == 150.0]
    second = reach[reach["fr_max_N"] == 200.0]
    assert len(first) >= 1 and len(second) >= 1
    assert not first["warm_start"].str.startswith("mu_seed").any()
    assert second["warm_start"].str.startswith("mu_seed").any()


def test_a_study_resumes_and_its_summary_has_one_row_per_value(tiny_study):
    cfg, out, _ = tiny_study
    again = run_study(cfg, out, echo=lambda s: None, jobs=1, progress=False)
    assert [sum(r.solved_now for r in rep.per_mu) for _, rep in again] == [0, 0]
    s = summarise_study(load_study(out), "fr_max_N")
    assert list(s["fr_max_N"]) == [150.0, 200.0] and list(s["targets"]) == [6, 6]
    # the wall area: the reachable (Y, Z) cells, each 0.5 m (Y) x 1 m (Z) on this grid
    df = load_study(out)
    for v, area in zip(s["fr_max_N"], s["reachable_wall_area_m2"]):
        r = df[(df["fr_max_N"] == v) & (df["status"] == "reachable")]
        assert len(r) >= 1 and area == pytest.approx(0.5 * len(set(zip(r["y_m"], r["z_m"]))))


def test_the_study_figure_shows_the_area_per_value_with_units_and_the_reference():
    import pandas as pd

    from clio_reach.report.plot_study_area import AREA_LABEL, plot_study_area

    spacing = [2.0, 3.0, 4.0, 5.0, 6.0]
    table = pd.DataFrame({"anchor_spacing_m": spacing, "mu": 0.8, "reachable_wall_area_m2": [30.0, 41, 50, 55, 52]})
    ref = pd.DataFrame({"mu": [0.8], "reachable_wall_area_m2": [22.0]})
    ax = plot_study_area(table, "anchor_spacing_m", ref, "single rope").axes[0]
    assert ax.get_xlabel() == "anchor spacing (second anchor's Y) [m]" and ax.get_ylabel() == AREA_LABEL
    (line,) = [ln for ln in ax.get_lines() if ln.get_gid() == "study_mu_0.8"]
    assert list(line.get_xdata()) == spacing and list(line.get_ydata()) == [30.0, 41, 50, 55, 52]
    (refl,) = [ln for ln in ax.get_lines() if ln.get_gid() == "reference_mu_0.8"]
    assert list(refl.get_ydata()) == [22.0, 22.0] and "single rope" in refl.get_label()


def test_plot_study_writes_the_figure_and_its_table(tiny_study, tmp_path):
    from click.testing import CliRunner

    from clio_reach.cli import main

    _, out, _ = tiny_study
    fig = tmp_path / "study.png"
    r = CliRunner().invoke(main, ["plot", "study", str(out), "--reference", str(out / "fr_max_N_150.0"),
                                  "--reference-label", "Fr,max = 150 N", "-o", str(fig)])
    assert r.exit_code == 0, r.output
    lines = (tmp_path / "study.csv").read_text().splitlines()
    assert lines[0].startswith("case,fr_max_N,mu,targets") and len(lines) == 1 + 1 + 2
    assert lines[1].startswith("Fr,max = 150 N") or lines[1].startswith('"Fr,max = 150 N"')
    assert "| case |" in (tmp_path / "study.md").read_text() and fig.stat().st_size > 0


def test_the_nightly_of_a_study_reports_and_compares_each_value(tiny_study, tmp_path):
    from click.testing import CliRunner

    from clio_reach.cli.nightly import nightly

    _, out, _ = tiny_study
    reports = tmp_path / "nightly"
    for date in ("2026-12-15", "2026-12-16"):
        r = CliRunner().invoke(nightly, ["--results", str(out), "--reports", str(reports), "--date", date,
                                         "--no-figures"])
        assert r.exit_code == 0, r.output
    assert sorted(p.name for p in reports.iterdir()) == ["fr_max_N_150.0", "fr_max_N_200.0"]
    for v in ("fr_max_N_150.0", "fr_max_N_200.0"):
        assert (reports / v / "2026-12-16" / "targets.csv").is_file()
    assert r.output.count("since 2026-12-15: 0 lost") == 2 and "fr_max_N_200.0:" in r.output


def test_sweep_mu_overrides_the_mu_of_every_study_value(tmp_path):
    from click.testing import CliRunner

    from clio_reach.cli import main

    p = tmp_path / "tiny.toml"
    p.write_text(TINY.replace("y_m = [0.0, 0.5]\nz_m = [-12.0, -13.0]", "y_m = [0.0]\nz_m = [-12.0]"))
    r = CliRunner().invoke(main, ["sweep", "--config", str(p), "--mu", "0.9", "--jobs", "1", "--out",
                                  str(tmp_path / "o"), "--quiet"])
    assert r.exit_code == 0, r.output
    df = load_study(tmp_path / "o")
    assert sorted(set(df["fr_max_N"])) == [150.0, 200.0] and set(df["mu"]) == {0.9}


def test_the_study_figure_draws_the_quantity_asked_for_and_defaults_by_the_grid():
    import pandas as pd

    from clio_reach.report.plot_study_area import QUANTITIES, default_quantity, plot_study_area

    table = pd.DataFrame({"fr_max_N": [100.0, 200.0], "mu": 0.7, "reachable": [3, 5],
                          "reachable_area_m2": [1.0, 2.0], "reachable_wall_area_m2": [4.0, 6.0],
                          "reachable_volume_m3": [0.5, 0.75], "median_winch_energy_J": [80.0, 60.0]})
    for name, (col, label, _) in QUANTITIES.items():
        ax = plot_study_area(table, "fr_max_N", quantity=name).axes[0]
        (line,) = [ln for ln in ax.get_lines() if ln.get_gid() == "study_mu_0.7"]
        assert list(line.get_ydata()) == list(table[col]) and ax.get_ylabel() == label
    with pytest.raises(Exception, match="--quantity"):
        plot_study_area(table, "fr_max_N", quantity="median")

    def rows(xs, ys, zs):
        return pd.DataFrame([dict(fr_max_N=v, mu=0.7, x_m=x, y_m=y, z_m=z, mirrored=False)
                             for v in (100.0, 200.0) for x in xs for y in ys for z in zs])

    assert default_quantity(rows([0.24], [0.0, 1.0], [-6.0, -8.0]), "fr_max_N") == "wall-area"  # one X: a wall
    assert default_quantity(rows([0.75, 1.5], [0.0, 1.0], [-14.0]), "fr_max_N") == "area"       # one height
    assert default_quantity(rows([0.75, 1.5], [0.0, 1.0], [-14.0, -18.0]), "fr_max_N") == "volume"
