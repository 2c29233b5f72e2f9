"""``clio-reach graph`` (the jump graph of a wall: every verified jump between the landing patches
of a config's ``[graph]``, :mod:`clio_reach.sweeps.graph`) and ``clio-reach route`` (the best
sequence of jumps over a stored graph, :mod:`clio_reach.sweeps.route`)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import click

from ..errors import InputError
from . import _progress, _signal_name, _stop_on_sigterm, mu_option, parse_values


@click.command()
@click.option("--config", "config_path", required=True, type=click.Path(dir_okay=False),
              help="TOML config with a [graph] table (the landing patches).")
@click.option("--out", type=click.Path(), required=True, help="The graph folder written (resumed when it exists).")
@click.option("--jobs", type=int, default=None, help="Worker processes (default: sweep.jobs, else all cores).")
@mu_option(False, "Friction coefficient(s), overriding sweep.mu.", param="mu_list")
@click.option("--backend", type=click.Choice(["loky", "dask"]), default=None, help="Parallel backend.")
@click.option("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786.")
@click.option("--progress/--no-progress", default=None, help="Progress bars (default: when stderr is a terminal).")
@click.option("--quiet", "-q", is_flag=True, help="Print only the last line.")
def graph(config_path, out, jobs, mu_list, backend, scheduler, progress, quiet):
    """Build (or resume) the jump graph of the config's [graph] lattice into OUT: for each lift-off
    node the jumps to the other nodes, grown outward until the reachable region closes, one row
    per edge tried (a sweep dataset per lift-off node, readable by pandas.read_parquet(OUT))."""
    import dataclasses

    from ..config import check_jobs, load_config
    from ..sweeps.graph import build_graph, format_graph_report

    cfg = load_config(config_path)
    if cfg.graph is None:
        raise InputError("--config", str(config_path), "a config with a [graph] table (y_m, z_m: the landing patches)")
    if mu_list:
        cfg = dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, mu=mu_list))
    if jobs is not None:
        check_jobs(jobs, "--jobs")
    if scheduler and (backend or cfg.sweep.backend) != "dask":
        raise InputError("--scheduler", scheduler, "an address only with --backend dask (or sweep.backend = 'dask')")
    bars = _progress(progress, quiet)
    try:
        with _stop_on_sigterm():
            report = build_graph(cfg, Path(out), jobs=jobs or 0, progress=bool(bars), backend=backend,
                                 scheduler=scheduler, echo=None if quiet else click.echo)
    except KeyboardInterrupt as exc:
        code = getattr(exc, "code", 130)
        click.echo(f"clio-reach: interrupted{_signal_name(code)}; the edges planned are kept in {out}; "
                   "run the same command again to resume", err=True)
        sys.exit(code)
    except OSError as exc:
        click.echo(f"clio-reach: error: writing the graph in {out} failed: {exc}; the edges planned are kept; "
                   "fix the cause and run the same command again to resume", err=True)
        sys.exit(1)
    click.echo(format_graph_report(report))


@click.command()
@click.argument("path", type=click.Path(path_type=Path))
@click.option("--from", "start", nargs=2, type=float, required=True, metavar="Y Z", help="The start patch (a node) [m].")
@click.option("--to", "goal", nargs=2, type=float, default=None, metavar="Y Z", help="The goal patch (a node) [m].")
@click.option("--minimize", default="energy", show_default=True, metavar="energy|jumps|time",
              help="What the route minimises: the winch energy [J], the number of jumps, the flight time [s].")
@click.option("--max-jumps", type=int, default=None, metavar="K", help="At most K jumps.")
@mu_option(True, "Friction coefficient of the edges (default: the graph's only mu).")
@click.option("--reach", is_flag=True,
              help="Instead of one route: the k-jump map from --from (the patches and wall area reached in <= k jumps).")
@click.option("--replay", is_flag=True,
              help="Replay the route end to end: each jump planned again from the previous replayed landing "
                   "(exit 1 when it is not certified).")
@click.option("--json", "as_json", is_flag=True, help="Print the route (or the map) as one JSON object.")
def route(path, start, goal, minimize, max_jumps, mu, reach, replay, as_json):
    """The best sequence of jumps from one patch to another over the stored jump graph PATH (exact:
    Dijkstra over its verified edges; forbidden patches are never a landing).  Exit 1 when no route
    exists (within --max-jumps), naming the closest patch reached.  With --reach: the fewest jumps
    to every patch and the wall area reached in <= 1, 2, 3 ... jumps."""
    import json

    from ..sweeps.route import find_route, jump_map

    if reach:
        if goal is not None:
            raise InputError("--to", list(goal), "no --to with --reach (the map covers every patch)")
        m = jump_map(path, tuple(start), mu)
        table = m.reach_by_jumps(max_jumps)
        if as_json:
            click.echo(json.dumps({"from_m": list(m.start), "mu": m.mu, "cell_area_m2": m.cell_area_m2,
                                   "reach": table.to_dict(orient="records"),
                                   "nodes": json.loads(m.nodes.to_json(orient="records"))}))
        else:
            click.echo(f"from ({m.start[0]:g}, {m.start[1]:g}) m at mu = {m.mu:g} (patches of {m.cell_area_m2:g} m², "
                       "the start not counted):")
            click.echo(table.to_string(index=False))
        return
    if goal is None:
        raise InputError("--to", "(missing)", "Y Z of the goal patch (or --reach for the k-jump map)")
    r = find_route(path, tuple(start), tuple(goal), minimize, max_jumps, mu)
    if r.note:
        click.echo(f"clio-reach: note: {r.note}", err=True)
    rep = None
    if replay and r.found:
        from ..sweeps.route_replay import replay_route

        rep = replay_route(path, r)
    if as_json:
        d = r.as_dict()
        if rep is not None:
            d["replay"] = rep.as_dict()
        click.echo(json.dumps(d))
    else:
        click.echo(format_route(r))
        if rep is not None:
            click.echo(format_replay(rep))
    if rep is not None and not rep.certified:
        click.echo("clio-reach: the route replayed end to end is not certified (see the replay's lines)", err=True)
        sys.exit(1)
    if not r.found:
        cy, cz = r.closest[0]
        within = "" if max_jumps is None else f" within {max_jumps} jump(s)"
        click.echo(f"clio-reach: no route from ({r.start[0]:g}, {r.start[1]:g}) to ({r.goal[0]:g}, {r.goal[1]:g}) m"
                   f"{within} at mu = {r.mu:g}; the closest patch reached is ({cy:g}, {cz:g}) m, "
                   f"{r.closest[1]:.3g} m from the goal", err=True)
        sys.exit(1)


def format_route(r) -> str:
    """The route as a table: one line per jump and the totals."""
    head = (f"route ({r.start[0]:g}, {r.start[1]:g}) -> ({r.goal[0]:g}, {r.goal[1]:g}) m, minimize {r.minimize}, "
            f"mu = {r.mu:g}" + ("" if r.max_jumps is None else f", at most {r.max_jumps} jump(s)"))
    if not r.found:
        return head + ": no route"
    lines = [head, f"{'#':>3}  {'from (Y, Z) [m]':>16}  {'to (Y, Z) [m]':>16}  {'tf [s]':>7}  {'winch [J]':>9}  "
                   f"{'cost':>6}  {'|e_f| [m]':>9}  status"]
    for k, j in enumerate(r.jumps, 1):
        fy, fz = j["from_m"]
        ty, tz = j["to_m"]
        err = j["final_error_m"]
        lines.append(f"{k:>3}  {f'({fy:g}, {fz:g})':>16}  {f'({ty:g}, {tz:g})':>16}  {j['tf_s']:>7.3f}  "
                     f"{j['winch_energy_J']:>9.2f}  {j['landing_cost']:>6.3g}  "
                     f"{(err if err is not None else math.nan):>9.2e}  {j['status']}")
    t = r.totals()
    lines.append(f"total: {t['jumps']} jump(s), winch energy {t['winch_energy_J']:.2f} J, flight time {t['tf_s']:.3f} s, "
                 f"landing cost {t['landing_cost']:.3g}")
    return "\n".join(lines)


def format_replay(rep) -> str:
    """The route replayed end to end: one line per jump (its verdict, where it landed, how far
    from the node's point) and whether it is certified."""
    lines = ["replayed end to end (each jump from the previous replayed landing):"]
    for k, j in enumerate(rep.jumps, 1):
        lines.append(f"{k:>3}  from ({j.p0_m[0]:.4f}, {j.p0_m[1]:.4f}, {j.p0_m[2]:.4f}) m: {j.status}, lands "
                     f"{j.error_m:.2e} m from the patch's point, {j.winch_energy_J:.2f} J ({j.warm_start})")
    verdict = "certified" if rep.certified else "NOT certified"
    lines.append(f"{verdict}: every jump verified and the last landing {rep.final_error_m:.2e} m from the goal "
                 f"(tolerance {rep.tol_m:g} m)" if rep.certified else
                 f"{verdict}: a jump did not verify, or the last landing is farther than {rep.tol_m:g} m from the goal")
    return "\n".join(lines)
