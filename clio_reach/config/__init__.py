"""TOML configuration: parsing, validation with clear messages, presets and the config hash.

A config has the sections ``[robot]`` (:class:`~clio_reach.physics.model.RobotParams`: mass_kg,
g_mps2, ``[[robot.anchors]]`` (position_m, fr_min_N, fr_max_N) and ``[robot.leg]`` (push, frame, pulse,
fu_max_N, tth_s, foot_offset_m, reach_m, impulse_max_Ns); the older flat keys still read, with a
deprecation notice, see :mod:`~clio_reach.config.robot`), ``[ocp]``
(:class:`~clio_reach.jump.ocp.OCPSettings`), ``[weights]`` (:class:`~clio_reach.jump.ocp.Weights`),
``[checks]`` (:class:`~clio_reach.jump.planner.CheckSettings`), ``[scene]`` (the wall
``[scene.wall]``, a plane or a height map, and a list of ``[[scene.obstacles]]``), ``[jump]``
(the lift-off point ``p0_m``, or ``p0_on_wall`` = {y_m, z_m, standoff_m}), ``[sweep]`` (mu list,
a box grid ``[sweep.grid]`` or a grid on a surface ``[sweep.surface_grid]``, parallel settings,
``[sweep.grow]``: growing the grid until the region closes, ``[sweep.study]``: one sweep per value
of a field), optionally ``[graph]`` (a jump graph's lattice of landing patches, costs,
forbidden regions) and ``[[experiments]]`` (named jumps for benchmarks).  Every
key is optional except the lift-off point; unknown keys are errors with a "did you mean".
Every bad value raises :class:`~clio_reach.errors.InputError` naming the field.

One module per idea, their names re-exported here (import them from ``clio_reach.config``):
:mod:`~clio_reach.config.settings` (the :class:`Config` dataclasses, the result hash),
:mod:`~clio_reach.config.values` (the checks of single values: bounds, keys, names, mu, jobs),
:mod:`~clio_reach.config.robot` (``[robot]``), :mod:`~clio_reach.config.scene` (``[scene]``),
:mod:`~clio_reach.config.points` (the lift-off point, targets, ``[[experiments]]``),
:mod:`~clio_reach.config.sweep` (``[sweep]``: grids, surface grids, patches, the sweep's size),
:mod:`~clio_reach.config.grow` (``[sweep.grow]``), :mod:`~clio_reach.config.study` (``[sweep.study]``),
:mod:`~clio_reach.config.graph` (``[graph]``: the landing patches of a jump graph),
:mod:`~clio_reach.config.load` (:func:`load_config`, :func:`parse_config`, :func:`make_planner`).
"""

from .settings import _NEW_FIELDS, Config, Experiment, Grid, SweepSettings, _grid_key, _target_key  # noqa: F401
from .values import (  # noqa: F401
    _BOUNDS, _CHOICES, _INT_BOUNDS, FLOAT_BOUND, INT_BOUND, MAX_COORD_M, MAX_JOBS_PER_CORE, MAX_MU,
    NAME_RE, _bounded, _check_keys, _coord, _dataclass_section, _number, _required_numbers, _suggest,
    _unit, _vec3, check_jobs, check_mu, check_name, max_jobs)
from .robot import (  # noqa: F401
    _ANCHOR_KEYS, FLAT_KEYS, LEG_KEYS, _anchor, _robot_section, canonical_robot, flat_robot_keys, flat_robot_notice)
from .scene import (  # noqa: F401
    WALL_GENERATOR_KEYS, WALL_GENERATOR_MAX, WALL_MAX_EXTENT_M, _obstacle, _scene_section, _wall)
from .points import MIN_JUMP_M, _experiments, _jump_section, _p0_on_wall, check_lift_off, check_target  # noqa: F401
from .sweep import (  # noqa: F401
    FOOT_TOL_MAX_M, MAX_AXIS_VALUES, MAX_TARGETS, MAX_TIME_LIMIT_S, MIN_TIME_LIMIT_S, MIN_GRID_STEP_M, PATCH_MAX_M, _axis,
    _surface_grid, _sweep_section, check_patch, check_sweep_size, grid_y_m, solve_patch, sweep_size)
from .grow import GrowSettings, parse_grow  # noqa: F401
from .graph import MAX_GRAPH_NODES, GraphSettings, parse_graph  # noqa: F401
from .study import Study, parse_study, to_toml  # noqa: F401
from .load import (GRID_PATCH, MAX_CONFIG_BYTES, SECTIONS, load_config, load_config_text, make_planner,  # noqa: F401
                   parse_config)
