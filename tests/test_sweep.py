"""Sweeps: determinism across jobs, resume, mirroring, replay of every reachable row, exclusions."""

import dataclasses

import numpy as np
import pytest

from clio_reach.config import load_config
from clio_reach.sweeps.runner import run_sweep
from clio_reach.jump.simulate import replay_plan
from clio_reach.sweeps.store import load_results

PILLAR = """
[[scene.obstacles]]
kind = "half_cone"
apex_m = [0.0, 1.5, 0.0]
radius_per_depth = 0.1411
"""


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The small grid swept once with 1 job and once with 2 jobs."""
    from .conftest import SMALL_SWEEP

    d = tmp_path_factory.mktemp("sweep")
    cfg_path = d / "small.toml"
    cfg_path.write_text(SMALL_SWEEP.format(extra=""))
    cfg = load_config(cfg_path)
    run_sweep(cfg, d / "one", jobs=1, progress=False)
    run_sweep(cfg, d / "two", jobs=2, progress=False)
    return cfg, load_results(d / "one"), load_results(d / "two")


def _keyed(df):
    return df.set_index(["mu", "x_m", "y_m", "z_m"]).sort_index()


def test_one_and_two_jobs_give_identical_statuses_and_numbers(swept):
    _, a, b = swept
    a, b = _keyed(a), _keyed(b)
    assert list(a.index) == list(b.index)
    assert (a["status"] == b["status"]).all()
    both = a["status"] == "reachable"
    assert both.sum() > 0
    for col in ("tf_s", "fun_N", "kf_J", "winch_energy_J"):
        assert np.allclose(a.loc[both, col], b.loc[both, col], rtol=1e-6)


def test_mirrored_rows_on_the_symmetric_wall(swept):
    cfg, a, _ = swept
    mirrored = a[a["mirrored"].astype(bool)]
    assert len(mirrored) > 0 and (mirrored["y_m"] < 0).all()
    n_pos = (a["y_m"] > 0).sum()
    assert (a["y_m"] < 0).sum() == n_pos
    # a mirrored plan is the original with Fut negated
    orig = _keyed(a)
    for r in mirrored[mirrored["status"] == "reachable"].itertuples():
        o = orig.loc[(r.mu, r.x_m, -r.y_m, r.z_m)]
        assert r.fut_N == pytest.approx(-o["fut_N"]) and r.tf_s == pytest.approx(o["tf_s"])


def test_every_reachable_row_replays_within_tolerance(swept):
    cfg, a, _ = swept
    reach = a[a["status"] == "reachable"]
    for r in reach.itertuples():
        plan = {"p0_m": r.p0_m, "target_m": [r.x_m, r.y_m, r.z_m], "normal": r.normal,
                "tangent": r.tangent, "fun_N": r.fun_N, "fut_N": r.fut_N, "fr_N": r.fr_N,
                "tf_s": r.tf_s, "impulse_model": r.impulse_model}
        rep = replay_plan(plan, cfg.scene, cfg.robot)
        assert rep.final_error_m <= cfg.checks.verify_tol_m, (r.x_m, r.y_m, r.z_m)


def test_unreached_targets_carry_their_miss_distance(swept):
    _, a, _ = swept
    failed = a[a["status"] == "unreachable"]
    assert len(failed) > 0
    assert (failed["miss_distance_m"] > 0).all()
    assert (a.loc[a["status"] == "reachable", "miss_distance_m"] == 0).all()


def _one_file_per_chain(cfg):
    """The config with each chain's rows stored as it finishes (sweep.store_every_s = 0), as these
    tests delete the files of single chains (the client alone reads the setting)."""
    return dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, store_every_s=0.0))


def _uncompacted(monkeypatch):
    """A crash before the end of a mu: its part files were never compacted."""
    from clio_reach.sweeps.store import SweepStore

    monkeypatch.setattr(SweepStore, "compact", lambda self, mu: (0, 0))


def test_resume_after_a_partial_run_gives_the_rows_of_an_uninterrupted_run(tmp_path, swept, monkeypatch):
    """A crash leaves a subset of the part files: delete some, resume, compare."""
    import shutil

    cfg, full, _ = swept
    cfg = _one_file_per_chain(cfg)
    _uncompacted(monkeypatch)
    run_sweep(cfg, tmp_path / "r", jobs=1, progress=False)
    monkeypatch.undo()
    parts = sorted((tmp_path / "r").rglob("part-*.parquet"))
    for p in parts[1::2]:
        p.unlink()
    n_partial = len(load_results(tmp_path / "r"))
    assert 0 < n_partial < len(full)
    run_sweep(cfg, tmp_path / "r", jobs=2, progress=False)
    resumed = load_results(tmp_path / "r")
    assert len(list((tmp_path / "r").rglob("part-*.parquet"))) == 1  # the finished mu, compacted
    assert not resumed.duplicated(["mu", "x_m", "y_m", "z_m"]).any()
    a, b = _keyed(full), _keyed(resumed)
    assert list(a.index) == list(b.index)
    assert (a["status"] == b["status"]).all()
    both = a["status"] == "reachable"
    for col in ("tf_s", "fun_N", "winch_energy_J", "miss_distance_m"):
        assert np.allclose(a.loc[both, col], b.loc[both, col], rtol=1e-6), col
    shutil.rmtree(tmp_path / "r")


def test_a_branch_resumed_alone_starts_from_its_replanned_spine(tmp_path, swept, monkeypatch):
    """The file of one Y branch lost (its spine's file kept): the resume plans the spine again
    up to the branch's start, without storing it twice, and gives the uninterrupted rows."""
    import pyarrow.parquet as pq

    cfg, full, _ = swept
    cfg = _one_file_per_chain(cfg)
    out = tmp_path / "b"
    _uncompacted(monkeypatch)
    run_sweep(cfg, out, jobs=1, progress=False)
    monkeypatch.undo()
    deepest = min(cfg.sweep.grid.z_m)
    branch = next(p for p in sorted(out.rglob("part-*.parquet"))
                  if (lambda t: (t["y_m"] != 0).all() and (t["z_m"] == deepest).all())(
                      pq.read_table(p, columns=["y_m", "z_m"]).to_pandas()))
    n_lost = int((pq.read_table(branch, columns=["mirrored"]).to_pandas()["mirrored"] == False).sum())  # noqa: E712
    branch.unlink()
    rep = run_sweep(cfg, out, jobs=2, progress=False)
    # the branch's targets, and its spine from Z = -14 down to its start at the deepest Z
    assert rep.per_mu[0].solved_now == n_lost + 2
    resumed = load_results(out)
    assert not resumed.duplicated(["mu", "x_m", "y_m", "z_m"]).any()
    a, b = _keyed(full), _keyed(resumed)
    assert list(a.index) == list(b.index) and (a["status"] == b["status"]).all()
    both = a["status"] == "reachable"
    for col in ("tf_s", "fun_N", "fut_N", "winch_energy_J"):
        assert np.allclose(a.loc[both, col], b.loc[both, col], rtol=1e-6), col


def test_spines_run_along_z_and_branches_outwards_along_y():
    from .conftest import SMALL_SWEEP
    from clio_reach.config import load_config_text
    from clio_reach.sweeps.grid_chains import make_chains, sweep_axes

    text = SMALL_SWEEP.format(extra="").replace("z_m = [-14.0, -18.0]", "z_m = [-18.0, -14.0, -6.0, -4.0]")
    cfg = load_config_text(text, "chains")
    xs, ys, zs, mirror = sweep_axes(cfg)
    chains, excluded = make_chains(cfg, xs, ys, zs)
    spines = [c for c in chains if c.parent is None]
    assert chains[:len(spines)] == spines  # a parent precedes its branches
    # per X: one spine down from p0's Z (-8 m) and one up, outwards, through Y = 0
    assert [c.targets[:, 2].tolist() for c in spines] == [[-14.0, -18.0], [-6.0, -4.0]] * 2
    assert all((c.targets[:, 1] == 0.0).all() and len(set(c.targets[:, 0])) == 1 for c in spines)
    for c in chains[len(spines):]:
        root = chains[c.parent].targets[c.parent_index]
        assert (c.targets[:, 0] == root[0]).all() and (c.targets[:, 2] == root[2]).all()
        assert c.targets[:, 1].tolist() == [0.5, 1.0, 1.5, 2.0]  # outwards from the spine's Y
    planned = [tuple(p) for c in chains for p in c.targets]
    assert len(planned) == len(set(planned)) == len(xs) * len(ys) * len(zs) - len(excluded)


def test_asymmetric_scene_sweeps_both_halves_without_mirroring(tmp_path):
    from .conftest import SMALL_SWEEP

    text = SMALL_SWEEP.format(extra=PILLAR).replace("x_m = [0.754, 1.508]", "x_m = [0.754]") \
        .replace("z_m = [-14.0, -18.0]", "z_m = [-14.0]")
    p = tmp_path / "pillar.toml"
    p.write_text(text)
    cfg = load_config(p)
    run_sweep(cfg, tmp_path / "out", jobs=1, progress=False)
    df = load_results(tmp_path / "out")
    assert not df["mirrored"].astype(bool).any()
    assert sorted(df["y_m"].unique()) == [-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0]
    excluded = df[df["status"] == "excluded"]
    assert len(excluded) > 0 and excluded["reason"].str.contains("inside obstacle").all()
    # excluded targets are never solved
    assert (excluded["attempts"] == 0).all() and excluded["tf_s"].isna().all()


def test_resuming_a_finished_sweep_plans_and_fills_nothing_again(tmp_path, swept, monkeypatch):
    """The hole filling of a mu is recorded when it ends: re-running a finished sweep neither
    plans nor fills; --fresh forgets the record; a lost record means filling again."""
    from clio_reach.sweeps import runner
    from clio_reach.sweeps.store import FILL_FILE

    cfg, full, _ = swept
    out = tmp_path / "f"
    calls = []
    real = runner._fill_holes
    monkeypatch.setattr(runner, "_fill_holes", lambda *a, **k: calls.append(a[2]) or real(*a, **k))
    run_sweep(cfg, out, jobs=1, progress=False)
    assert calls == [0.7] and (out / FILL_FILE).is_file()
    rep = run_sweep(cfg, out, jobs=1, progress=False)
    assert calls == [0.7] and rep.per_mu[0].solved_now == 0
    (out / FILL_FILE).unlink()  # e.g. killed during the hole filling: it runs again
    run_sweep(cfg, out, jobs=1, progress=False)
    assert calls == [0.7, 0.7]
    run_sweep(cfg, out, jobs=1, fresh=True, progress=False)
    assert calls == [0.7, 0.7, 0.7]
    assert list(_keyed(load_results(out)).index) == list(_keyed(full).index)


def test_a_shooting_sweep_reaches_the_targets_of_a_collocation_sweep(tmp_path, swept):
    """The shipped configs' transcription (RK4 multiple shooting) against the collocation of the
    small grid: the same reachable targets, the same jumps (tf, push) to 1e-3."""
    from .conftest import SMALL_SWEEP

    _, ref, _ = swept
    cfg_path = tmp_path / "small-shooting.toml"
    cfg_path.write_text(SMALL_SWEEP.format(extra="").replace("[ocp]\n", '[ocp]\ntranscription = "shooting"\n'))
    cfg = load_config(cfg_path)
    assert cfg.ocp.transcription == "shooting"
    run_sweep(cfg, tmp_path / "out", jobs=1, progress=False)
    a, b = _keyed(ref), _keyed(load_results(tmp_path / "out"))
    assert list(a.index) == list(b.index)
    assert (a["status"] == b["status"]).all()
    both = a["status"] == "reachable"
    assert both.sum() > 0
    for col in ("tf_s", "fun_N"):
        assert np.allclose(a.loc[both, col], b.loc[both, col], rtol=1e-3, atol=1e-2), col


def test_ctrl_c_during_hole_filling_keeps_the_holes_closed_so_far(small_config, monkeypatch):
    # a round of hole filling is stored as one file when it ends; Ctrl-C in the middle of it
    # used to drop the rows of the holes already closed
    import pandas as pd

    from clio_reach.sweeps import runner

    cfg = load_config(small_config())
    keys = [(0.754, 0.0, -14.0), (0.754, 0.5, -14.0), (0.754, 1.0, -14.0), (0.754, 1.5, -14.0)]
    status = ["reachable", "solver_failed", "reachable", "solver_failed"]
    df = pd.DataFrame({"x_m": [k[0] for k in keys], "y_m": [k[1] for k in keys], "z_m": [k[2] for k in keys],
                       "status": status, "miss_distance_m": np.nan, "mirrored": False, "refine_level": 0})

    class Store:
        appended = []

        def results(self, columns=None, mu=None):
            return df

        def append(self, rows, on_existing="error"):
            self.appended.append((list(rows), on_existing))

    sol = (np.zeros(3), np.zeros(3), np.zeros(3))
    sols = {keys[0]: sol, keys[2]: sol}

    def interrupted(workers, tasks, mu, on_done, on_lost, *a, rows=None, **k):
        # plan_tasks with the first hole planned and Ctrl-C before the second; like plan_tasks
        # it flushes its ``rows`` whatever ends the batch (tests/test_dispatch.py checks that)
        try:
            assert len(tasks) == 2  # the two holes, each next to a reachable target
            pf = tasks[0].payload[0][0]
            on_done(tasks[0], [({"x_m": pf[0], "y_m": pf[1], "z_m": pf[2], "status": "reachable"}, sol)])
            raise KeyboardInterrupt
        finally:
            if rows is not None:
                rows.flush()

    monkeypatch.setattr(runner, "plan_tasks", interrupted)
    store = Store()
    with pytest.raises(KeyboardInterrupt):
        runner._fill_holes(cfg, store, 0.7, None, sols, (0.754, 0.5, 4.0), False, None)
    assert len(store.appended) == 1
    rows, how = store.appended[0]
    assert how == "replace" and [(r["y_m"], r["status"]) for r in rows] == [(0.5, "reachable")]
