"""The ``clio-reach`` command line.

Bad input (config fields, options, paths) is reported as one line naming the field, the value and
what is allowed, with exit code 2 and no traceback; so are click's own usage errors.  Warnings of
the package (a corrupt file skipped, a stale lock taken over, a worker that died) are printed as
``clio-reach: warning: ...`` lines.  Ctrl-C (or SIGTERM during a sweep) stops cleanly: finished
results are kept, one line says so, exit code 130 (143 for SIGTERM).
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import signal
import sys
import threading
import warnings

import click

from .. import __version__
from ..errors import InputError, OutputError
from ..keys import key_round


class Interrupted(KeyboardInterrupt):
    """A stop requested by a signal; ``code`` is the exit code (128 + the signal number)."""

    def __init__(self, code: int = 130):
        super().__init__(code)
        self.code = code


class _EchoHandler(logging.Handler):
    """Package warnings as one ``clio-reach: warning:`` line on the current stderr."""

    def emit(self, record):
        try:
            click.echo(f"clio-reach: {record.levelname.lower()}: {record.getMessage()}", err=True)
        except Exception:  # noqa: BLE001 - never let logging break a command
            self.handleError(record)


def _install_log_handler():
    log = logging.getLogger("clio_reach")
    if not any(isinstance(h, _EchoHandler) for h in log.handlers):
        log.addHandler(_EchoHandler(logging.WARNING))


# subcommands defined in other modules, imported only when they run (or show their --help):
# name -> (module, attribute, short help for `clio-reach --help`)
LAZY_COMMANDS = {
    "summary": ("clio_reach.cli.results", "summary", "Per mu: targets, verdicts, reachable share, area and volume, energy."),
    "export": ("clio_reach.cli.results", "export", "One flat file (CSV or Parquet) of a sweep's rows, for tools outside Python."),
    "plot": ("clio_reach.cli.plot", "plot", "Figures of a sweep (map, side, slices, miss, wall, volume, ...) or of plans (jump, targets)."),
    "compile": ("clio_reach.cli.compile", "compile_command", "Compile a config's NLPs into the cache (once, ~20 s each): later runs load them."),
    "validate": ("clio_reach.cli.fullbody", "validate", "Replay plans open loop (simplified model, --full-body: MuJoCo)."),
    "nightly": ("clio_reach.cli.nightly", "nightly", "Run the friction study and write a dated report; exit 1 on a regression."),
    "graph": ("clio_reach.cli.graph", "graph", "The jump graph of a wall: every verified jump between the [graph] landing patches."),
    "route": ("clio_reach.cli.graph", "route", "The best sequence of jumps between two patches over a stored graph."),
}


def _drop_store_warnings(showwarning):
    """A ``warnings.showwarning`` that drops the package's store warnings (they are logged once,
    as a ``clio-reach: warning:`` line) without importing the store (pyarrow, pandas) up front."""

    def show(message, category, *args, **kwargs):
        if category.__name__ == "StoreWarning" and category.__module__.startswith("clio_reach.sweeps."):
            return None
        return showwarning(message, category, *args, **kwargs)

    return show


class Main(click.Group):
    """The top-level group: lazy subcommands (``clio-reach --help`` imports no numerical
    library), and one-line errors with exit codes 2 (bad input) and 1 (a write failure)."""

    def list_commands(self, ctx):
        return sorted(set(super().list_commands(ctx)) | set(LAZY_COMMANDS))

    def get_command(self, ctx, name):
        if name in LAZY_COMMANDS and name not in self.commands:
            import importlib

            module, attr, _ = LAZY_COMMANDS[name]
            self.add_command(getattr(importlib.import_module(module), attr), name)
        return super().get_command(ctx, name)

    def format_commands(self, ctx, formatter):
        rows = []
        for name in self.list_commands(ctx):
            if name in LAZY_COMMANDS and name not in self.commands:
                rows.append((name, LAZY_COMMANDS[name][2]))
            else:
                cmd = self.commands[name]
                if not cmd.hidden:
                    rows.append((name, cmd.get_short_help_str(formatter.width - 6 - len(name))))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

    def invoke(self, ctx):
        _install_log_handler()
        # the words after `clio-reach` (click consumes them): the command a usage error belongs to
        words = [*getattr(ctx, "_protected_args", ()), *ctx.args]
        try:
            with warnings.catch_warnings():
                warnings.showwarning = _drop_store_warnings(warnings.showwarning)
                return super().invoke(ctx)
        except InputError as exc:
            click.echo(f"clio-reach: error: {exc}", err=True)
            ctx.exit(2)
        except OutputError as exc:
            click.echo(f"clio-reach: error: {exc}", err=True)
            ctx.exit(1)
        except click.exceptions.UsageError as exc:
            sub = exc.ctx.command_path if exc.ctx is not None else _failed_command(ctx, words)
            click.echo(f"clio-reach: error: {exc.format_message()} (see '{sub} --help')", err=True)
            ctx.exit(exc.exit_code)
        except KeyboardInterrupt as exc:
            code = getattr(exc, "code", 130)
            click.echo(f"clio-reach: interrupted{_signal_name(code)}", err=True)
            ctx.exit(code)


def _failed_command(ctx, words) -> str:
    """The command a usage error without a context belongs to (an error while a subcommand's
    options are parsed, or one its body raises): the main command followed by the subcommand
    names among its arguments, e.g. ``clio-reach plot wall``."""
    path, cmd = [ctx.command_path], ctx.command
    for word in words:
        sub = cmd.get_command(ctx, word) if isinstance(cmd, click.Group) else None
        if sub is None:
            break
        path.append(word)
        cmd = sub
    return " ".join(path)


def _signal_name(code: int) -> str:
    try:
        return f" ({signal.Signals(code - 128).name})"
    except ValueError:
        return ""


@contextlib.contextmanager
def _stop_on_sigterm():
    """SIGTERM (a batch scheduler, a shutdown) stops a sweep like Ctrl-C does."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        pool = sys.modules.get("clio_reach.sweeps.workers")
        if pool is not None:  # raised again if lost in a finalizer (workers.note_stop)
            pool.note_stop(128 + signum)
        raise Interrupted(128 + signum)

    old = signal.signal(signal.SIGTERM, handler)
    old_int = signal.getsignal(signal.SIGINT)
    if old_int is signal.default_int_handler:  # Ctrl-C likewise (not when SIGINT is ignored)
        signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
        if old_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, old_int)
        pool = sys.modules.get("clio_reach.sweeps.workers")
        if pool is not None:
            pool.forget_stop()


@click.group(cls=Main)
@click.version_option(__version__, prog_name="clio-reach")
def main():
    """Reachability analysis for the CLIO rope-aided climbing robot.

    \b
    One convention in every command:
      PATH          a dataset (sweep results folder) a command reads: the positional argument
      --out DIR     the dataset folder a command writes (sweep)
      -o FILE       a file a command writes (a figure: .png, .pdf, .svg; a table)
      --config F    a TOML config
      --target X Y Z  a target point [m] (solve, compile, plot wall --view 3d)
      --mu MU       friction coefficient(s): repeat (--mu 0.5 --mu 0.7) or comma-separate
                    (--mu 0.5,0.7); a command that shows or plans one takes one
      --color COL   the column that colours a figure (one of the choices its --help lists)
    Verdicts are those of the datasets: reachable, unreachable, solver_failed, timeout, error,
    excluded.
    """


def parse_values(values, fieldname: str, check) -> tuple:
    """The one convention for lists of values on the command line: a repeatable option whose
    every value may also be a comma list (``--mu 0.5 --mu 0.7`` = ``--mu 0.5,0.7``); each value is
    checked by ``check(float, fieldname)``; repeats are refused (they would be swept once)."""
    out = []
    for v in values:
        for part in str(v).split(","):
            part = part.strip()
            if not part:
                continue
            try:
                x = float(part)
            except ValueError:
                raise InputError(fieldname, part, f"numbers, e.g. {fieldname} 0.7 {fieldname} 0.9 "
                                 f"(or {fieldname} 0.7,0.9)") from None
            out.append(check(x, fieldname))
    if len({key_round(m) for m in out}) != len(out):
        raise InputError(fieldname, ",".join(f"{m:g}" for m in out), "distinct values")
    return tuple(out)


def mu_option(one: bool, help: str, param: str = "mu"):
    """The one ``--mu`` option of every command: friction coefficients as repeated values or a
    comma list (:func:`parse_values`: ``--mu 0.5 --mu 0.7`` = ``--mu 0.5,0.7``), each checked.  The
    command gets a tuple of floats; with ``one`` (a command that shows or plans one mu) a float, or
    None when none is given, and more than one is refused."""

    def parse(ctx, _param, values):
        from ..config import check_mu

        mus = parse_values(values, "--mu", check_mu)
        if not one:
            return mus
        if len(mus) > 1:
            raise InputError("--mu", ",".join(f"{m:g}" for m in mus), "one friction coefficient here")
        return mus[0] if mus else None

    return click.option("--mu", param, multiple=True, metavar="MU", callback=parse, help=help)


def _progress(progress, quiet: bool) -> bool | None:
    """Progress bars: --progress/--no-progress, else only when stderr is a terminal, so that logs
    get no carriage-return frames (False: plain progress lines instead,
    :mod:`clio_reach.sweeps.progress`); None with --quiet: neither."""
    if quiet:
        return None
    if progress is None:
        return sys.stderr.isatty()
    return progress


def _experiment(cfg, name):
    names = [e.name for e in cfg.experiments]
    for e in cfg.experiments:
        if e.name == name:
            return e
    raise InputError("--experiment", name, ", ".join(names) if names else
                     "a name of the config's [[experiments]] (this config has none)")


@main.command()
@click.option("--config", "config_path", required=True, type=click.Path(dir_okay=False),
              help="TOML config (e.g. configs/paper.toml).")
@click.option("--target", nargs=3, type=float, default=None, metavar="X Y Z", help="Target pf (X, Y, Z) [m].")
@click.option("--experiment", default=None, metavar="NAME",
              help="Plan the config's [[experiments]] entry NAME (its p0 and target), e.g. exp1 of "
                   "configs/experiments.toml; instead of --target/--from.")
@mu_option(True, "Friction coefficient, one value (default: the first of the config's sweep.mu).")
@click.option("--from", "p0", nargs=3, type=float, default=None, metavar="X0 Y0 Z0",
              help="Lift-off point p0 [m] (default: jump.p0_m).")
@click.option("--json", "as_json", is_flag=True, help="Print the plan as one JSON object.")
@click.option("--plot", "plot_file", type=click.Path(), default=None,
              help="Also draw the jump (3-D path, wall, obstacles, Fr(t)) into this .png/.pdf/.svg file "
                   "(written after the plan is printed).")
@click.option("--replay-gaussian", is_flag=True, help="Also replay a dirac plan with the gaussian thrust.")
@click.option("--patch-m", "patch_m", type=float, default=None, metavar="S",
              help="Land anywhere in the square of side S [m] around the target on the surface, the foot "
                   "within --foot-tol-m of it (as [sweep.surface_grid] patch_m; 0: the point; default: "
                   "the config's surface grid's patch_m). The target: the surface plus the standoff.")
@click.option("--foot-tol-m", "foot_tol_m", type=float, default=None, metavar="T",
              help="A patch's foot within T [m] of the surface (default: the config's foot_tol_m, 0.02).")
@click.option("--results", "results", type=click.Path(file_okay=False), default=None, metavar="DIR",
              help="Warm-start from the nearest reachable plan stored in this dataset (same model, "
                   "same mu), as its sweep did: reproduces the dataset's verdict.")
@click.option("--verbose", is_flag=True, help="Show IPOPT's output.")
def solve(config_path, target, experiment, mu, p0, as_json, plot_file, replay_gaussian, patch_m, foot_tol_m,
          results, verbose):
    """Plan one jump from p0 to TARGET as a sweep plans a target, replay it and verify it (exit 1
    when the target is not reachable)."""
    from ..config import check_mu, load_config
    from ..sweeps.solve import solve_target

    if plot_file is not None:
        from ..errors import check_output_file

        check_output_file(plot_file, "--plot")
        _figure_format(plot_file, "--plot")
    cfg = load_config(config_path)
    if experiment is not None:
        if target is not None or p0 is not None:
            raise InputError("--experiment", experiment, "either --experiment or --target/--from, not both")
        e = _experiment(cfg, experiment)
        target, p0 = e.target_m, e.p0_m
    elif target is None:
        raise click.UsageError("Missing option '--target' (or --experiment NAME).")
    mu = check_mu(mu) if mu is not None else cfg.sweep.mu[0]
    p0 = checked_jump(cfg, p0, target)
    if patch_m is None and foot_tol_m is not None:
        raise InputError("--foot-tol-m", foot_tol_m, "only with --patch-m S")
    patch = "grid"   # the config's patch, if its grid has one
    if patch_m is not None:
        from ..config import solve_patch

        patch = solve_patch(cfg, target, patch_m, foot_tol_m)
    from ..jump.compiled import deferred

    with deferred():   # the NLPs' compiles start once the plan is printed, not beside its solves
        plan = solve_target(cfg, p0, list(target), mu, patch, results, verbose, "--results")
        d = plan.as_dict()
        if replay_gaussian and plan.replay is not None:
            from ..jump.simulate import replay_plan

            rg = replay_plan(d, cfg.scene, cfg.robot, plan.thresholds_m, impulse_model="gaussian")
            d["gaussian_replay_error_m"] = rg.final_error_m
        # the plan first: a figure that cannot be written must not lose it
        click.echo(json.dumps(d) if as_json else format_plan_table(d, plan.verified, cfg.checks.verify_tol_m))
    if plot_file:
        from ..report.plots import plot_jump, save_figure

        fig = plot_jump(d, scene=cfg.scene, params=cfg.robot)
        try:
            save_figure(fig, plot_file)
        except OSError as exc:
            from ..errors import OutputError

            raise OutputError(plot_file, exc, "the plan was printed above") from None
    sys.exit(0 if plan.verdict == "reachable" else 1)


def checked_jump(cfg, p0, target) -> list:
    """The lift-off point p0 [m] of a jump to ``target`` [m] (``--from``; None: the config's
    jump.p0_m), both checked: finite, p0 a lift-off point, the target one to plan for (exit 2
    with one line naming --from or --target otherwise)."""
    from ..config import check_lift_off, check_target

    p0 = [float(v) for v in p0] if p0 else list(cfg.p0_m)
    if any(not math.isfinite(v) for v in list(p0) + list(target)):
        raise InputError("--target/--from", list(target), "finite numbers [m]")
    check_lift_off(p0, cfg.scene, cfg.robot, "--from", cfg.checks.landing_tol_m)
    check_target(target, cfg, p0=p0)
    return p0


def _figure_format(path, fieldname: str) -> str:
    """The figure format of ``path`` by its extension; the error names ``fieldname``."""
    from pathlib import Path

    ext = Path(path).suffix.lower().lstrip(".")
    formats = ("png", "pdf", "svg")
    if ext not in formats:
        raise InputError(fieldname, str(path), "a file name ending in " + ", ".join("." + e for e in formats))
    return ext


DEFAULT_SWEEP_CONFIG = "configs/paper.toml"  # sweep's --config when none is given (relative to the working folder)


@main.command()
@click.option("--config", "config_path", default=None, type=click.Path(dir_okay=False),
              help=f"TOML config of the sweep (without it: {DEFAULT_SWEEP_CONFIG}, and the sweep says so).")
@mu_option(False, "Friction coefficient(s), overriding sweep.mu: repeat (--mu 0.5 --mu 0.9) or comma-separate.",
           "mu_list")
@click.option("--jobs", type=int, default=None,
              help="Worker processes, 1 to 4 x the cores (default: sweep.jobs, where 0 means all cores).")
@click.option("--out", type=click.Path(), default=None, help="Dataset folder (default: results/<config name>).")
@click.option("--resume/--fresh", default=True, show_default=True,
              help="Skip the targets already stored for this config, or start over.")
@click.option("--backend", type=click.Choice(["loky", "dask"]), default=None, help="Parallel backend.")
@click.option("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786.")
@click.option("--max-targets", type=click.IntRange(min=1), default=None,
              help="Allow a sweep of more targets (all mu, both Y halves) than the default cap of 200000.")
@click.option("--progress/--no-progress", default=None,
              help="Progress bars (default: only when stderr is a terminal).")
@click.option("--refine", type=int, default=0, metavar="K",
              help="Then bisect every edge between a reachable and an unreachable grid neighbour K times "
                   "(0-10; a frontier 2^K times finer; resumable like the sweep).")
@click.option("--quiet", "-q", is_flag=True, help="No progress bars; print only the report's last line.")
@click.option("--grow/--no-grow", default=None,
              help="After the sweep, extend the grid layer by layer where reachable targets lie on its "
                   "edge, until the region closes or a limit stops it (default: sweep.grow).")
def sweep(config_path, mu_list, jobs, out, resume, backend, scheduler, max_targets, progress, quiet, refine, grow):
    """Sweep the config's target grid for every mu: plan, verify, store in Parquet.  A config
    with [sweep.study] is one sweep per study value, into OUT/<column>_<value>/."""
    import dataclasses
    from pathlib import Path

    from ..config import check_jobs, check_mu, load_config
    from ..sweeps.grow import format_grow_report
    from ..sweeps.refine import check_refine, format_refine
    from ..sweeps.run import check_run, run
    from ..sweeps.runner import format_report

    refine = check_refine(refine)
    if config_path is None:  # the default, said (a wrong one would blame a value the user never typed)
        click.echo(f"clio-reach: no --config given: using {DEFAULT_SWEEP_CONFIG}", err=True)
        if not Path(DEFAULT_SWEEP_CONFIG).is_file():
            raise InputError("--config", f"(not given; the default {DEFAULT_SWEEP_CONFIG} is not in {Path.cwd()})",
                             "the TOML config of the sweep, e.g. --config configs/paper.toml")
        config_path = DEFAULT_SWEEP_CONFIG
    cfg = load_config(config_path)
    if mu_list:
        mus = parse_values(mu_list, "--mu", check_mu)
        if not mus:
            raise InputError("--mu", ",".join(mu_list), "at least one friction coefficient >= 0")
        cfg = dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, mu=mus))
    if jobs is not None:
        check_jobs(jobs, "--jobs")
    check_run(cfg, jobs, backend, scheduler, max_targets, refine)
    out = Path(out) if out else Path("results") / cfg.name
    try:
        with _stop_on_sigterm():
            report = run(cfg, out, jobs=jobs or 0, fresh=not resume, progress=_progress(progress, quiet),
                         backend=backend, scheduler=scheduler, max_targets=max_targets, refine=refine, grow=grow,
                         echo=None if quiet else click.echo,
                         grow_echo=None if quiet else (lambda prefix, line: click.echo(prefix + line)))
    except KeyboardInterrupt as exc:
        code = getattr(exc, "code", 130)
        click.echo(f"clio-reach: interrupted{_signal_name(code)}; the finished targets are kept in "
                   f"{out}; run the same command again to resume", err=True)
        sys.exit(code)
    except OSError as exc:  # a full disk, a folder removed under our feet, ...
        click.echo(f"clio-reach: error: writing the results in {out} failed: {exc}; the finished "
                   "targets are kept; fix the cause and run the same command again to resume", err=True)
        sys.exit(1)
    texts = [("" if v is None else f"{cfg.study.column} = {v:g}:\n") + _with_refine(format_report(r), r, format_refine)
             for v, _, r in report.sweeps]
    if report.grows:
        if not quiet:
            click.echo("\n".join(texts))
        texts = [("" if v is None else f"{cfg.study.column} = {v:g}: ") + format_grow_report(g).splitlines()[-1]
                 for v, _, g in report.grows]
    click.echo(texts[-1].splitlines()[-1] if quiet else "\n".join(texts))
    for _, folder, _ in report.sweeps:  # a study: each value's dataset
        _warn_grid_edges(folder, cfg)
    if report.no_result:
        click.echo(f"clio-reach: error: {report.no_result}", err=True)
        sys.exit(1)


def _with_refine(text: str, report, format_refine) -> str:
    """The sweep report with the refinement's table (``--refine``) before its last line."""
    if not report.refine:
        return text
    lines = text.splitlines()
    return "\n".join(lines[:-1] + ["frontier refinement (bisections):", format_refine(report.refine), lines[-1]])


def _warn_grid_edges(out, cfg) -> None:
    """The sweep's last line: a warning when reachable targets lie on the grid's outer faces,
    naming the fields of ``cfg``'s grid table to widen."""
    from ..sweeps.grid_edges import edge_warning, grid_table
    from ..sweeps.store import load_results

    try:
        warning = edge_warning(load_results(out), grid_table(cfg))
    except (InputError, OSError, KeyError, ValueError):  # nothing stored: nothing to say
        return
    if warning:
        click.echo(warning)


def _vec(v) -> str:
    return "(" + ", ".join(f"{float(c):.3f}" for c in v) + ")"


def format_plan_table(d: dict, verified: bool | None = None, tol_m: float = 0.01) -> str:
    """The table ``solve`` prints (the p0, target and μ the user typed are not repeated), its
    verdict in the words of the datasets (:func:`clio_reach.status.verdict`: reachable,
    unreachable, solver_failed).  A plan that is not verified shows why and how far it misses
    the target, not the push and tf of an infeasible iterate."""
    if verified is None:
        verified = d.get("status") in ("verified", "reachable")
    if not verified:
        miss = d.get("miss_distance_m", math.nan)
        err = d.get("final_error_m", math.nan)
        finite = isinstance(miss, (int, float)) and math.isfinite(miss)
        why = ("no plan and no estimate" if not finite else
               f"out of reach: the best jump lands {miss:.3g} m from the target" if miss > tol_m else
               "the miss-distance OCP reaches the target but no start gave a verified plan")
        from ..status import verdict

        rows = [
            ("verdict", d.get("verdict") or verdict(False, False, miss if finite else math.nan, tol_m)),
            ("plan", d["status"] + (f" ({d['reason']})" if d.get("reason") else "")),
            ("why", why),
            ("solver status", str(d.get("solver_status", ""))),
            ("miss distance [m]", (f"{miss:.3f} (the closest the robot gets: miss-distance OCP)"
                                   if isinstance(miss, (int, float)) and math.isfinite(miss)
                                   else "not estimated (the miss-distance OCP failed too)")),
            ("replay |e_f| [m]", f"{err:.3e}" if isinstance(err, (int, float)) and math.isfinite(err) else "no replay"),
            ("iterations", str(d.get("iterations", ""))),
            ("attempts (start)", f"{d.get('attempts', '')} ({d.get('warm_start', '')})"),
            ("solve time [s]", f"{d.get('solve_time_s', math.nan):.4f}"),
        ]
        w = max(len(r[0]) for r in rows)
        return "\n".join(f"{k:<{w}}  {v}" for k, v in rows)
    rows = [
        ("verdict", f"reachable (the plan's replay lands within {tol_m:g} m of the target)"
                    + (f"; {d['reason']}" if d["reason"] else "")),
        ("solver status", d["solver_status"]),
        ("jump duration tf [s]", f"{d['tf_s']:.4f}"),
        ("push Fu: normal Fun [N]", f"{d['fun_N']:.2f}"),
        ("push Fu: tangent Fut [N]", f"{d['fut_N']:.2f}"),
        ("kinetic energy at landing K(tf) [J]", f"{d['kf_J']:.2f}"),
        ("winch energy [J]", f"{d['winch_energy_J']:.2f}"),
        ("  motor / brake [J]", f"{d['winch_motor_J']:.2f} / {d['winch_brake_J']:.2f}"),
        ("winch effort [W^2 s]", f"{d['winch_effort']:.4g}"),
        ("|e_f| [m]" if not d.get("patch_m") else "|e_f| to the patch [m]", f"{d['final_error_m']:.3e}"),
        ("|e_f| / jump [%]", f"{d['final_error_pct']:.2e}"),
        ("min clearance [m]", f"{d['min_clearance_m']:.4f}"),
        ("iterations", str(d["iterations"])),
        ("attempts (start)", f"{d['attempts']} ({d['warm_start']})"),
        ("solve time [s]", f"{d['solve_time_s']:.4f}"),
    ]
    if "gaussian_replay_error_m" in d:
        rows.append(("gaussian replay |e_f| [m]", f"{d['gaussian_replay_error_m']:.4g}"))
    if d.get("patch_m"):
        p = d.get("patch") or {}
        rows.insert(1, ("landing patch", f"side {d['patch_m']:g} m, the foot within {p.get('foot_tol_m', math.nan):g} m "
                                         f"of '{p.get('surface', '?')}'; lands at {_vec(d.get('land_foot_m', d['land_m']))}"))
    w = max(len(r[0]) for r in rows)
    return "\n".join(f"{k:<{w}}  {v}" for k, v in rows)


if __name__ == "__main__":  # pragma: no cover
    main()
