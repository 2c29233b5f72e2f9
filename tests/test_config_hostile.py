"""Hostile configs (issue 33): a config is read with a size limit (``--config /dev/zero``, a
50 MB config), deep TOML is "not valid TOML" (no RecursionError), physically meaningless values
are refused naming the field, the value and what is allowed, and a config's paths are resolved
relative to the config file (a missing file names the paths tried)."""

import resource
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from clio_reach.cli import main
from clio_reach.config import MAX_CONFIG_BYTES, load_config, load_config_text
from clio_reach.errors import InputError

from .conftest import ROOT

GOOD = """
name = "hostile"
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
[sweep.grid]
x_m = [0.754]
y_m = [0.0]
z_m = [-12.0]
"""


def _one_line_exit_2(args, *words):
    r = CliRunner().invoke(main, args)
    lines = [ln for ln in r.output.splitlines() if ln.strip() and "no --config given" not in ln]
    assert r.exit_code == 2, r.output
    assert len(lines) == 1 and lines[0].startswith("clio-reach: error: ") and "Traceback" not in r.output, r.output
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/dev/zero and ru_maxrss of Linux")
def test_config_dev_zero_is_refused_without_reading_it_whole():
    # the peak of this process's own memory (VmHWM, reset by exec): not ru_maxrss, which keeps the
    # peak of the forking parent (a test worker of several hundred MB) across the exec
    code = ("import re\n"
            "from clio_reach.config import load_config\n"
            "from clio_reach.errors import InputError\n"
            "try:\n    load_config('/dev/zero')\nexcept InputError as e:\n    print(e)\n"
            "print(re.search(r'VmHWM:\\s+(\\d+) kB', open('/proc/self/status').read()).group(1))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    msg, rss_kb = out.stdout.strip().splitlines()
    assert "--config" in msg and "/dev/zero" in msg and f"at most {MAX_CONFIG_BYTES} bytes" in msg
    assert int(rss_kb) < 500_000  # the interpreter and numpy: far below 4 GB


def test_a_50_mb_config_is_refused(tmp_path):
    big = tmp_path / "big.toml"
    with open(big, "w") as f:
        f.write(GOOD)
        f.write(("# " + "x" * 1000 + "\n") * 50_000)
    _one_line_exit_2(["sweep", "--config", str(big)], "--config", str(big), f"at most {MAX_CONFIG_BYTES} bytes")
    with pytest.raises(InputError) as e:
        load_config_text(big.read_text())
    assert "at most" in str(e.value)


@pytest.mark.parametrize("deep", ["x = " + "[" * 5000 + "]" * 5000, "x = " + "{a = " * 3000 + "1" + "}" * 3000],
                         ids=["5000 nested arrays", "3000 nested inline tables"])
def test_deeply_nested_toml_is_not_valid_toml(tmp_path, deep):
    cfg = tmp_path / "deep.toml"
    cfg.write_text(deep + "\n" + GOOD)
    _one_line_exit_2(["sweep", "--config", str(cfg)], "--config", "valid TOML")
    _one_line_exit_2(["solve", "--config", str(cfg), "--target", "0.754", "0", "-12"], "--config", "valid TOML")


@pytest.mark.parametrize("key, value, allowed", [
    ("robot.mass_kg", "1e-300", "a number >= 0.01 and <= 1000 [kg]"),
    ("sweep.target_time_limit_s", "1e-300", "a number >= 0.1 and <= 3600 [s]"),
    ("robot.tth_s", "1e-300", "a number >= 0.0001"),
    ("robot.g_mps2", "1e-300", "a number >= 0.01"),
    ("ocp.tf_max_s", "1e-300", "a number >= 0.001"),
    ("ocp.max_cpu_time_s", "1e-300", "a number >= 0.01"),
    ("checks.landing_radius_m", "1e-300", "a number >= 0.0001"),
])
def test_meaningless_physical_and_time_values_are_refused(tmp_path, key, value, allowed):
    section, name = key.split(".")
    text = GOOD.replace("[sweep]\n", f"[sweep]\n{name} = {value}\n") if section == "sweep" else \
        GOOD + f"[{section}]\n{name} = {value}\n"
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    _one_line_exit_2(["sweep", "--config", str(cfg), "--out", str(tmp_path / "out")], key, value, allowed)
    assert not (tmp_path / "out").exists()


def test_the_solve_time_limit_is_cpu_time_and_its_former_name_is_read(tmp_path, monkeypatch):
    """ocp.max_cpu_time_s is IPOPT's max_cpu_time (not its wall-clock limit: a busy machine does
    not bring a solve nearer to it); its former name ocp.max_wall_time_s (configs and stored
    datasets written before) is read as it, with the same result hash; both at once: exit 2."""
    from clio_reach.config import make_planner
    from clio_reach.jump import hard_limit

    new = load_config_text(GOOD + "[ocp]\nmax_cpu_time_s = 2.5\n", "new")
    old = load_config_text(GOOD + "[ocp]\nmax_wall_time_s = 2.5\n", "old")
    assert new.ocp.max_cpu_time_s == old.ocp.max_cpu_time_s == 2.5
    assert new.result_hash() == old.result_hash() == load_config_text(GOOD, "default").result_hash()
    opts = make_planner(old).solver._ipopt_options(warm=False)
    assert opts["ipopt.max_cpu_time"] == 2.5 and not any("wall" in k for k in opts)
    # a process that plans in several threads at once (a Dask worker's): IPOPT's CPU time is
    # the process's, so the limit is its wall clock there
    monkeypatch.setattr(hard_limit, "_shared", True)
    opts = make_planner(old).solver._ipopt_options(warm=False)
    assert opts["ipopt.max_wall_time"] == 2.5 and not any("cpu" in k for k in opts)
    cfg = tmp_path / "both.toml"
    cfg.write_text(GOOD + "[ocp]\nmax_cpu_time_s = 2.5\nmax_wall_time_s = 3.0\n")
    _one_line_exit_2(["sweep", "--config", str(cfg), "--out", str(tmp_path / "out")],
                     "ocp.max_wall_time_s", "3.0", "ocp.max_cpu_time_s's former name")
    assert not (tmp_path / "out").exists()


def _wall(path):
    y = np.linspace(-3, 3, 7)
    z = np.linspace(-15, 0, 16)
    np.savez(path, y_m=y, z_m=z, x_m=np.zeros((y.size, z.size)))


WALL = GOOD + '[scene.wall]\nkind = "heightmap"\nfile = "{file}"\n'


def test_a_wall_file_is_found_relative_to_the_config(tmp_path, monkeypatch):
    (tmp_path / "cfgs" / "walls").mkdir(parents=True)
    _wall(tmp_path / "cfgs" / "walls" / "w.npz")
    (tmp_path / "cfgs" / "wall.toml").write_text(WALL.format(file="walls/w.npz"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    cfg = load_config(tmp_path / "cfgs" / "wall.toml")
    assert cfg.scene.wall.y_m.size == 7
    # the text the workers parse names the file wherever they run
    again = load_config_text(cfg.source_text)
    assert again.scene.wall.checksum() == cfg.scene.wall.checksum()


def test_a_wall_file_relative_to_the_working_folder_keeps_its_hash(tmp_path, monkeypatch):
    """How a config named its wall file before: relative to the working folder; still found, the
    config's text and result hash unchanged."""
    (tmp_path / "cfgs").mkdir()
    _wall(tmp_path / "w.npz")
    text = WALL.format(file="w.npz")
    (tmp_path / "cfgs" / "wall.toml").write_text(text)
    monkeypatch.chdir(tmp_path)
    cfg = load_config(tmp_path / "cfgs" / "wall.toml")
    assert cfg.source_text == text and cfg.result_hash() == load_config_text(text).result_hash()


def test_a_missing_wall_file_names_the_paths_tried(tmp_path, monkeypatch):
    (tmp_path / "cfgs").mkdir()
    (tmp_path / "cfgs" / "wall.toml").write_text(WALL.format(file="walls/none.npz"))
    monkeypatch.chdir(tmp_path)
    line = _one_line_exit_2(["sweep", "--config", str(tmp_path / "cfgs" / "wall.toml")], "scene.wall.file",
                            "walls/none.npz")
    assert str(tmp_path / "cfgs" / "walls" / "none.npz") in line and "relative to the config's folder" in line
