"""Growing the grid until the reachable region closes (clio_reach.sweeps.grow, ``sweep --grow``):
a cut region grows and closes, a face stops at a named limit, a re-run plans nothing, a dataset
of the old hash (grid included) resumes and grows, the summary's areas on the union grid,
surface grids and studies."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from clio_reach.cli import main
from clio_reach.config import load_config, load_config_text
from clio_reach.errors import InputError
from clio_reach.sweeps.grid_edges import edge_warning, touched_faces
from clio_reach.sweeps.grow import GrowSettings, format_grow_report, grow_sweep, parse_grow
from clio_reach.sweeps.runner import run_sweep
from clio_reach.sweeps.store import dataset_metadata, load_results, resolve_config_hash
from clio_reach.sweeps.summary import summarise

# X = 0.377, 0.754 m at Z = -12 m: at mu = 0.7 the region reaches |Y| = 1 m and closes before
# 1.5 m (N = 12); both Y lines given (0, 0.5) are reachable, so Y is cut at first.  X may not
# grow beyond the lines given (sweep.grow.x_m), the wall stops it below.
LINE = """
name = "grow-line"
[ocp]
n_intervals = 12
transcription = "shooting"
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
{grid}
[sweep.grow]
x_m = [0.377, 0.754]
{grow}
"""
BOX = """[sweep.grid]
x_m = [0.377, 0.754]
y_m = [0.0, 0.5]
z_m = [-12.0]"""


def _config(tmp_path, grid=BOX, grow="", name="line.toml"):
    p = tmp_path / name
    p.write_text(LINE.format(grid=grid, grow=grow))
    return load_config(p)


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """The 2 x 2 line grid swept once (kept: tests copy it)."""
    d = tmp_path_factory.mktemp("grow")
    cfg = _config(d)
    run_sweep(cfg, d / "base", jobs=1, progress=False)
    return cfg, d / "base"


@pytest.fixture(scope="module")
def grown(base, tmp_path_factory):
    cfg, src = base
    out = tmp_path_factory.mktemp("grown") / "ds"
    shutil.copytree(src, out)
    rep = grow_sweep(cfg, out, jobs=1, progress=False)
    return cfg, out, rep


def _files(out):
    return sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file() and "lock" not in p.name)


def test_a_cut_region_grows_until_it_closes(base, grown):
    cfg, src, = base
    before = load_results(src)
    assert {f.name for f in touched_faces(before)[0.7]} >= {"y_max"}  # cut at Y = 0.5 m
    _, out, rep = grown
    df = load_results(out)
    # one line per round along Y at the grid's spacing, until the last line holds no reachable target
    assert [r.added for r in rep.rounds] == [{"y_max": 1.0}, {"y_max": 1.5}]
    assert sorted(set(df["y_m"].abs())) == [0.0, 0.5, 1.0, 1.5]
    reach = df[df["status"] == "reachable"]
    assert reach["y_m"].abs().max() == 1.0 and (df["y_m"].abs() == 1.5).sum() == 4  # 2 X x 2 sides
    # the grid stays a box: every X at every Y, both halves (mirrored), one row each
    assert len(df) == 2 * 7 and not df.duplicated(["mu", "x_m", "y_m", "z_m"]).any()
    # Y closes; X stays cut, stopped by named limits, and the edge warning says only X
    assert set(rep.stopped) <= {"x_min", "x_max"} and "y_max" not in rep.stopped
    assert all(w.startswith(("max extent", "wall")) for w in rep.stopped.values())
    assert not {f.name for f in touched_faces(df)[0.7]} & {"y_min", "y_max"}
    line = edge_warning(df)
    assert line is None or "Y =" not in line
    assert rep.planned == 4 and rep.solves >= rep.planned


def test_a_rerun_plans_nothing_and_rewrites_no_file(grown):
    cfg, out, _ = grown
    files, rows = _files(out), load_results(out)
    rep = grow_sweep(cfg, out, jobs=1, progress=False)
    assert rep.rounds == [] and rep.planned == 0
    again = run_sweep(with_grown_grid(cfg, out), out, jobs=1, progress=False)  # the grown grid resumes
    assert sum(r.solved_now for r in again.per_mu) == 0
    assert _files(out) == files
    a, b = (d.set_index(["mu", "x_m", "y_m", "z_m"]).sort_index() for d in (rows, load_results(out)))
    assert (a["solve_time_s"] == b["solve_time_s"]).all() and (a["status"] == b["status"]).all()


def test_a_lost_grown_target_is_planned_by_the_next_run_on_the_grid_grown_so_far(grown, tmp_path):
    """A grown target stored as `timeout` (or a round cut short, which leaves its lines in the
    stored rows, so that its faces count as grown): the next grow adds no line (every face is
    closed or stopped) but plans it in one round on the grid grown so far; a run after that
    plans nothing.  (It was never planned again: the grow stopped at once.)"""
    from clio_reach.sweeps.grid_chains import mirrored_row
    from clio_reach.sweeps.runner import _lost_row
    from clio_reach.sweeps.store import SweepStore

    cfg, src, _ = grown
    out = tmp_path / "ds"
    shutil.copytree(src, out)
    store = SweepStore(out, resolve_config_hash(out, cfg), cfg.source_text, cfg.name)
    row = _lost_row(cfg, np.array([0.377, 1.0, -12.0]), 0.7, "timeout", "time limit: a test")
    with store.lock():
        store.append([row, mirrored_row(row)], on_existing="replace")
    before = load_results(out)
    assert (before["status"] == "timeout").sum() == 2
    rep = grow_sweep(cfg, out, jobs=1, progress=False)
    assert [r.added for r in rep.rounds] == [{}] and rep.planned == 1
    assert "no new line" in format_grow_report(rep).splitlines()[0]
    after = load_results(out)
    assert len(after) == len(before) and not (after["status"] == "timeout").any()
    assert grow_sweep(cfg, out, jobs=1, progress=False).rounds == []


def with_grown_grid(cfg, out):
    from clio_reach.sweeps.grow import union_axes, with_axes

    return with_axes(cfg, union_axes(cfg, load_results(out)))


def test_the_summary_counts_the_cells_of_the_union_grid(base, grown):
    _, src = base
    _, out, _ = grown
    df = load_results(out)
    s = summarise(df).iloc[0]
    reach = df[df["status"] == "reachable"]
    cells = set(zip(reach["x_m"], reach["y_m"]))
    # the union grid is uniform: every cell 0.377 m (X) x 0.5 m (Y)
    assert s["reachable_cells"] == len(cells)
    assert s["reachable_area_m2"] == pytest.approx(0.377 * 0.5 * len(cells))
    assert s["reachable_area_m2"] > summarise(load_results(src)).iloc[0]["reachable_area_m2"]
    assert "y_max" not in s["grid_faces_cut"]


def test_a_face_stops_at_the_configured_extent(base, tmp_path):
    _, src = base
    cfg = _config(tmp_path, grow="y_m = [-1.0, 1.0]")
    out = tmp_path / "ds"
    shutil.copytree(src, out)
    rep = grow_sweep(cfg, out, jobs=1, progress=False)
    assert [r.added for r in rep.rounds] == [{"y_max": 1.0}]
    assert rep.stopped["y_max"].startswith("max extent (sweep.grow.y_m = [-1, 1] m")
    assert "y_max stopped by max extent" in format_grow_report(rep)


def test_limits_of_the_wall_the_anchor_and_max_layers():
    from clio_reach.sweeps.grow import face_limit

    cfg = load_config_text(LINE.format(grid=BOX, grow=""), "line")
    axes = {"x": [0.377, 0.754], "y": [0.0, 0.5], "z": [-2.0, -1.0]}
    s = GrowSettings()
    assert face_limit(cfg, s, "x_min", 0.0, axes, 0).startswith("wall (X = 0 m")
    assert face_limit(cfg, s, "z_max", 0.0, axes, 0).startswith("anchor (Z = 0 m")
    assert face_limit(cfg, s, "z_max", -0.5, axes, 0) is None
    assert face_limit(cfg, GrowSettings(max_layers=2), "z_min", -3.0, axes, 2).startswith("max layers")
    assert face_limit(cfg, cfg.sweep.grow, "x_max", 1.131, axes, 0).startswith("max extent (sweep.grow.x_m")
    assert face_limit(cfg, s, "x_max", 1.131, axes, 0) is None
    assert face_limit(cfg, s, "y_max", 1.0, {**axes, "y": [0.0]}, 0).startswith("a single grid line")


def test_bad_grow_settings_name_the_field():
    assert parse_grow(None) is None and parse_grow(True) == GrowSettings()
    assert parse_grow({"enabled": False, "z_m": [-40, -1]}) == GrowSettings(enabled=False, z_m=(-40.0, -1.0))
    for value, field in (({"max_layers": 0}, "sweep.grow.max_layers"), ({"z_m": [1]}, "sweep.grow.z_m"),
                         ({"z_m": [0, -1]}, "sweep.grow.z_m"), ({"layers": 3}, "sweep.grow.layers"),
                         ("yes", "sweep.grow"), ({"enabled": 1}, "sweep.grow.enabled")):
        with pytest.raises(InputError) as e:
            parse_grow(value)
        assert e.value.field == field


def test_the_grid_is_not_in_the_result_hash_but_in_the_legacy_one(tmp_path):
    a = _config(tmp_path)
    b = _config(tmp_path, grid=BOX.replace("[0.0, 0.5]", "[0.0, 0.5, 1.0]"), name="b.toml")
    assert a.result_hash() == b.result_hash() and a.legacy_result_hash() != b.legacy_result_hash()
    c = _config(tmp_path, grid=BOX.replace("[-12.0]", "[-12.0]\n[checks]\nverify_tol_m = 0.02"), name="c.toml")
    assert c.result_hash() != a.result_hash()  # the model still is


def test_a_dataset_of_the_old_hash_resumes_and_grows_without_recomputing(base, tmp_path, monkeypatch):
    from clio_reach.config import Config
    from clio_reach.report.nightly import dataset_flag as _dataset_flag

    cfg, _ = base
    old = tmp_path / "old"
    with monkeypatch.context() as m:  # clio-reach before the grid left the hash
        m.setattr(Config, "result_hash", Config.legacy_result_hash)
        run_sweep(cfg, old, jobs=1, progress=False)
    legacy = cfg.legacy_result_hash()
    assert dataset_metadata(old)["config_hash"] == legacy != cfg.result_hash()
    assert resolve_config_hash(old, cfg) == legacy and _dataset_flag(old, cfg) == "--resume"
    again = run_sweep(cfg, old, jobs=1, progress=False)
    assert sum(r.solved_now for r in again.per_mu) == 0
    rep = grow_sweep(cfg, old, jobs=1, progress=False, settings=GrowSettings(x_m=(0.377, 0.754), max_layers=1))
    assert [r.added for r in rep.rounds] == [{"y_max": 1.0}] and rep.planned == 2
    df = load_results(old, columns=["status", "config_hash"])
    assert set(df["config_hash"]) == {legacy} and len(df) == 2 * 5
    # the grown grid (another legacy hash) still finds the dataset through its stored config
    assert resolve_config_hash(old, with_grown_grid(cfg, old)) == legacy
    assert grow_sweep(cfg, old, jobs=1, progress=False,
                      settings=GrowSettings(x_m=(0.377, 0.754), max_layers=1)).planned == 0


SURFACE = """[sweep.surface_grid]
y_m = [0.0, 0.5]
z_m = [-12.0]
standoff_m = 0.377"""


def test_a_surface_grid_grows_along_the_surface(tmp_path):
    cfg = _config(tmp_path, grid=SURFACE, grow="max_layers = 1")
    out = tmp_path / "surf"
    run_sweep(cfg, out, jobs=1, progress=False)
    import clio_reach

    rep = clio_reach.grow(cfg, out, jobs=1)  # the API: sweep.grow of the config (max_layers = 1)
    df = load_results(out)
    assert [r.added for r in rep.rounds] == [{"y_max": 1.0}]
    assert set(df["x_m"]) == {0.377} and sorted(set(df["y_m"])) == [-1.0, -0.5, 0.0, 0.5, 1.0]
    assert (df.loc[df["y_m"].abs() == 1.0, "status"] == "reachable").all()
    assert rep.stopped["y_max"].startswith("max layers")


STUDY = LINE.replace('name = "grow-line"', 'name = "grow-study"').replace("{grow}", """y_m = [-1.0, 1.0]
[sweep.study]
parameter = "robot.fr_max_N"
values = [150.0, 200.0]""")


def test_sweep_grow_on_a_study_grows_every_value(tmp_path):
    p = tmp_path / "study.toml"
    p.write_text(STUDY.format(grid=BOX.replace("[0.377, 0.754]", "[0.754]")))
    out = tmp_path / "st"
    r = CliRunner().invoke(main, ["sweep", "--config", str(p), "--out", str(out), "--jobs", "1",
                                  "--no-progress", "--grow"])
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    assert [ln.split(":")[0] for ln in lines if "grow round 1" in ln] == ["fr_max_N = 150", "fr_max_N = 200"]
    assert sum("y_max stopped by max extent" in ln for ln in lines) == 2
    for v in ("150.0", "200.0"):
        df = load_results(out / f"fr_max_N_{v}")
        assert sorted(set(df["y_m"])) == [-1.0, -0.5, 0.0, 0.5, 1.0]
    # the same command again: nothing left to plan
    r2 = CliRunner().invoke(main, ["sweep", "--config", str(p), "--out", str(out), "--jobs", "1",
                                   "--no-progress", "--grow"])
    assert r2.exit_code == 0 and "grow round" not in r2.output, r2.output


def test_a_new_target_starts_from_its_reachable_neighbours_plans(tmp_path):
    from clio_reach.sweeps.grow import _neighbour_state

    cfg = _config(tmp_path)
    a, b, c = ((np.full(3, v), None, None) for v in (1.0, 2.0, 3.0))
    steps = (0.377, 0.5, 1.0)
    # two reachable targets in along Y: the nearest one's plan, and the secant through both
    st = _neighbour_state((0.377, 1.0, -12.0), {(0.377, 0.5, -12.0): a, (0.377, 0.0, -12.0): b}, steps, cfg)
    assert st.sol is a and st.reached and st.prev_w is b[0]
    assert np.allclose(st.predict((0.377, 1.0, -12.0))[0], 0.0)  # 1 + (1 - 2): the line through both
    # a neighbour with a reachable one behind it wins over one without
    st = _neighbour_state((0.754, 1.0, -12.0), {(0.754, 0.5, -12.0): c, (0.377, 1.0, -12.0): a,
                                                 (0.0, 1.0, -12.0): b}, steps, cfg)
    assert st.sol is a and st.prev_w is b[0]
    st = _neighbour_state((0.754, 1.0, -12.0), {(0.754, 0.5, -12.0): c}, steps, cfg)
    assert st.sol is c and st.prev_w is None
    assert _neighbour_state((0.754, 1.0, -12.0), {(0.377, 0.5, -12.0): a}, steps, cfg) is None  # no neighbour: cold


def test_the_wall_side_of_a_grown_grid_is_no_cut_although_its_spacing_is_not_exact():
    import pandas as pd

    # the X lines of the default grid grown to 6.032 m: their smallest difference is 0.3769999999999998
    xs = [round(0.377 * (i + 1), 6) for i in range(16)]
    df = pd.DataFrame([{"mu": 0.7, "x_m": x, "y_m": 0.0, "z_m": z, "status": "reachable"}
                       for x in xs for z in (-12.0, -11.0)])
    faces = {f.name: f for f in touched_faces(df)[0.7]}
    assert not faces["x_min"].extendable and faces["x_min"].beyond_m == 0.0
    assert faces["x_max"].beyond_m == 6.409


def test_a_landing_patch_stays_in_the_result_hash(tmp_path):
    patch = SURFACE + "\npatch_m = 0.5"
    a, b = _config(tmp_path, grid=SURFACE), _config(tmp_path, grid=patch, name="patch.toml")
    assert a.result_hash() != b.result_hash()  # a patch target's row is not its point's
    c = _config(tmp_path, grid=patch.replace("[0.0, 0.5]", "[0.0, 0.5, 1.0]"), name="patch2.toml")
    assert c.result_hash() == b.result_hash()  # its grid lines are not
