"""``clio-reach validate``: replay plans on the simplified model and, with ``--full-body``, on the
9-DoF MuJoCo model.  Register with ``main.add_command(validate)``."""

from __future__ import annotations

import json
import math
import sys

import click

from ..errors import InputError
from . import _figure_format, mu_option


def _fmt_vec(v, nd=3):
    return "(" + ", ".join(f"{float(c):.{nd}f}" for c in v) + ")"


MAX_ERROR_PCT = 5.0  # the paper's threshold: a full-body landing error within 5 % of the jump length


def _target_name(d: dict) -> str:
    """What a landing is measured against: the point pf, or its landing patch."""
    side = d.get("patch_m", 0.0)
    return f"the patch (side {side:g} m)" if side > 0 else "pf"


def _simplified_rows(d: dict) -> list:
    """The simplified model's rows of the tables: the distance from the target and the verdict."""
    tgt = _target_name(d)
    rows = [(f"simplified: p(tf) to {tgt} [m]", f"{d['simplified_error_m']:.3e}")]
    if d.get("patch_m", 0.0) > 0:
        rows.append(("simplified: |p(tf) - pf| [m]", f"{d['simplified_point_error_m']:.3e}"))
        if d.get("stored_landing_error_m") is not None:
            rows.append(("simplified: foot vs stored land_*_m [m]", f"{d['stored_landing_error_m']:.3e}"))
    rows.append(("simplified: verdict", d["simplified_status"]
                 + (f" ({d['simplified_reason']})" if d["simplified_reason"] else "")))
    return rows


def format_validation_table(d: dict, full_body: bool = True, max_error_pct: float = MAX_ERROR_PCT) -> str:
    rows = [("plan", d["name"]),
            ("p0 -> target [m]", f"{_fmt_vec(d['p0_m'], 2)} -> {_fmt_vec(d['target_m'], 2)}"),
            ("tf [s] / impulse model", f"{d['tf_s']:.3f} / {d['impulse_model']}"),
            ("jump length |pf - p0| [m]", f"{d['jump_length_m']:.3f}")] + _simplified_rows(d)
    if full_body:
        rows += [
            (f"full body: CoM(tf) to {_target_name(d)} [m]", f"{d['landing_error_m']:.4f}"),
            ("full body: error [% of jump]", f"{d['error_pct']:.3f}"),
            ("full body vs simplified at tf [m]", f"{d['error_vs_simplified_m']:.4f}"),
            ("max |error(t)| [m] (vs " + d["reference"] + ")", f"{d['max_error_m']:.4f}"),
            ("alignment / thrust / mu", f"{d['alignment']} / {d['thrust_profile']} / {d['mu']:g}"),
            ("hip roll, pitch [deg]; leg-push angle", f"{d['hip_roll_deg']:.2f}, {d['hip_pitch_deg']:.2f}; "
                                                       f"{d['leg_push_angle_deg']:.2f} deg"),
            ("lift-off surface", d["lift_off_surface"] + (" (foothold)" if d["foothold"] else "")),
            ("contact impulse / planned [N s]", f"{_fmt_vec(d['impulse_Ns'], 3)} / {_fmt_vec(d['planned_impulse_Ns'], 3)}"
                                                 f" ({d['impulse_error_pct']:.2f} %)"),
            ("CoM at t=0: offset [m], speed [m/s]", f"{d['start_offset_m']:.2e}, {d['start_speed_mps']:.2e}"),
            ("max foot slip in thrust [m/s]", f"{d['max_foot_slip_mps']:.3g}"),
            ("first body contact in flight [s]", "none" if d["body_contact_s"] is None
             else f"{d['body_contact_s']:.3f} ({d['body_contact_geom']})"),
        ]
        if d["error_pct"] > max_error_pct and d["impulse_model"] == "dirac":
            rows.append(("note", "a dirac plan assumes an instantaneous push, the leg pushes for Tth; "
                                 "plan with ocp.impulse_model = 'gaussian' to model the thrust"))
    w = max(len(r[0]) for r in rows)
    return "\n".join(f"{k:<{w}}  {v}" for k, v in rows)


def _simplified_only(name, plan, scene, params, cfg=None):
    """The simplified-model check alone (no --full-body): the replay judged as the sweep judged
    it (:func:`~clio_reach.fullbody.validate.simplified_check`)."""
    from dataclasses import replace

    from ..jump.planner import jump_length_m
    from ..fullbody.controller import check_plan
    from ..fullbody.validate import simplified_check

    p = check_plan(plan)
    pp = replace(params, mass_kg=p["mass_kg"], tth_s=p["tth_s"])
    c = simplified_check(p, scene, pp, cfg)
    jl = jump_length_m(p["p0_m"], p["target_m"])
    return {"name": name, "p0_m": p["p0_m"].tolist(), "target_m": p["target_m"].tolist(),
            "tf_s": p["tf_s"], "impulse_model": p["impulse_model"],
            "simplified_error_m": c.error_m, "jump_length_m": jl,
            "simplified_error_pct": 100.0 * c.error_m / jl,
            "simplified_final_m": [float(v) for v in c.final_m], **c.as_dict()}


@click.command()
@click.argument("path", type=click.Path(), metavar="PLAN.json|RESULTS")
@click.option("--full-body", is_flag=True, help="Also run the plan(s) on the 9-DoF MuJoCo model.")
@mu_option(True, "RESULTS: keep the rows with this friction coefficient; PLAN.json: the wall's "
               "friction in the simulation (default: the plan's mu).")
@click.option("--sample", type=int, default=None, help="RESULTS: validate this many reachable rows (seeded).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of --sample.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
              help="TOML config giving the scene and robot (default: a dataset's own config; for "
                   "plan files the paper's wall + pillar).")
@click.option("--alignment", type=click.Choice(["paper", "com"]), default="paper", show_default=True,
              help="paper: hip pitch -pi/2, hip roll atan2(Fut, Fun); com: leg axis along the push "
                   "(thrust through the centre of mass).")
@click.option("--thrust", "thrust_profile", type=click.Choice(["auto", "constant", "gaussian"]), default="auto",
              show_default=True, help="Thrust shape over Tth (auto: constant for dirac plans, gaussian for gaussian plans).")
@click.option("--flight-contacts", is_flag=True, help="Keep contacts in flight (default: off once the foot leaves).")
@click.option("--sweep-leg", is_flag=True, help="Start the orientation from the paper's q0 (hip roll 0).")
@click.option("--max-error-pct", type=float, default=MAX_ERROR_PCT, show_default=True,
              help="Exit with code 1 when a full-body landing error exceeds this % of the jump length "
                   "(default: the paper's 5 %).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object per plan (JSON lines).")
@click.option("--figure", "figure_file", type=click.Path(dir_okay=False), default=None,
              help="Write the validation figure (error over time, both models) to this file.")
def validate(path, full_body, mu, sample, seed, config_path, alignment, thrust_profile, flight_contacts,
             sweep_leg, max_error_pct, as_json, figure_file):
    """Replay plans (a 'solve --json' file, or a sample of a sweep's reachable rows) open loop and
    report the landing error against the target -- the point, or a plan's landing patch -- and
    against the simplified model.  Exit 1 when a simplified replay is not verified (the sweep's
    rule) or a full-body landing error exceeds --max-error-pct."""
    from ..physics.model import RobotParams
    from ..fullbody.validate import load_plans, paper_scene

    if sample is not None and sample < 1:
        raise InputError("--sample", sample, "an integer >= 1")
    if not (math.isfinite(max_error_pct) and 0 < max_error_pct <= 100):
        raise InputError("--max-error-pct", max_error_pct, "a number > 0 and <= 100 [%]")
    if figure_file is not None:
        from ..errors import check_output_file

        check_output_file(figure_file, "--figure")
        _figure_format(figure_file, "--figure")
    from pathlib import Path

    is_dir = Path(path).is_dir()
    cfg = None
    if config_path:
        from ..config import load_config

        cfg = load_config(config_path)
    elif is_dir:
        from ..fullbody.validate import dataset_config

        cfg = dataset_config(path)      # the config stored with the sweep
    scene, params = (cfg.scene, cfg.robot) if cfg is not None else (paper_scene(), RobotParams())
    # a dataset's rows are keyed by foot points: mapped to the CoM with the robot that made them
    plans = load_plans(path, mu=mu if is_dir else None, sample=sample, seed=seed,
                       params=params if is_dir and cfg is not None else None)
    sim_mu = None if is_dir else mu
    from ..jump.plan_check import check_plan, check_ropes

    for _, plan in plans:  # every plan checked before any replay (the check `plot jump` makes)
        check_ropes(check_plan(plan, need_jump=True), params)

    if not full_body:
        if figure_file:
            raise InputError("--figure", figure_file, "only with --full-body")
        ok = True
        for name, plan in plans:
            d = _simplified_only(name, plan, scene, params, cfg)
            ok = ok and d["simplified_status"] == "verified"
            rows = [("plan", d["name"])] + _simplified_rows(d) + [("jump length [m]", f"{d['jump_length_m']:.3f}")]
            w = max(len(r[0]) for r in rows)
            click.echo(json.dumps(d) if as_json else "\n".join(f"{k:<{w}}  {v}" for k, v in rows) + "\n")
        sys.exit(0 if ok else 1)

    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise InputError("--full-body", "mujoco not installed", "pip install 'clio-reach[fullbody]'") from None
    from ..fullbody.controller import ControllerSettings
    from ..fullbody.validate import validate_plan, validation_figure

    settings = ControllerSettings(alignment=alignment,
                                  thrust_profile=None if thrust_profile == "auto" else thrust_profile,
                                  flight_contacts=flight_contacts, sweep_leg=sweep_leg)
    vals, worst, ok = [], 0.0, True
    for name, plan in plans:
        v = validate_plan(plan, scene=scene, mu=sim_mu, settings=settings, params=params, name=name, cfg=cfg)
        vals.append(v)
        d = v.as_dict()
        worst = max(worst, d["error_pct"])
        ok = ok and v.check.verified
        click.echo(json.dumps(d) if as_json else format_validation_table(d, True, max_error_pct) + "\n")
    if figure_file:
        from ..report.plot_style import save_figure

        fig = validation_figure(vals, max_error_pct=max_error_pct)
        try:
            save_figure(fig, figure_file)   # the house style: 3.5 in at 300 dpi
        except OSError as exc:
            from ..errors import OutputError

            raise OutputError(figure_file, exc, "the table was printed above") from None
    sys.exit(0 if worst <= max_error_pct and ok else 1)
