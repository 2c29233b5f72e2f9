"""The one orchestration entry (clio_reach.sweeps.run.run): ``clio-reach sweep`` and
``clio_reach.sweep`` run a study, --grow and --refine alike and write the same rows; a run in
which no target got a result exits 1."""

from pathlib import Path

import numpy as np
import pandas as pd
from click.testing import CliRunner

import clio_reach
from clio_reach.cli import main
from clio_reach.sweeps.study import load_study

# a study of 2 values on a 2 x 2 wall grid (Y = 2 m out of reach), grown by at most one line (only Z
# may grow: to -11 m)
# and refined once: every step of a run, small
STUDY = """
name = "run-study"
[ocp]
n_intervals = 12
transcription = "shooting"
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
[sweep.grid]
x_m = [0.754]
y_m = [0.0, 2.0]
z_m = [-12.0, -13.0]
[sweep.grow]
enabled = false
y_m = [-2.0, 2.0]
z_m = [-13.0, -11.0]
max_layers = 1
[sweep.study]
parameter = "robot.fr_max_N"
values = [150.0, 200.0]
"""

# what decides a row (not the machine's time, nor the versions)
SAME = ["mu", "x_m", "y_m", "z_m", "status", "reason", "solver_status", "iterations", "attempts", "warm_start",
        "plan_source", "miss_source", "refine_level", "mirrored", "config_hash"]
CLOSE = ["tf_s", "fun_N", "fut_N", "kf_J", "final_error_m", "miss_distance_m"]


def _rows(out: Path) -> pd.DataFrame:
    df = load_study(out)
    return df.sort_values(["fr_max_N", "mu", "x_m", "y_m", "z_m", "refine_level"]).reset_index(drop=True)


def test_the_api_and_the_cli_run_a_study_grown_and_refined_into_the_same_rows(tmp_path):
    cfg = tmp_path / "run-study.toml"
    cfg.write_text(STUDY)
    api_out, cli_out = tmp_path / "api", tmp_path / "cli"
    rep = clio_reach.sweep(cfg, api_out, jobs=1, refine=1, grow=True)
    assert rep.column == "fr_max_N" and len(rep.sweeps) == 2 and len(rep.grows) == 2 and rep.no_result is None
    assert all(r.refine for _, _, r in rep.sweeps)  # refined, each value
    r = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(cli_out), "--jobs", "1", "--grow",
                                  "--refine", "1", "--no-progress"])
    assert r.exit_code == 0, r.output
    a, c = _rows(api_out), _rows(cli_out)
    assert len(a) == len(c) and len(a) > 2 * 6  # the grid grew (Z to -11 m) at both values
    assert set(np.round(a["z_m"], 6)) >= {-11.0, -12.0, -13.0}
    assert (a["refine_level"].fillna(0) > 0).any()  # and the frontier was refined
    pd.testing.assert_frame_equal(a[SAME], c[SAME])
    np.testing.assert_allclose(a[CLOSE].to_numpy(float), c[CLOSE].to_numpy(float), rtol=1e-9, atol=1e-12)
    # the CLI's dataset resumed by the API: no grid target planned again
    again = clio_reach.sweep(cfg, cli_out, jobs=1)
    assert sum(m.solved_now for _, _, s in again.sweeps for m in s.per_mu) == 0


ONE = """
name = "one"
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
"""


def test_a_sweep_in_which_no_target_got_a_result_exits_1(tmp_path, monkeypatch):
    cfg = tmp_path / "one.toml"
    cfg.write_text(ONE)
    monkeypatch.setenv("CLIO_REACH_FAULT", "raise@any:0.754,0,-12")
    r = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(tmp_path / "d"), "--jobs", "1",
                                  "--no-progress"])
    assert r.exit_code == 1, r.output
    assert "got a result" in r.output
    rep = clio_reach.sweep(cfg, tmp_path / "api", jobs=1)
    assert rep.no_result and "got a result" in rep.no_result
    monkeypatch.delenv("CLIO_REACH_FAULT")
    ok = clio_reach.sweep(cfg, tmp_path / "api", jobs=1)  # resumed: the error row re-planned
    assert ok.no_result is None and ok.per_mu[0].solved_now == 1


def test_sweep_without_config_says_which_file_it_uses(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(main, ["sweep", "--jobs", "1"])
    assert r.exit_code == 2
    assert "no --config given: using configs/paper.toml" in r.output
    assert "--config" in r.output.splitlines()[-1] and "Traceback" not in r.output
