"""``clio-reach plot ...``: figures of stored sweeps and of single plans.

Register on the main group with ``main.add_command(plot)``.  Every subcommand writes one
figure (PNG, PDF or SVG by the extension of ``-o``) and prints the paths it wrote.  Bad input
(missing file, unknown column, a mu that is not in the data) raises
:class:`~clio_reach.errors.InputError`, which the main group reports as one line with exit
code 2.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from . import plots
from .errors import InputError


# --- data access (module-level so that tests can substitute them) ------------------------------


def load_dataset(path: Path):
    """The sweep rows of the dataset at ``path`` (:func:`clio_reach.store.load_results`); a
    dataset made by solver code other than this checkout's is flagged (a warning line)."""
    from .store import load_results, warn_if_other_solver

    warn_if_other_solver(Path(path))
    return load_results(Path(path))


def dataset_scene(path: Path, config: Path | None):
    """The scene to draw: from ``--config`` when given, else from the config stored in the
    dataset's metadata, else None (obstacles are then not drawn)."""
    if config is not None:
        from .config import load_config

        return load_config(config).scene
    from .store import dataset_metadata

    text = (dataset_metadata(Path(path)) or {}).get("config_toml")
    if not text:
        return None
    from .config import load_config_text

    return load_config_text(text).scene


def _parse_mu(values) -> list | None:
    """``--mu 0.5 --mu 0.7`` or ``--mu 0.5,0.7`` -> [0.5, 0.7]; nothing -> None (all)."""
    from .config import check_mu

    out = []
    for v in values:
        for part in str(v).split(","):
            part = part.strip()
            if not part:
                continue
            try:
                m = float(part)
            except ValueError:
                raise InputError("--mu", part, "numbers, e.g. --mu 0.7 or --mu 0.3,0.5") from None
            out.append(check_mu(m))
    return out or None


def _output(output: Path | None, results: Path, kind: str) -> Path:
    if output is not None:
        return Path(output)
    return Path(f"{Path(results).resolve().name}-{kind}.png")


def _written(*paths) -> None:
    for p in paths:
        click.echo(f"wrote {p}")


def _sweep_view(results, config, output, kind: str, draw) -> None:
    """Load a sweep and its scene, draw it with ``draw(df, scene)`` and save the figure."""
    out = _output(output, results, kind)
    plots.figure_format(out)  # a bad extension fails before any work
    df = load_dataset(results)
    fig = draw(df, dataset_scene(results, config))
    _written(plots.save_figure(fig, out))


# --- the commands -----------------------------------------------------------------------------

_results_arg = click.argument("results", metavar="PATH", type=click.Path(path_type=Path))
_output_opt = click.option("-o", "--output", type=click.Path(path_type=Path), default=None,
                           help="Figure file; .png, .pdf or .svg.  Default: <dataset folder name>-<kind>.png here.")


def _view_options(func):
    opts = [
        click.option("--mu", "mu", multiple=True,
                     help="Friction coefficient(s) to show (repeat or comma-separate); default: all in the data."),
        click.option("--color", default="winch_energy_J", show_default=True,
                     help="Column that colours the points (its unit is on the colour bar): " + ", ".join(plots.COLOR_LABELS)
                     + ".  miss_distance_m colours the targets that were not reached."),
        click.option("--combine", default="min", show_default=True,
                     help="How targets that project onto one point are combined: " + ", ".join(plots.COMBINE) + "."),
        click.option("--log/--linear", "log", default=None,
                     help="Colour scale; default: logarithmic for energies (all positive), else linear."),
        click.option("--config", type=click.Path(path_type=Path), default=None,
                     help="Config whose scene (obstacles) is drawn; default: the config stored with the sweep."),
    ]
    for opt in reversed(opts):
        func = opt(func)
    return func


@click.group("plot")
def plot():
    """Figures of sweeps (map, side, slices, friction) and of one plan (jump)."""


@plot.command("map")
@_results_arg
@_view_options
@click.option("--overlay", is_flag=True,
              help="Several mu: draw each mu's reachable-region outline on one map instead of small multiples.")
@click.option("--compare", "compare", type=click.Path(path_type=Path), default=None, metavar="PATH",
              help="Another sweep (e.g. another model) whose frontier is drawn dashed over each panel.")
@_output_opt
def map_cmd(results, mu, color, combine, log, config, overlay, compare, output):
    """Top view (X-Y) of the reachable targets of a sweep, one marker per (X, Y), coloured by
    a column combined over Z (the title says how); several mu give small multiples on one
    colour scale, or frontiers with --overlay."""
    mus = _parse_mu(mu)
    other = load_dataset(compare) if compare is not None else None
    _sweep_view(results, config, output, "map", lambda df, scene: plots.plot_map(
        df, mu=mus, color=color, overlay=overlay, scene=scene, combine=combine, log=log, compare=other,
        compare_label=Path(compare).name if compare is not None else ""))


@plot.command("side")
@_results_arg
@_view_options
@_output_opt
def side_cmd(results, mu, color, combine, log, config, output):
    """Side view (Y-Z, from the front of the wall) of a sweep, combined over X."""
    mus = _parse_mu(mu)
    _sweep_view(results, config, output, "side", lambda df, scene: plots.plot_side(
        df, mu=mus, color=color, scene=scene, combine=combine, log=log))


@plot.command("slices")
@_results_arg
@_view_options
@click.option("--bands", type=int, default=None,
              help="Number of Z bands (consecutive Z levels, one panel each); default: min(levels, 6).")
@_output_opt
def slices_cmd(results, mu, color, combine, log, config, bands, output):
    """One top-view panel per Z band for one mu (needs --mu when the sweep has several)."""
    mus = _parse_mu(mu)
    _sweep_view(results, config, output, "slices", lambda df, scene: plots.plot_slices(
        df, mu=mus, color=color, scene=scene, combine=combine, bands=bands, log=log))


_one_mu_opt = click.option("--mu", "mu", multiple=True,
                           help="Friction coefficient to show; needed when the sweep has several.")


@plot.command("miss")
@_results_arg
@_one_mu_opt
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Config whose scene (obstacles) is drawn; default: the config stored with the sweep.")
@_output_opt
def miss_cmd(results, mu, config, output):
    """Miss-distance map of one mu: the smallest miss over Z of the targets not reached, with
    iso-lines at 5, 10, 25 and 50 cm and the frontier."""
    from .plot_fields import plot_miss

    mus = _parse_mu(mu)
    _sweep_view(results, config, output, "miss", lambda df, scene: plot_miss(df, mu=mus, scene=scene))


@plot.command("mu-threshold")
@_results_arg
@_output_opt
def mu_threshold_cmd(results, output):
    """Friction-threshold map of a friction study: per (X, Y) the smallest mu at which a
    target of that point is reachable."""
    from .plot_fields import plot_mu_threshold

    _sweep_view(results, None, output, "mu-threshold", lambda df, scene: plot_mu_threshold(df, scene=scene))


@plot.command("volume")
@_results_arg
@_one_mu_opt
@click.option("--color", type=click.Choice(list(plots.COLOR_LABELS)), default="winch_energy_J", show_default=True,
              help="Column that colours the voxels.")
@_output_opt
def volume_cmd(results, mu, color, output):
    """3-D view of the reachable volume of one mu: one voxel per reachable target."""
    from .plot_volume import plot_volume

    mus = _parse_mu(mu)
    _sweep_view(results, None, output, "volume", lambda df, scene: plot_volume(df, mu=mus, color=color))


@plot.command("friction")
@_results_arg
@_output_opt
def friction_cmd(results, output):
    """Reachable share, reachable area (X-Y projection) and median winch energy against mu;
    the same numbers are written beside the figure as <figure stem>.csv and .md."""
    out = _output(output, results, "friction")
    plots.figure_format(out)  # a bad extension fails before any work
    df = load_dataset(results)
    summary = plots.friction_summary(df)
    fig = plots.plot_friction(summary, df)
    written = [plots.save_figure(fig, out)]
    csv_path, md_path = out.with_suffix(".csv"), out.with_suffix(".md")
    summary.to_csv(csv_path, index=False, float_format="%.6g")
    md_path.write_text(plots.summary_markdown(summary), encoding="utf-8")
    _written(*written, csv_path, md_path)


@plot.command("jump")
@click.argument("plan_path", metavar="PLAN.json", type=click.Path(path_type=Path))
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Config of the plan's scene (obstacles drawn, clearances replayed) and robot parameters.")
@_output_opt
def jump_cmd(plan_path, config, output):
    """The trajectory figure of one plan (solve --json): 3-D path with wall, anchor, obstacles
    and friction wedge; Fr(t); the error between the planned path and its replay over time."""
    out = Path(output) if output is not None else Path(f"{Path(plan_path).stem}-jump.png")
    plots.figure_format(out)  # a bad extension fails before any work
    plan = load_plan(plan_path)
    scene = params = None
    if config is not None:
        from .config import load_config

        cfg = load_config(config)
        scene, params = cfg.scene, cfg.robot
    fig = plots.plot_jump(plan, scene=scene, params=params)
    _written(plots.save_figure(fig, out))


def load_plan(path: Path) -> dict:
    """A plan dict from a ``solve --json`` file."""
    path = Path(path)
    if not path.is_file():
        raise InputError("PLAN.json", str(path), "an existing plan file written by solve --json")
    try:
        plan = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError("PLAN.json", str(path), "a JSON plan written by solve --json", hint=str(exc)) from None
    if not isinstance(plan, dict):
        raise InputError("PLAN.json", str(path), "one JSON object (a plan of solve --json)")
    return plan

