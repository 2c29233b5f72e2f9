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

from . import __version__
from .errors import InputError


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


class Main(click.Group):
    def invoke(self, ctx):
        from .store import StoreWarning

        _install_log_handler()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", StoreWarning)  # logged once, by the handler
                return super().invoke(ctx)
        except InputError as exc:
            click.echo(f"clio-reach: error: {exc}", err=True)
            ctx.exit(2)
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


def _vec(name, values):
    return [float(v) for v in values]


@main.command()
@click.option("--config", "config_path", required=True, type=click.Path(dir_okay=False),
              help="TOML config (e.g. configs/paper.toml).")
@click.option("--target", nargs=3, type=float, required=True, metavar="X Y Z", help="Target pf [m].")
@click.option("--mu", type=float, default=None, help="Friction coefficient (default: first of sweep.mu).")
@click.option("--from", "p0", nargs=3, type=float, default=None, metavar="X0 Y0 Z0",
              help="Lift-off point p0 [m] (default: jump.p0_m).")
@click.option("--json", "as_json", is_flag=True, help="Print the plan as one JSON object.")
@click.option("--plot", "plot_file", type=click.Path(dir_okay=False), default=None,
              help="Draw the jump (3-D path, wall, obstacles, Fr(t)) into this file.")
@click.option("--replay-gaussian", is_flag=True, help="Also replay a dirac plan with the gaussian thrust.")
@click.option("--verbose", is_flag=True, help="Show IPOPT's output.")
def solve(config_path, target, mu, p0, as_json, plot_file, replay_gaussian, verbose):
    """Plan one jump from p0 to TARGET, replay it and verify it."""
    from .config import check_lift_off, check_mu, check_target, load_config, make_planner

    cfg = load_config(config_path)
    mu = check_mu(mu) if mu is not None else cfg.sweep.mu[0]
    p0 = _vec("--from", p0) if p0 else list(cfg.p0_m)
    if any(not math.isfinite(v) for v in list(p0) + list(target)):
        raise InputError("--target/--from", list(target), "finite numbers [m]")
    check_lift_off(p0, cfg.scene, cfg.robot, "--from", cfg.checks.landing_tol_m)
    check_target(target, cfg)
    planner = make_planner(cfg, verbose=verbose)
    plan = planner.plan(p0, list(target), mu)
    d = plan.as_dict()
    if replay_gaussian and plan.replay is not None:
        from .simulate import replay_plan

        rg = replay_plan(d, cfg.scene, cfg.robot, plan.thresholds_m, impulse_model="gaussian")
        d["gaussian_replay_error_m"] = rg.final_error_m
    if plot_file:
        from .plots import save_figure, plot_jump

        save_figure(plot_jump(d, scene=cfg.scene, params=cfg.robot), plot_file)
    if as_json:
        click.echo(json.dumps(d))
    else:
        click.echo(format_plan_table(d))
    sys.exit(0 if plan.verified else 1)


@main.command()
@click.option("--config", "config_path", default="configs/paper.toml", show_default=True,
              type=click.Path(dir_okay=False), help="TOML config of the sweep.")
@click.option("--mu", "mu_list", default=None, help="Friction coefficients, comma separated (overrides sweep.mu).")
@click.option("--jobs", type=int, default=None, help="Worker processes (default: sweep.jobs, 0 = all cores).")
@click.option("--out", type=click.Path(), default=None, help="Dataset folder (default: results/<config name>).")
@click.option("--resume/--fresh", default=True, show_default=True,
              help="Skip the targets already stored for this config, or start over.")
@click.option("--backend", type=click.Choice(["loky", "dask"]), default=None, help="Parallel backend.")
@click.option("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786.")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Progress bar.")
def sweep(config_path, mu_list, jobs, out, resume, backend, scheduler, progress):
    """Sweep the config's target grid for every mu: plan, verify, store in Parquet."""
    import dataclasses
    from pathlib import Path

    from .config import check_jobs, check_mu, load_config
    from .runner import format_report, run_sweep

    cfg = load_config(config_path)
    if mu_list is not None:
        parts = [m.strip() for m in mu_list.split(",") if m.strip()]
        try:
            values = [float(m) for m in parts]
        except ValueError:
            raise InputError("--mu", mu_list, "comma-separated friction coefficients >= 0") from None
        if not values:
            raise InputError("--mu", mu_list, "at least one friction coefficient >= 0")
        mus = tuple(check_mu(v, "--mu") for v in values)
        if len({round(m, 6) for m in mus}) != len(mus):
            raise InputError("--mu", mu_list, "distinct friction coefficients")
        cfg = dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, mu=mus))
    if jobs is not None:
        check_jobs(jobs, "--jobs")
    if cfg.sweep.grid is None:
        raise InputError("sweep.grid", "(missing)", "a [sweep.grid] table with x_m, y_m, z_m")
    if scheduler and (backend or cfg.sweep.backend) != "dask":
        raise InputError("--scheduler", scheduler, "an address only with --backend dask "
                         "(or sweep.backend = 'dask')")
    out = Path(out) if out else Path("results") / cfg.name
    try:
        with _stop_on_sigterm():
            report = run_sweep(cfg, out, jobs=jobs or 0, fresh=not resume, progress=progress,
                               backend=backend, scheduler=scheduler)
    except KeyboardInterrupt as exc:
        code = getattr(exc, "code", 130)
        click.echo(f"clio-reach: interrupted{_signal_name(code)}; the finished targets are kept in "
                   f"{out}; run the same command again to resume", err=True)
        sys.exit(code)
    except OSError as exc:  # a full disk, a folder removed under our feet, ...
        click.echo(f"clio-reach: error: writing the results in {out} failed: {exc}; the finished "
                   "targets are kept; fix the cause and run the same command again to resume", err=True)
        sys.exit(1)
    click.echo(format_report(report))
    _warn_grid_edges(out)


def _warn_grid_edges(out) -> None:
    """The sweep's last line: a warning when reachable targets lie on the grid's outer faces."""
    from .grid_edges import edge_warning
    from .store import load_results

    try:
        warning = edge_warning(load_results(out))
    except (InputError, OSError, KeyError, ValueError):  # nothing stored: nothing to say
        return
    if warning:
        click.echo(warning)


def format_plan_table(d: dict) -> str:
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
        ("|e_f| [m]", f"{d['final_error_m']:.3e}"),
        ("|e_f| / jump [%]", f"{d['final_error_pct']:.2e}"),
        ("min clearance [m]", f"{d['min_clearance_m']:.4f}"),
        ("iterations", str(d["iterations"])),
        ("attempts (start)", f"{d['attempts']} ({d['warm_start']})"),
        ("solve time [s]", f"{d['solve_time_s']:.4f}"),
    ]
    if "gaussian_replay_error_m" in d:
        rows.append(("gaussian replay |e_f| [m]", f"{d['gaussian_replay_error_m']:.4g}"))
    w = max(len(r[0]) for r in rows)
    return "\n".join(f"{k:<{w}}  {v}" for k, v in rows)


def _register():
    from .cli_plot import plot
    from .cli_results import export, summary
    from .fullbody.cli import validate
    from .nightly import nightly

    main.add_command(summary)
    main.add_command(export)
    main.add_command(plot)
    main.add_command(validate)
    main.add_command(nightly)


_register()

if __name__ == "__main__":  # pragma: no cover
    main()
