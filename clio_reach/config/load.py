"""A config from its TOML text or file (:func:`load_config`, :func:`parse_config`: every section
checked, the sections' couplings too), and the planner it describes (:func:`make_planner`).
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

from ..errors import InputError
from ..jump.ocp import OCPSettings, Weights
from ..jump.planner import CheckSettings
from ..physics.targets import SurfaceGrid
from .points import _experiments, _jump_section
from .robot import _robot_section
from .scene import _scene_section
from .settings import Config
from .sweep import _sweep_section
from .values import _check_keys, _dataclass_section, check_name

SECTIONS = ("name", "robot", "ocp", "weights", "checks", "scene", "jump", "sweep", "experiments")


def parse_config(data: dict, name: str, text: str = "") -> Config:
    _check_keys("", data, SECTIONS)
    robot, pulse = _robot_section(data.get("robot", {}))
    ocp = _dataclass_section("ocp", data.get("ocp", {}), OCPSettings)
    if pulse is not None:
        given = data.get("ocp", {}).get("impulse_model")
        if given is not None and given != pulse:
            raise InputError("ocp.impulse_model", given, f"the pulse of robot.leg.pulse = {pulse!r}, or leave it out")
        ocp = dataclasses.replace(ocp, impulse_model=pulse)
    weights = _dataclass_section("weights", data.get("weights", {}), Weights)
    checks = _dataclass_section("checks", data.get("checks", {}), CheckSettings)
    if ocp.tf_min_s >= ocp.tf_max_s:
        raise InputError("ocp.tf_min_s", ocp.tf_min_s, f"a number < ocp.tf_max_s = {ocp.tf_max_s:g}")
    # relative 1e-12: N tth is rounded (12 x 0.025 s = 0.30000000000000004 s), tf_min_s = 0.3 is meant
    if ocp.impulse_model in ("gaussian", "box") and ocp.tf_min_s < ocp.n_intervals * robot.tth_s * (1 - 1e-12):
        raise InputError("ocp.tf_min_s", ocp.tf_min_s,
                         f">= ocp.n_intervals * robot.tth_s = {ocp.n_intervals * robot.tth_s:g} s for the "
                         f"{ocp.impulse_model} thrust")
    scene = _scene_section(data.get("scene", {}))
    p0 = _jump_section(data.get("jump"), scene, robot, checks.landing_tol_m)
    sw = data.get("sweep", {})
    sweep = _sweep_section(sw, scene)
    exps = _experiments(data.get("experiments", []), p0, scene, robot, checks.landing_tol_m)

    cname = check_name(data.get("name", name), "name" if "name" in data else "name (the config file's name)")
    study = None
    if "study" in sw:  # one sweep per value (clio_reach.sweeps.study): each value's config checked here
        from ..sweeps.study import parse_study, variant_data

        study = parse_study(sw["study"], data)
        for i, v in enumerate(study.values):
            variant = variant_data(data, study, v, f"sweep.study.values[{i}]")
            try:
                parse_config(variant, name)
            except InputError as exc:
                raise InputError(f"sweep.study.values[{i}]", v, f"{exc.field}: {exc.allowed}") from None
    return Config(name=cname, robot=robot, ocp=ocp, weights=weights, checks=checks, scene=scene,
                  p0_m=p0, sweep=sweep, experiments=exps, source_text=text, study=study)


def load_config_text(text: str, name: str = "config", path: str | None = None) -> Config:
    """Parse and validate a config's TOML text (``path``: where it was read, for messages)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("--config" if path else "config", path or name, "valid TOML", str(exc)) from None
    return parse_config(data, name, text)


def load_config(path) -> Config:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("--config", str(path), "a readable TOML file", exc.__class__.__name__) from None
    return load_config_text(text, path.stem, str(path))


GRID_PATCH = "grid"  # make_planner's default patch: the config's surface grid's


def one_jump_config(cfg: Config) -> Config:
    """The config that one jump outside a sweep is planned with (``clio-reach solve``,
    :func:`clio_reach.plan_jump`): ``[ocp] solver = "fatrop"`` plans with IPOPT alone there.
    libfatrop has no time limit and can loop for ever (:mod:`clio_reach.jump.hard_limit`); a
    sweep's worker is ended and its task re-run with IPOPT, but nothing may end the user's own
    process.  One jump gains little from fatrop either: its first start is IPOPT's (a cold
    start), fatrop serves the warm starts along a sweep's chains."""
    if cfg.ocp.solver != "fatrop":
        return cfg
    return dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, solver="ipopt"))


def make_planner(cfg: Config, verbose: bool = False, patch=GRID_PATCH):
    """The :class:`~clio_reach.jump.planner.Planner` a config describes (its NLP is built once);
    ``patch``: the landing patch of its targets (default: the surface grid's, if any; None:
    point targets; a :class:`~clio_reach.physics.targets.Patch`, e.g. ``solve --patch-m``)."""
    from ..jump.planner import Planner

    ocp = dataclasses.replace(cfg.ocp, verbose=verbose) if verbose else cfg.ocp
    if isinstance(patch, str) and patch == GRID_PATCH:
        patch = cfg.sweep.grid.patch() if isinstance(cfg.sweep.grid, SurfaceGrid) else None
    return Planner(cfg.scene, cfg.robot, ocp, cfg.weights, cfg.checks, patch)
