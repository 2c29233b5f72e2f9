"""A config from its TOML text or file (:func:`load_config`, :func:`parse_config`: every section
checked, the sections' couplings too), and the planner it describes (:func:`make_planner`).
"""

from __future__ import annotations

import dataclasses
import logging
import tomllib
from pathlib import Path

from ..errors import InputError
from ..jump.ocp import PUSH_STAGE_PULSES, OCPSettings, Weights
from ..jump.planner import CheckSettings
from ..physics.targets import SurfaceGrid
from .graph import parse_graph
from .points import _experiments, _jump_section
from .robot import _robot_section, flat_robot_keys, flat_robot_notice
from .scene import _scene_section
from .settings import Config, ocp_table
from .study import parse_study, to_toml, variant_data, variant_text
from .sweep import _sweep_section
from .values import _check_keys, _dataclass_section, check_name

logger = logging.getLogger(__name__)

SECTIONS = ("name", "robot", "ocp", "weights", "checks", "scene", "jump", "sweep", "experiments", "graph")


MAX_CONFIG_BYTES = 1_000_000   # the largest config read [bytes] (the shipped ones: < 10 kB)


def parse_config(data: dict, name: str, text: str = "", base=None) -> Config:
    """The :class:`Config` of a config's parsed TOML ``data``, every value checked (once) and the
    couplings of the sections too; ``name``: its name unless it names itself; ``text``: its
    TOML; ``base``: the folder its relative paths are resolved against (its file's folder)."""
    _check_keys("", data, SECTIONS)
    robot, pulse = _robot_section(data.get("robot", {}))
    ocp = _dataclass_section("ocp", ocp_table(data.get("ocp", {})), OCPSettings)
    if pulse is not None:
        given = data.get("ocp", {}).get("impulse_model")
        if given is not None and given != pulse:
            raise InputError("ocp.impulse_model", given, f"the pulse of robot.leg.pulse = {pulse!r}, or leave it out")
        ocp = dataclasses.replace(ocp, impulse_model=pulse)
    weights = _dataclass_section("weights", data.get("weights", {}), Weights)
    checks = _dataclass_section("checks", data.get("checks", {}), CheckSettings)
    if ocp.tf_min_s >= ocp.tf_max_s:
        raise InputError("ocp.tf_min_s", ocp.tf_min_s, f"a number < ocp.tf_max_s = {ocp.tf_max_s:g}")
    if ocp.impulse_model in PUSH_STAGE_PULSES and ocp.tf_min_s <= robot.tth_s:  # the push [0, Tth] is an interval
        raise InputError("ocp.tf_min_s", ocp.tf_min_s,
                         f"> robot.tth_s = {robot.tth_s:g} s for the {ocp.impulse_model} pulse (the push lasts Tth)")
    scene = _scene_section(data.get("scene", {}), base)
    p0 = _jump_section(data.get("jump"), scene, robot, checks.landing_tol_m)
    sw = data.get("sweep", {})
    sweep = _sweep_section(sw, scene)
    exps = _experiments(data.get("experiments", []), p0, scene, robot, checks.landing_tol_m)
    graph = parse_graph(data.get("graph"), scene, base)
    if graph is not None and graph.objective is not None and "objective" in data.get("weights", {}) \
            and graph.objective != weights.objective:
        raise InputError("graph.objective", graph.objective, f"weights.objective = {weights.objective!r} "
                         "(the edges' objective), or leave one of them out")

    cname = check_name(data.get("name", name), "name" if "name" in data else "name (the config file's name)")
    study = None
    if "study" in sw:  # one sweep per value (clio_reach.sweeps.study): each value's config parsed here, once
        study = parse_study(sw["study"], data)
        variants = []
        for i, v in enumerate(study.values):
            variant = variant_data(data, study, v, f"sweep.study.values[{i}]")
            try:
                vcfg = parse_config(variant, cname, variant_text(cname, study, v, variant), base)
            except InputError as exc:
                raise InputError(f"sweep.study.values[{i}]", v, f"{exc.field}: {exc.allowed}") from None
            variants.append((v, vcfg))
        study = dataclasses.replace(study, variants=tuple(variants))
    return Config(name=cname, robot=robot, ocp=ocp, weights=weights, checks=checks, scene=scene,
                  p0_m=p0, sweep=sweep, experiments=exps, source_text=text, study=study, graph=graph)


def load_config_text(text: str, name: str = "config", path: str | None = None) -> Config:
    """Parse and validate a config's TOML text (``path``: where it was read, for messages and
    as the folder its relative paths are resolved against)."""
    field, value = ("--config", path) if path else ("config", name)
    if len(text) > MAX_CONFIG_BYTES:
        raise InputError(field, value, f"a config of at most {MAX_CONFIG_BYTES} bytes")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(field, value, "valid TOML", str(exc)) from None
    except RecursionError:  # 5000 nested arrays: tomllib recurses once per level
        raise InputError(field, value, "valid TOML", "nested too deeply") from None
    base = Path(path).parent if path else None
    deprecated = flat_robot_keys(data) if path else []
    if base is not None and _absolute_paths(data, base):  # the workers read the text: no relative path in it
        text = (f"# {path}, its relative paths resolved against its folder {base}\n"
                + to_toml(data))
    try:
        cfg = parse_config(data, name, text, base)
    except RecursionError:  # a deep value carried into a check (a list of lists of lists ...)
        raise InputError(field, value, "valid TOML of clio-reach's sections", "a value nested too deeply") from None
    if deprecated:  # a config file the user gave (not the text a worker or the store parses again)
        logger.warning(flat_robot_notice(path, deprecated))  # clio-reach: warning: ... (one line)
    return cfg


def _absolute_paths(data: dict, base: Path) -> bool:
    """Make the relative paths of a config's ``data`` that name a file in the config's folder
    ``base`` absolute (``scene.wall.file``); a path that names a file relative to the working
    folder as well (how clio-reach read it before) is kept as it is, so its result hash too.
    True when ``data`` changed."""
    wall = data.get("scene", {}).get("wall") if isinstance(data.get("scene"), dict) else None
    graph = data.get("graph")
    changed = False
    for table, key in ((wall, "file"), (graph, "cost")):  # the wall's file, [graph]'s cost file
        file = table.get(key) if isinstance(table, dict) else None
        if not isinstance(file, str) or Path(file).expanduser().is_absolute():
            continue
        here = base / Path(file).expanduser()
        try:
            if not here.is_file() or (Path(file).is_file() and here.resolve() == Path(file).resolve()):
                continue
            table[key] = str(here.resolve())
        except OSError:
            continue
        changed = True
    return changed


def load_config(path) -> Config:
    """The config in the TOML file ``path`` (at most :data:`MAX_CONFIG_BYTES`, read with that
    limit: ``--config /dev/zero`` reads no more)."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise InputError("--config", str(path), "a readable TOML file", exc.__class__.__name__) from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise InputError("--config", str(path), f"a config file of at most {MAX_CONFIG_BYTES} bytes")
    try:
        text = raw.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")  # as read_text reads it
    except UnicodeDecodeError as exc:
        raise InputError("--config", str(path), "a readable TOML file", exc.__class__.__name__) from None
    return load_config_text(text, path.stem, str(path))


GRID_PATCH = "grid"  # make_planner's default patch: the config's surface grid's


def make_planner(cfg: Config, verbose: bool = False, patch=GRID_PATCH, screening: bool = False):
    """The :class:`~clio_reach.jump.planner.Planner` a config describes (its NLP is built once);
    ``patch``: the landing patch of its targets (default: the surface grid's, if any; None:
    point targets; a :class:`~clio_reach.physics.targets.Patch`, e.g. ``solve --patch-m``);
    ``screening``: the planner of a sweep's screening transcription (its own ``ocp.n_intervals``)."""
    from ..jump.planner import Planner

    ocp = dataclasses.replace(cfg.ocp, verbose=verbose) if verbose else cfg.ocp
    if isinstance(patch, str) and patch == GRID_PATCH:
        patch = cfg.sweep.grid.patch() if isinstance(cfg.sweep.grid, SurfaceGrid) else None
    return Planner(cfg.scene, cfg.robot, ocp, cfg.weights, cfg.checks, patch, screening)
