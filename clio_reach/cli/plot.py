"""``clio-reach plot ...``: figures of stored sweeps and of single plans.

Register on the main group with ``main.add_command(plot)``.  Every subcommand writes one
figure (PNG, PDF or SVG by the extension of ``-o``) and prints the paths it wrote.  Bad input
(missing file, unknown column, a mu that is not in the data, ``-o`` an existing folder) raises
:class:`~clio_reach.errors.InputError`, which the main group reports as one line with exit
code 2; a figure or table that cannot be written raises
:class:`~clio_reach.errors.OutputError` (one line, exit code 1).
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from ..report import plots
from . import mu_option
from ..errors import InputError, OutputError, check_output_file
from ..keys import KEY_DECIMALS, key_round


# --- data access (module-level so that tests can substitute them) ------------------------------


def load_dataset(path: Path):
    """The sweep rows of the dataset at ``path`` (:func:`clio_reach.sweeps.store.load_results`); a
    dataset made by solver code other than this checkout's is flagged (a warning line)."""
    from ..sweeps.store import load_results, warn_if_other_solver

    warn_if_other_solver(Path(path))
    return load_results(Path(path))


def dataset_config(path: Path, config: Path | None):
    """The config of a drawing: ``--config`` when given, else the config stored in the
    dataset's metadata, else None (obstacles are then not drawn, one anchor at the origin)."""
    from ..config import load_config, load_config_text

    if config is not None:
        return load_config(config)
    from ..sweeps.store import dataset_metadata

    text = (dataset_metadata(Path(path)) or {}).get("config_toml")
    return load_config_text(text) if text else None


def dataset_scene(path: Path, config: Path | None):
    """The scene to draw (:func:`dataset_config`'s), or None."""
    cfg = dataset_config(path, config)
    return cfg.scene if cfg is not None else None


def config_anchors(cfg) -> list:
    """Every rope's anchor (X, Y, Z) [m] of a config (None: one at the origin)."""
    if cfg is None:
        return [(0.0, 0.0, 0.0)]
    return [tuple(float(c) for c in a.position_m) for a in cfg.robot.ropes]


def _mus(mu) -> list | None:
    """The friction coefficients a figure shows: those of ``--mu`` (:func:`clio_reach.cli.mu_option`:
    a tuple, or one float or None), or None: all of the data."""
    if mu is None or isinstance(mu, float):
        return None if mu is None else [mu]
    return list(mu) or None


def _output(output: Path | None, results: Path, kind: str) -> Path:
    out = Path(output) if output is not None else Path(f"{Path(results).resolve().name}-{kind}.png")
    check_output_file(out)
    plots.figure_format(out)  # a bad extension fails before any work
    return out


def _save(fig, out: Path) -> Path:
    """Write a figure; a failure is one line with exit code 1 (:class:`OutputError`)."""
    try:
        return plots.save_figure(fig, out)
    except OSError as exc:
        raise OutputError(out, exc) from None


def _written(*paths) -> None:
    for p in paths:
        click.echo(f"wrote {p}")


def _sweep_view(results, config, output, kind: str, draw) -> None:
    """Load a sweep and its config, draw it with ``draw(df, scene, anchors)`` and save the figure."""
    out = _output(output, results, kind)
    df = load_dataset(results)
    cfg = dataset_config(results, config)
    fig = draw(df, cfg.scene if cfg is not None else None, config_anchors(cfg))
    _written(_save(fig, out))


# --- the commands -----------------------------------------------------------------------------

_results_arg = click.argument("results", metavar="PATH", type=click.Path(path_type=Path))
_output_opt = click.option("-o", "--output", type=click.Path(path_type=Path), default=None,
                           help="Figure file; .png, .pdf or .svg.  Default: <dataset folder name>-<kind>.png here.")


def _view_options(func):
    opts = [
        mu_option(False, "Friction coefficient(s) to show (repeat or comma-separate); default: all in the data."),
        click.option("--color", type=click.Choice(list(plots.COLOR_LABELS)), default="winch_energy_J",
                     show_default=True, help="Column that colours the points (its unit is on the colour bar); "
                     "miss_distance_m colours the targets that were not reached."),
        click.option("--combine", type=click.Choice(list(plots.COMBINE)), default="min", show_default=True,
                     help="How targets that project onto one point are combined."),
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
    """Figures of a sweep (map, side, slices, miss, wall, volume, mu-threshold, friction, study)
    or of plans (jump, targets), or a route over a jump graph (route).  Each reads the dataset PATH
    (or plan files, or a graph folder) and writes one
    figure, -o FILE (.png, .pdf or .svg); the same figures from Python: clio_reach.plot_map(df),
    clio_reach.plot_plan(plan, cfg), ..."""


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
    mus = _mus(mu)
    other = load_dataset(compare) if compare is not None else None
    _sweep_view(results, config, output, "map", lambda df, scene, anchors: plots.plot_map(
        df, mu=mus, color=color, overlay=overlay, scene=scene, combine=combine, log=log, compare=other,
        compare_label=Path(compare).name if compare is not None else "", anchors=anchors))


@plot.command("side")
@_results_arg
@_view_options
@_output_opt
def side_cmd(results, mu, color, combine, log, config, output):
    """Side view (Y-Z, from the front of the wall) of a sweep, combined over X."""
    mus = _mus(mu)
    _sweep_view(results, config, output, "side", lambda df, scene, anchors: plots.plot_side(
        df, mu=mus, color=color, scene=scene, combine=combine, log=log, anchors=anchors))


@plot.command("slices")
@_results_arg
@_view_options
@click.option("--bands", type=click.IntRange(min=1), default=None,
              help="Number of Z bands (consecutive Z levels, one panel each), at most the number of Z "
                   "levels; default: min(levels, 6).")
@_output_opt
def slices_cmd(results, mu, color, combine, log, config, bands, output):
    """One top-view panel per Z band for one mu (needs --mu when the sweep has several)."""
    mus = _mus(mu)

    def draw(df, scene, anchors):
        levels = int(df["z_m"].round(KEY_DECIMALS).nunique()) if "z_m" in df.columns else 0
        if bands is not None and levels and bands > levels:
            raise InputError("--bands", bands, f"a whole number from 1 to {levels} (the Z levels of the sweep)")
        return plots.plot_slices(df, mu=mus, color=color, scene=scene, combine=combine, bands=bands, log=log,
                                 anchors=anchors)

    _sweep_view(results, config, output, "slices", draw)


_one_mu_opt = mu_option(True, "Friction coefficient to show, one value; needed when the sweep has several.")
_color_opt = click.option("--color", type=click.Choice(list(plots.COLOR_LABELS)), default="winch_energy_J",
                          show_default=True, help="Column that colours the reachable targets (its unit is on the "
                          "colour bar).")


@plot.command("miss")
@_results_arg
@_one_mu_opt
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Config whose scene (obstacles) is drawn; default: the config stored with the sweep.")
@_output_opt
def miss_cmd(results, mu, config, output):
    """Miss-distance map of one mu: the smallest miss over Z of the targets not reached, with
    iso-lines at 5, 10, 25 and 50 cm and the frontier."""
    from ..report.plot_fields import plot_miss

    mus = _mus(mu)
    _sweep_view(results, config, output, "miss", lambda df, scene, anchors: plot_miss(df, mu=mus, scene=scene,
                                                                                anchors=anchors))


@plot.command("mu-threshold")
@_results_arg
@_output_opt
def mu_threshold_cmd(results, output):
    """Friction-threshold map of a friction study: per (X, Y) the smallest mu at which a
    target of that point is reachable."""
    from ..report.plot_fields import plot_mu_threshold

    _sweep_view(results, None, output, "mu-threshold", lambda df, scene, anchors: plot_mu_threshold(
        df, scene=scene, anchors=anchors))


@plot.command("volume")
@_results_arg
@_one_mu_opt
@_color_opt
@_output_opt
def volume_cmd(results, mu, color, output):
    """3-D view of the reachable volume of one mu: one voxel per reachable target."""
    from ..report.plot_volume import plot_volume

    mus = _mus(mu)
    _sweep_view(results, None, output, "volume", lambda df, scene, anchors: plot_volume(df, mu=mus, color=color,
                                                                                    anchors=anchors))


@plot.command("friction")
@_results_arg
@_output_opt
def friction_cmd(results, output):
    """Reachable share, reachable area (X-Y projection) and median winch energy against mu;
    the same numbers are written beside the figure as <figure stem>.csv and .md."""
    out = _output(output, results, "friction")
    df = load_dataset(results)
    summary = plots.friction_summary(df)
    fig = plots.plot_friction(summary, df)
    written = [_save(fig, out)]
    csv_path, md_path = out.with_suffix(".csv"), out.with_suffix(".md")
    for p in (csv_path, md_path):
        check_output_file(p)
    try:
        summary.to_csv(csv_path, index=False, float_format="%.6g")
        md_path.write_text(plots.summary_markdown(summary), encoding="utf-8")
    except OSError as exc:
        raise OutputError(csv_path.parent, exc) from None
    _written(*written, csv_path, md_path)


@plot.command("jump")
@click.argument("plan_path", metavar="PLAN.json", type=click.Path(path_type=Path))
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Config of the plan's scene (obstacles drawn, clearances replayed) and robot parameters.")
@click.option("-o", "--output", type=click.Path(path_type=Path), default=None,
              help="Figure file; .png, .pdf or .svg.  Default: <plan file stem>-jump.png here.")
def jump_cmd(plan_path, config, output):
    """The trajectory figure of one plan (solve --json): 3-D path with wall, anchor, obstacles
    and friction wedge; Fr(t); the error between the planned path and its replay over time.
    The plan is checked as `validate` checks it (types, bounds, size)."""
    out = Path(output) if output is not None else Path(f"{Path(plan_path).stem}-jump.png")
    check_output_file(out)
    plots.figure_format(out)  # a bad extension fails before any work
    from ..jump.plan_check import check_plan

    plan = load_plan(plan_path)
    check_plan(plan, need_path=True, need_jump=True)  # the check `validate` makes, and the keys drawing needs
    scene = params = None
    if config is not None:
        from ..config import load_config

        cfg = load_config(config)
        scene, params = cfg.scene, cfg.robot
    fig = plots.plot_jump(plan, scene=scene, params=params)
    _written(_save(fig, out))


@plot.command("targets")
@click.argument("plan_paths", metavar="PLAN.json...", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--config", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Config whose scene (the pillar) is drawn.")
@click.option("-o", "--output", type=click.Path(path_type=Path), default=Path("targets.png"), show_default=True,
              help="Figure file (.png, .pdf, .svg).")
def targets_cmd(plan_paths, config, output):
    """The paper's targets figure: several plans' paths around the pillar, with friction wedges
    (e.g. Table III's exp1..exp4, from solve --experiment NAME --json)."""
    from ..report.paper_figures import plot_targets

    check_output_file(output)
    plots.figure_format(output)
    scene = None
    if config is not None:
        from ..config import load_config

        scene = load_config(config).scene
    plans = [(Path(p).stem, load_plan(p)) for p in plan_paths]
    _written(_save(plot_targets(plans, scene), output))


def load_plan(path: Path) -> dict:
    """A plan dict from a ``solve --json`` file (bounded in size and nesting)."""
    from ..jump.plan_check import read_plan_json

    plan = read_plan_json(path)
    if not isinstance(plan, dict):
        raise InputError("PLAN.json", str(path), "one JSON object (a plan of solve --json)")
    return plan


@plot.command("wall")
@_results_arg
@_one_mu_opt
@_color_opt
@click.option("--misses", is_flag=True, help="Colour the targets not reached by their miss distance.")
@click.option("--view", type=click.Choice(["front", "3d"]), default="front", show_default=True,
              help="front: the map facing the wall; 3d: the wall with one replayed jump.")
@click.option("--target", nargs=3, type=float, default=None, metavar="X Y Z",
              help="3d: the reachable target nearest this point (X, Y, Z) [m] (default: the median-energy one).")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Config of the wall; default: the config stored with the sweep.")
@_output_opt
def wall_cmd(results, mu, color, misses, view, target, config, output):
    """Targets on the wall seen facing it (Y right, Z up) on the relief, or a 3-D view of the
    wall with one planned jump (clio_reach.report.wall_maps)."""
    from ..report import wall_maps
    from ..config import load_config, load_config_text
    from ..sweeps.store import dataset_metadata

    out = _output(output, results, "wall" if view == "front" else "wall-3d")
    df = load_dataset(results)
    if config is not None:
        cfg = load_config(config)
    else:
        text = (dataset_metadata(Path(results)) or {}).get("config_toml")
        if not text:
            raise InputError("--config", "(missing)", "the sweep's config (none is stored with the dataset)")
        cfg = load_config_text(text)
    anchors = config_anchors(cfg)
    if view == "front":
        fig = wall_maps.plot_wall(df, cfg.scene, mu=mu, color=color, misses=misses, anchors=anchors,
                                  p0=np.asarray(cfg.p0_m, float))
    else:
        from ..fullbody.validate import plan_from_row
        from ..jump.simulate import replay_plan

        row = wall_maps.pick_row(df, mu, target)
        plan = plan_from_row(row)   # every rope's Fr and the 3-D push when the row has them
        rep = replay_plan(plan, cfg.scene, cfg.robot)
        fig = wall_maps.plot_wall_3d(cfg.scene, rep.x, plan["p0_m"], plan["target_m"], anchors,
                                     title=f"jump to (X, Y, Z) = ({row['x_m']:.2f}, {row['y_m']:g}, {row['z_m']:g}) m, "
                                           f"μ = {row['mu']:g}, {row['winch_energy_J']:.0f} J")
    _written(_save(fig, out))


@plot.command("study")
@_results_arg
@click.option("--reference", type=click.Path(path_type=Path), default=None,
              help="A dataset folder drawn as a dashed line (e.g. results/one-vs-two-ropes/ropes=1, the single rope).")
@click.option("--reference-label", default="single rope", show_default=True, help="The reference's legend label.")
@click.option("--quantity", type=click.Choice(["reachable", "area", "wall-area", "volume", "energy"]), default=None,
              help="What to draw: the reachable count, the top-view area [m²], the wall area [m²], the volume [m³] "
                   "or the median winch energy [J] (default: wall-area for targets on a wall, area for one "
                   "height, else volume).")
@_output_opt
def study_cmd(results, reference, reference_label, quantity, output):
    """A quantity of each value's dataset against the study value of a study folder
    ([sweep.study]), one point per value; the same numbers are written beside the figure as
    <figure stem>.csv and .md."""
    from ..sweeps.study import load_study, read_study_metadata, summarise_study, wall_area_m2
    from ..report.plot_study_area import default_quantity, plot_study_area, study_table
    from ..sweeps.summary import summarise

    out = _output(output, results, "study")
    meta = read_study_metadata(results)
    if meta is None:
        raise InputError("PATH", str(results), "a study folder (a sweep of a config with [sweep.study])")
    column = meta["column"]
    rows = load_study(results)
    table = summarise_study(rows, column)
    quantity = quantity or default_quantity(rows, column)
    ref = None
    if reference is not None:
        rdf = load_dataset(reference)
        ref = summarise(rdf)
        ref["reachable_wall_area_m2"] = [wall_area_m2(rdf[rdf["mu"].astype(float).round(KEY_DECIMALS) == key_round(m)])
                                         for m in ref["mu"]]
    fig = plot_study_area(table, column, ref, reference_label, quantity)
    written = [_save(fig, out)]
    t = study_table(table, column, ref, reference_label)
    for p in _table_files(out):
        check_output_file(p)
    _written(*written, *_write_table(t, out))


@plot.command("reach")
@click.argument("graph_dirs", nargs=-1, required=True, type=click.Path(path_type=Path), metavar="GRAPH_DIR...")
@click.option("--from", "starts", nargs=2, type=float, multiple=True, required=True, metavar="Y Z",
              help="The start patch [m] of each graph, in their order (once per GRAPH_DIR).")
@click.option("--label", "labels", multiple=True, help="Each graph's label (default: its name).")
@click.option("--max-jumps", type=int, default=4, show_default=True, metavar="K", help="k = 1 ... K jumps.")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="Figure file (.png, .pdf, .svg).")
def reach_cmd(graph_dirs, starts, labels, max_jumps, output):
    """The wall area reached in at most 1, 2, ... K jumps from a start patch over each jump graph
    (clio-reach graph), against k, with each graph's allowed area; the table is written beside the
    figure as <figure stem>.csv and .md."""
    import pandas as pd

    from ..report.plot_route import plot_reach
    from ..sweeps.route import MAX_JUMPS, reach_table

    check_output_file(output)
    plots.figure_format(output)
    if len(starts) != len(graph_dirs):
        raise InputError("--from", f"{len(starts)} start(s)", f"one Y Z per GRAPH_DIR ({len(graph_dirs)})")
    if labels and len(labels) != len(graph_dirs):
        raise InputError("--label", f"{len(labels)} label(s)", f"none, or one per GRAPH_DIR ({len(graph_dirs)})")
    if not 1 <= max_jumps <= MAX_JUMPS:
        raise InputError("--max-jumps", max_jumps, f"an integer from 1 to {MAX_JUMPS}")
    for p in _table_files(output):
        check_output_file(p)
    table = pd.concat([reach_table(d, tuple(s), max_jumps, label=labels[i] if labels else "")
                       for i, (d, s) in enumerate(zip(graph_dirs, starts))], ignore_index=True)
    written = [_save(plot_reach(table), output)]
    _written(*written, *_write_table(table, output))


def _table_files(figure: Path) -> tuple[Path, Path]:
    """The files of a figure's table: <figure stem>.csv and .md."""
    return figure.with_suffix(".csv"), figure.with_suffix(".md")


def _write_table(table, figure: Path) -> tuple[Path, Path]:
    """Write ``table`` beside ``figure`` (:func:`_table_files`) and return their paths."""
    from ..report.plot_study_area import table_markdown

    csv_path, md_path = _table_files(figure)
    try:
        table.to_csv(csv_path, index=False, float_format="%.6g")
        md_path.write_text(table_markdown(table), encoding="utf-8")
    except OSError as exc:
        raise OutputError(csv_path.parent, exc) from None
    return csv_path, md_path


@plot.command("route")
@click.argument("graph_dir", type=click.Path(path_type=Path))
@click.option("--from", "start", nargs=2, type=float, required=True, metavar="Y Z", help="The start patch [m].")
@click.option("--to", "goal", nargs=2, type=float, default=None, metavar="Y Z",
              help="The goal patch [m] (without it: the k-jump map from --from alone).")
@click.option("--minimize", default="energy", show_default=True, metavar="energy|jumps|time", help="The route's objective.")
@click.option("--max-jumps", type=int, default=None, metavar="K", help="At most K jumps.")
@mu_option(True, "Friction coefficient of the edges (default: the graph's only mu).")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="Figure file (.png, .pdf, .svg).")
def route_cmd(graph_dir, start, goal, minimize, max_jumps, mu, output):
    """A route over a jump graph (clio-reach graph) in front view: the patches coloured by the fewest
    jumps from --from, forbidden patches and regions and obstacle patches marked, the route's jumps
    as numbered arcs; with --to, a side view beside it (X-Z: the wall, the patches, every jump's
    replayed flight)."""

    from ..config import load_config_text
    from ..report.plot_route import plot_route
    from ..sweeps.graph import read_graph_meta
    from ..sweeps.route import find_route, jump_map

    check_output_file(output)
    plots.figure_format(output)
    m = jump_map(graph_dir, tuple(start), mu)
    r = None if goal is None else find_route(graph_dir, tuple(start), tuple(goal), minimize, max_jumps, m.mu)
    meta = read_graph_meta(graph_dir)
    text = meta.get("config_toml")
    cfg = load_config_text(text) if text else None
    regions = (tuple(tuple(map(tuple, b)) for b in meta.get("forbidden") or ()),
               tuple(tuple(map(tuple, p)) for p in meta.get("forbidden_polygons") or ()))
    fig = plot_route(m, r, config_anchors(cfg), params=None if cfg is None else cfg.robot, regions=regions,
                     scene=None if cfg is None else cfg.scene)
    _written(_save(fig, output))
    if r is not None and not r.found:
        click.echo(f"no route to ({r.goal[0]:g}, {r.goal[1]:g}) m: the map alone; the closest patch reached is "
                   f"({r.closest[0][0]:g}, {r.closest[0][1]:g}) m", err=True)
