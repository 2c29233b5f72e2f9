"""The Dask backend on a local cluster of process workers on loopback: the same rows as loky,
every result written by the client."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("distributed")

from clio_reach.sweeps import workers  # noqa: E402
from clio_reach.cli import main  # noqa: E402
from clio_reach.config import load_config  # noqa: E402
from clio_reach.sweeps.runner import run_sweep  # noqa: E402
from clio_reach.sweeps.store import load_results  # noqa: E402

from .conftest import alarm  # noqa: E402

CONFIG = """
name = "dask"
[ocp]
n_intervals = 12
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
screen_intervals = 8
[sweep.grid]
x_m = [0.754]
y_m = [0.0, 0.5, 1.0, 1.5]
z_m = [-14.0, -18.0]
"""
KEY = ["mu", "x_m", "y_m", "z_m"]


@pytest.fixture(autouse=True)
def time_bound():
    """No test here may hang the suite: 120 s each at most (SIGALRM)."""
    with alarm(120, "test_dask"):
        yield


@pytest.fixture(scope="module")
def loky(tmp_path_factory):
    d = tmp_path_factory.mktemp("dask")
    (d / "dask.toml").write_text(CONFIG)
    run_sweep(load_config(d / "dask.toml"), d / "loky", jobs=2, progress=False)
    df = load_results(d / "loky")
    assert (df["status"] == "reachable").any() and (df["status"] == "unreachable").any()
    return d / "dask.toml", df


def assert_same(got, ref):
    a, b = got.set_index(KEY).sort_index(), ref.set_index(KEY).sort_index()
    assert not got.duplicated(KEY).any()
    assert list(a.index) == list(b.index)
    assert (a["status"] == b["status"]).all()
    reach = a["status"] == "reachable"
    for col in ("tf_s", "fun_N", "fut_N", "kf_J", "winch_energy_J"):
        np.testing.assert_allclose(a.loc[reach, col], b.loc[reach, col], rtol=1e-6, atol=1e-9)


def written_by_this_process(out: Path) -> bool:
    pids = {int(re.match(r"part-\d+-(\d+)-", p.name).group(1)) for p in out.glob("mu_*/part-*.parquet")}
    return pids == {os.getpid()}


def test_backend_dask_without_address_starts_a_local_cluster(loky, tmp_path):
    cfg, ref = loky
    res = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(tmp_path / "out"),
                                    "--backend", "dask", "--jobs", "2", "--no-progress"])
    assert res.exit_code == 0, (res.output, res.exception)
    assert "with 2 job(s)" in res.stdout  # two single-threaded workers
    assert_same(load_results(tmp_path / "out"), ref)
    assert written_by_this_process(tmp_path / "out")


def test_a_running_scheduler_on_loopback_with_two_process_workers(loky, tmp_path):
    from distributed import Client, LocalCluster

    cfg, ref = loky
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        addr = cluster.scheduler_address
        assert addr.startswith("tcp://127.0.0.1:")
        res = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(tmp_path / "out"),
                                        "--backend", "dask", "--scheduler", addr, "--no-progress"])
        assert res.exit_code == 0, (res.output, res.exception)

        def planners_built():
            from clio_reach.sweeps import chains as sweep

            return len(sweep._PLANNERS), os.getpid()

        on_workers = client.run(planners_built)
    assert len(on_workers) == 2
    assert any(n for n, _ in on_workers.values())  # the chains ran on the cluster's workers
    assert all(pid != os.getpid() for _, pid in on_workers.values())
    assert_same(load_results(tmp_path / "out"), ref)
    assert written_by_this_process(tmp_path / "out")


def test_an_unreachable_scheduler_is_bad_input(loky, tmp_path, monkeypatch):
    cfg, _ = loky
    monkeypatch.setattr(workers, "SCHEDULER_TIMEOUT_S", 1.0)
    res = CliRunner().invoke(main, ["sweep", "--config", str(cfg), "--out", str(tmp_path / "out"),
                                    "--backend", "dask", "--scheduler", "tcp://127.0.0.1:9", "--no-progress"])
    assert res.exit_code == 2
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("clio-reach: error: --scheduler: got 'tcp://127.0.0.1:9'")
    assert "a running Dask scheduler" in line
    assert not (tmp_path / "out").exists()
