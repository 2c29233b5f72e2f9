"""One convention for the options every command shares (clio-reach --help): --mu, --target,
--color, PATH; usage errors point to the command's own --help."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from clio_reach.cli import main


def run(*args):
    return CliRunner().invoke(main, list(args), prog_name="clio-reach")


def test_the_convention_is_documented_once_in_the_main_help():
    text = run("--help").output
    for words in ("PATH", "--out DIR", "-o FILE", "--target X Y Z", "--mu MU", "--color COL", "reachable, unreachable"):
        assert words in text


def test_plot_help_lists_and_names_every_figure():
    text = run("plot", "--help").output
    from clio_reach.cli.plot import plot

    for name in plot.commands:
        assert name in text.split("Commands:")[0], name   # in the group's own description
        assert f"  {name} " in text.split("Commands:")[1], name


def test_a_solve_usage_error_points_to_solve_help():
    res = run("solve", "--config", "configs/small.toml")
    assert res.exit_code == 2
    assert "see 'clio-reach solve --help'" in res.output


@pytest.mark.parametrize("args", [
    ("solve", "--config", "configs/small.toml", "--target", "1", "0", "-14", "--mu", "0.5,0.7"),
    ("plot", "wall", "no-such-dataset", "--mu", "0.5", "--mu", "0.7"),
    ("plot", "miss", "no-such-dataset", "--mu", "0.5,0.7"),
    ("plot", "volume", "no-such-dataset", "--mu", "0.5,0.7"),
])
def test_a_command_of_one_mu_takes_the_same_syntax_and_refuses_two(args):
    res = run(*args)
    assert res.exit_code == 2, res.output
    assert "--mu" in res.output and "one friction coefficient" in res.output and "Traceback" not in res.output


def test_mu_values_are_checked_alike_everywhere():
    for args in (("sweep", "--config", "configs/small.toml", "--mu", "-1"),
                 ("plot", "map", "no-such-dataset", "--mu", "x")):
        res = run(*args)
        assert res.exit_code == 2 and "--mu" in res.output, res.output


def test_target_is_x_y_z_and_color_a_choice_in_plot_wall():
    res = run("plot", "wall", "no-such-dataset", "--view", "3d", "--target", "0", "-14")
    assert res.exit_code == 2 and "--target" in res.output and "see 'clio-reach plot wall --help'" in res.output
    res = run("plot", "wall", "no-such-dataset", "--color", "no_such_column")
    assert res.exit_code == 2 and "--color" in res.output and "winch_energy_J" in res.output


def test_nightly_writes_its_dataset_with_out_and_still_takes_results():
    from click.testing import CliRunner

    from clio_reach.cli.nightly import nightly

    out = CliRunner().invoke(nightly, ["--help"]).output
    assert "--out, --results" in out
    for opt in ("--out", "--results"):   # the option parses under both names (a bad --jobs stops it first)
        r = CliRunner().invoke(nightly, [opt, "/nonexistent/x", "--jobs", "-3"])
        assert "no such option" not in r.output.lower()


def test_validate_takes_mu_as_every_command_does():
    from click.testing import CliRunner

    from clio_reach.cli import main

    r = CliRunner().invoke(main, ["validate", "nothing.json", "--mu", "0.5,0.7"])
    assert r.exit_code == 2 and "--mu" in r.output and "one friction coefficient" in r.output
