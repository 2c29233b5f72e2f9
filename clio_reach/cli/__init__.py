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
    "plot": ("clio_reach.cli.plot", "plot", "Figures of sweeps (map, side, slices, friction) and plans (jump, targets)."),
    "compile": ("clio_reach.cli.compile", "compile_command", "Compile a config's NLPs into the cache (once, ~20 s each): later runs load them."),
    "validate": ("clio_reach.fullbody.cli", "validate", "Replay plans open loop (simplified model, --full-body: MuJoCo)."),
    "nightly": ("clio_reach.report.nightly", "nightly", "Run the friction study and write a dated report; exit 1 on a regression."),
}


def _drop_store_warnings(showwarning):
    """A ``warnings.showwarning`` that drops the package's store warnings (they are logged once,
    as a ``clio-reach: warning:`` line) without importing the store (pyarrow, pandas) up front."""

    def show(message, category, *args, **kwargs):
        if category.__name__ == "StoreWarning" and category.__module__ == "clio_reach.sweeps.store":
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
            sub = exc.ctx.command_path if exc.ctx is not None else "clio-reach"
            click.echo(f"clio-reach: error: {exc.format_message()} (see '{sub} --help')", err=True)
            ctx.exit(exc.exit_code)
        except KeyboardInterrupt as exc:
            code = getattr(exc, "code", 130)
            click.echo(f"clio-reach: interrupted{_signal_name(code)}", err=True)
            ctx.exit(code)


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
        raise Interrupted(128 + signum)

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@click.group(cls=Main)
@click.version_option(__version__, prog_name="clio-reach")
def main():
    """Reachability analysis for the CLIO rope-aided climbing robot."""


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
    if len({round(m, 6) for m in out}) != len(out):
        raise InputError(fieldname, ",".join(f"{m:g}" for m in out), "distinct values")
    return tuple(out)


def _progress(progress, quiet: bool) -> bool:
    """Progress bars: --progress/--no-progress, else only when stderr is a terminal (never with
    --quiet), so that logs get no carriage-return frames."""
    if quiet:
        return False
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
@click.option("--target", nargs=3, type=float, default=None, metavar="X Y Z", help="Target pf [m].")
@click.option("--experiment", default=None, metavar="NAME",
              help="Plan the config's [[experiments]] entry NAME (its p0 and target), e.g. exp1 of "
                   "configs/experiments.toml; instead of --target/--from.")
@click.option("--mu", type=float, default=None, help="Friction coefficient, one value (default: first of sweep.mu).")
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
@click.option("--verbose", is_flag=True, help="Show IPOPT's output.")
def solve(config_path, target, experiment, mu, p0, as_json, plot_file, replay_gaussian, patch_m, foot_tol_m,
          verbose):
    """Plan one jump from p0 to TARGET, replay it and verify it (exit 1 when it is not verified)."""
    from ..config import check_mu, load_config, make_planner, one_jump_config

    if plot_file is not None:
        from ..errors import check_output_file

        check_output_file(plot_file, "--plot")
        _figure_format(plot_file, "--plot")
    cfg = one_jump_config(load_config(config_path))   # IPOPT alone: no fatrop solve can hang here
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
    if patch_m is None:
        planner = make_planner(cfg, verbose=verbose)   # the config's patch, if its grid has one
    else:
        from ..config import solve_patch

        planner = make_planner(cfg, verbose=verbose, patch=solve_patch(cfg, target, patch_m, foot_tol_m))
    plan = planner.plan(p0, list(target), mu)
    d = plan.as_dict()
    if not plan.verified:
        d["miss_distance_m"] = _miss_distance(planner, p0, target, mu)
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
    sys.exit(0 if plan.verified else 1)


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


def _miss_distance(planner, p0, target, mu) -> float:
    """How far the robot gets from ``target`` at best [m]: the miss-distance OCP (terminal
    constraint as a cost, always feasible), as the sweep's screen measures it -- the last node
    of an infeasible iterate of the exact problem says nothing.  NaN when it fails too."""
    import math as _math

    miss = planner.plan(p0, list(target), mu, mode="miss")
    ok = miss.solver_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    return float(miss.miss_distance_m) if ok and _math.isfinite(miss.miss_distance_m) else _math.nan


def _figure_format(path, fieldname: str) -> str:
    """The figure format of ``path`` by its extension; the error names ``fieldname``."""
    from pathlib import Path

    ext = Path(path).suffix.lower().lstrip(".")
    formats = ("png", "pdf", "svg")
    if ext not in formats:
        raise InputError(fieldname, str(path), "a file name ending in " + ", ".join("." + e for e in formats))
    return ext


@main.command()
@click.option("--config", "config_path", default="configs/paper.toml", show_default=True,
              type=click.Path(dir_okay=False), help="TOML config of the sweep.")
@click.option("--mu", "mu_list", multiple=True, metavar="MU",
              help="Friction coefficient(s), overriding sweep.mu: repeat (--mu 0.5 --mu 0.9) or comma-separate.")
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
    with [sweep.study] is one sweep per study value, into OUT/<column>=<value>/."""
    import dataclasses
    from pathlib import Path

    from ..config import MAX_TARGETS, check_jobs, check_mu, check_sweep_size, load_config
    from ..sweeps.refine import check_refine, format_refine, run_refine
    from ..sweeps.runner import format_report, run_sweep

    refine = check_refine(refine)
    cfg = load_config(config_path)
    if mu_list:
        mus = parse_values(mu_list, "--mu", check_mu)
        if not mus:
            raise InputError("--mu", ",".join(mu_list), "at least one friction coefficient >= 0")
        cfg = dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, mu=mus))
    if jobs is not None:
        check_jobs(jobs, "--jobs")
    if cfg.sweep.grid is None:
        raise InputError("sweep.grid", "(missing)", "a [sweep.grid] table with x_m, y_m, z_m")
    max_targets = max_targets or MAX_TARGETS
    check_sweep_size(cfg, max_targets)
    if scheduler and (backend or cfg.sweep.backend) != "dask":
        raise InputError("--scheduler", scheduler, "an address only with --backend dask "
                         "(or sweep.backend = 'dask')")
    out = Path(out) if out else Path("results") / cfg.name
    kw = dict(jobs=jobs or 0, fresh=not resume, progress=_progress(progress, quiet), backend=backend,
              scheduler=scheduler, max_targets=max_targets)
    try:
        with _stop_on_sigterm():
            if cfg.study is not None:  # one sweep per study value (clio_reach.sweeps.study)
                from ..sweeps.study import run_study

                reports = run_study(cfg, out, echo=(lambda s: None) if quiet else click.echo, refine=refine, **kw)
            else:
                reports = [(None, run_sweep(cfg, out, **kw))]
                if refine:  # the frontier, bisected (clio_reach.sweeps.refine)
                    reports[0][1].refine = run_refine(cfg, out, refine, **kw)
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
             for v, r in reports]
    if grow if grow is not None else (cfg.sweep.grow is not None and cfg.sweep.grow.enabled):
        if not quiet:
            click.echo("\n".join(texts))
        texts = _grow(cfg, out, quiet, kw)
    click.echo(texts[-1].splitlines()[-1] if quiet else "\n".join(texts))
    for v, _ in reports:  # a study: each value's dataset
        _warn_grid_edges(out if v is None else out / cfg.study.folder(v), cfg)
    solved = sum(r.solved_now for _, rep in reports for r in rep.per_mu)
    lost = sum(r.targets_lost for _, rep in reports for r in rep.per_mu)
    if lost and not solved:
        click.echo(f"clio-reach: error: none of the {lost} target(s) planned in this run got a result "
                   "(every one was stopped or failed; see the reasons in the dataset)", err=True)
        sys.exit(1)


def _grow(cfg, out, quiet, kw) -> list:
    """``sweep --grow``: grow the grid of each dataset (a study: each value's) until its region
    closes (:mod:`clio_reach.sweeps.grow`), a line per round as it ends; returns the closing
    line of each dataset."""
    from ..sweeps.grow import GrowSettings, format_grow_report, grow_sweep

    settings = cfg.sweep.grow or GrowSettings()
    if cfg.study is not None:
        import dataclasses

        from ..sweeps.study import variant_configs

        runs = [(c, out / cfg.study.folder(v), f"{cfg.study.column} = {v:g}: ")
                for v, c in variant_configs(cfg)]
        runs = [(dataclasses.replace(c, sweep=dataclasses.replace(c.sweep, mu=cfg.sweep.mu)), o, p)
                for c, o, p in runs]
    else:
        runs = [(cfg, out, "")]
    kw = {k: v for k, v in kw.items() if k != "fresh"}
    texts = []
    try:
        with _stop_on_sigterm():
            for c, o, prefix in runs:
                rep = grow_sweep(c, o, settings=settings,
                                 echo=None if quiet else (lambda line, p=prefix: click.echo(p + line)), **kw)
                texts.append(prefix + format_grow_report(rep).splitlines()[-1])
    except KeyboardInterrupt as exc:
        code = getattr(exc, "code", 130)
        click.echo(f"clio-reach: interrupted{_signal_name(code)}; the finished targets are kept in "
                   f"{out}; run the same command again to resume", err=True)
        sys.exit(code)
    return texts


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
    """The table ``solve`` prints.  A plan that is not verified shows why and how far it misses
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
        rows = [
            ("status", d["status"] + (f" ({d['reason']})" if d.get("reason") else "")),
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
        ("status", d["status"] + (f" ({d['reason']})" if d["reason"] else "")),
        ("solver status", d["solver_status"]),
        ("tf [s]", f"{d['tf_s']:.4f}"),
        ("Fun [N]", f"{d['fun_N']:.2f}"),
        ("Fut [N]", f"{d['fut_N']:.2f}"),
        ("K(tf) [J]", f"{d['kf_J']:.2f}"),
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
