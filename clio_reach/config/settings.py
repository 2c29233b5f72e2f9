"""The parsed config: :class:`Config` (robot, OCP, weights, checks, scene, lift-off point, sweep),
its :class:`SweepSettings` and box :class:`Grid`, the named :class:`Experiment` jumps, and the
result hash that names a sweep's dataset (:meth:`Config.result_hash`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field

import numpy as np

from .. import __version__
from ..errors import InputError
from ..jump.ocp import PUSH_STAGE_PULSES, REMOVED_KEYS, RENAMED_KEYS, OCPSettings, Weights
from ..jump.planner import CheckSettings
from ..physics.model import Anchor, RobotParams
from ..physics.scene import Scene
from ..physics.targets import SurfaceGrid
from .graph import GraphSettings
from .grow import GrowSettings
from .robot import canonical_robot
from .study import Study

# RobotParams / Weights fields that came with the robot as data: left out of the result hash at
# their defaults, so that today's configs keep their hash (and their stored sweeps)
_NEW_FIELDS = {"robot": {"anchors": (), "push": "2d", "push_frame": "surface", "foot_offset_m": 0.0,
                         "impulse_max_Ns": 0.0},
               "weights": {"kinetic": "true", "effort_time": "physical", "w_dFr": 0.0, "objective": "cost"},
               "ocp": {"mid_jump_clearance_m": 0.0, "terminal_tol_m": 0.0}}


def ocp_table(table):
    """The ``[ocp]`` table less its removed keys (:data:`clio_reach.jump.ocp.REMOVED_KEYS`),
    each accepted only at the one value the code always uses (a config, or a stored dataset's,
    that gave it plans as before and keeps its hash); any other value is bad input naming it.
    A renamed key (:data:`clio_reach.jump.ocp.RENAMED_KEYS`) is read as its new name."""
    if not isinstance(table, dict):
        return table
    for key, (value, why) in REMOVED_KEYS.items():
        if key in table and not (type(table[key]) is type(value) and table[key] == value):
            raise InputError(f"ocp.{key}", table[key], f"{value!r} or leave it out (a removed key: {why})")
    out = {k: v for k, v in table.items() if k not in REMOVED_KEYS}
    for old, new in RENAMED_KEYS.items():
        if old in out:
            if new in out:
                raise InputError(f"ocp.{old}", out[old], f"left out: it is ocp.{new}'s former name, "
                                                         f"and ocp.{new} is given")
            out[new] = out.pop(old)
    return out


@dataclass(frozen=True)
class Grid:
    """Target grid [m]: the values of X, Y and Z (all combinations are targets)."""

    x_m: tuple
    y_m: tuple
    z_m: tuple

    def targets(self) -> np.ndarray:
        X, Y, Z = np.meshgrid(self.x_m, self.y_m, self.z_m, indexing="ij")
        return np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)

    def __len__(self):
        return len(self.x_m) * len(self.y_m) * len(self.z_m)


@dataclass(frozen=True)
class SweepSettings:
    """mu list [-], grid, mirroring ("auto", "yes" or "no"), jobs (0: all cores),
    per-target time limit [s], retry threshold on the screened miss distance [m], the number of
    control intervals of the screening OCP, backend ("loky" or "dask") and Dask scheduler, and
    how often [s] the finished chains' rows are stored (``store_every_s``; 0: each chain as it
    finishes; not in the hash)."""

    mu: tuple = (0.7,)
    grid: Grid | SurfaceGrid | None = None  # [sweep.grid] or [sweep.surface_grid]
    mirror: str = "auto"
    jobs: int = 0
    target_time_limit_s: float = 30.0
    retry_miss_m: float = 0.15
    screen_intervals: int = 10
    backend: str = "loky"
    scheduler: str = ""
    store_every_s: float = 2.0
    grow: GrowSettings | None = None  # [sweep.grow] (clio_reach.config.grow); not in the hash


@dataclass(frozen=True)
class Experiment:
    name: str
    p0_m: tuple
    target_m: tuple


@dataclass(frozen=True)
class Config:
    name: str
    robot: RobotParams
    ocp: OCPSettings
    weights: Weights
    checks: CheckSettings
    scene: Scene
    p0_m: tuple
    sweep: SweepSettings
    experiments: tuple = field(default_factory=tuple)
    source_text: str = ""
    study: Study | None = None  # [sweep.study] (clio_reach.config.study): one sweep per value; not in the hash
    graph: GraphSettings | None = None  # [graph] (clio_reach.config.graph): a jump graph's nodes; not in the hash

    def result_hash(self) -> str:
        """Hash of everything that decides a row's result (not the mu list, jobs or backend,
        and not the grid: a row is the result of one target, whose coordinates it stores, so
        one dataset may hold the rows of several grids of the same model -- a grid grown by
        ``sweep --grow`` (:mod:`clio_reach.sweeps.grow`) or edited by hand resumes into it).
        Datasets stored before the grid left the hash carry :meth:`legacy_result_hash`; the
        store keeps reading and resuming them (:func:`clio_reach.sweeps.store.resolve_config_hash`).

        The time limits (``sweep.target_time_limit_s``, ``ocp.max_cpu_time_s``) are left out on
        purpose: they bound the machine's effort, not the physics.  Only the rows stopped by
        them depend on them (``timeout``; ``error`` for a crash), and a resumed sweep solves those
        again rather than keeping them, so raising a limit and resuming is the way to give hard
        targets more time without discarding the rest.  The limits are bounded
        (``MAX_TIME_LIMIT_S``), so no value can turn every row into an error."""
        return self._hash(with_grid=False)

    def legacy_result_hash(self) -> str:
        """The result hash of clio-reach before the grid left it (the grid included): the
        hash of the datasets stored then."""
        return self._hash(with_grid=True)

    def earlier_result_hashes(self) -> tuple[str, ...]:
        """The result hashes (:meth:`result_hash`, :meth:`legacy_result_hash`) this model had in
        earlier clio-reach versions, which the store still reads and resumes
        (:func:`clio_reach.sweeps.store.resolve_config_hash`), one line saying so:

        - a fatrop config's before the solver left the hash (the same verdicts with either
          solver; configs/friction-study.toml at 3212294: f3c59d6e05d1a285);
        - before the robot had one syntax, when the single-anchor shorthand was written as one
          ``[[robot.anchors]]`` table at the origin with ``fr_min_N = 0``
          (``configs/paper-authors.toml``, ``configs/experiments-authors.toml``): the hash then
          kept that anchor, the shorthand's left it out;
        - a generated rock wall's before its heights were rounded to 1 nm (they, the lift-off
          point on the wall and so the hash differed in the last bits from one CPU to another:
          AVX-512 or not).

        Empty when none of these applies."""
        robot = canonical_robot(self.robot)
        robots = [robot]
        if not robot.anchors:
            robots.append(dataclasses.replace(robot, anchors=(Anchor(fr_max_N=robot.fr_max_N),)))
        solvers = (False, True) if self.ocp.solver != "ipopt" else (False,)
        hashes = [self._hash(with_grid=g, robot=r, solver=sv) for r in robots for sv in solvers for g in (False, True)]
        hashes += self._unrounded_wall_hashes()
        now = (self.result_hash(), self.legacy_result_hash())
        return tuple(h for h in dict.fromkeys(hashes) if h not in now)

    def _unrounded_wall_hashes(self) -> tuple:
        import tomllib

        wall = self.scene.wall
        spec = getattr(wall, "source", {}).get("generate") if hasattr(wall, "source") else None
        if not spec:
            return ()
        from ..physics.heightmap import HeightMap, ReliefSpec, generate_relief
        from ..physics.targets import surface_front_x

        y, z, x = generate_relief(ReliefSpec(**spec), rounded=False)
        unrounded = HeightMap(y, z, x, name=wall.name, source=wall.source)
        p0 = self.p0_m
        try:   # a lift-off point on the wall (jump.p0_on_wall) lay on the unrounded wall
            on_wall = (tomllib.loads(self.source_text).get("jump") or {}).get("p0_on_wall")
        except tomllib.TOMLDecodeError:
            on_wall = None
        if isinstance(on_wall, dict):
            p0 = (surface_front_x(unrounded, p0[1], p0[2]) + float(on_wall["standoff_m"]), p0[1], p0[2])
        earlier = dataclasses.replace(self, scene=dataclasses.replace(self.scene, wall=unrounded), p0_m=p0)
        return (earlier.result_hash(), earlier.legacy_result_hash())

    def _hash(self, with_grid: bool, robot: RobotParams | None = None, solver: bool = False) -> str:
        robot = canonical_robot(self.robot) if robot is None else robot
        d = {
            "robot": dataclasses.asdict(robot), "ocp": dataclasses.asdict(self.ocp),
            "weights": dataclasses.asdict(self.weights), "checks": dataclasses.asdict(self.checks),
            "scene": self.scene.describe(), "p0_m": list(self.p0_m),
            "grid": _grid_key(self.sweep.grid) if with_grid else _target_key(self.sweep.grid),
            "mirror": self.sweep.mirror, "retry_miss_m": self.sweep.retry_miss_m,
            "screen_intervals": self.sweep.screen_intervals,
            "version": __version__,
        }
        for section, fields in _NEW_FIELDS.items():
            for k, default in fields.items():
                if d[section].get(k) == default:
                    d[section].pop(k, None)
        if not with_grid:  # what of the grid decides a row: its targets' landing patch, if any
            g = d.pop("grid")
            if g is not None:
                d["target"] = g
        d["ocp"].update({k: v for k, (v, _) in REMOVED_KEYS.items()})  # their one value: the hash they had
        d["ocp"].pop("verbose", None)
        d["ocp"].pop("compiled", None)   # the same iterates, compiled or interpreted
        # the same verdicts with either solver (fatrop falls back to IPOPT where it fails): a
        # dataset keeps its hash, and resumes, when the default solver changed (ipopt -> fatrop)
        if not solver:
            d["ocp"].pop("solver", None)
        d["ocp"].pop("max_cpu_time_s", None)
        if self.ocp.impulse_model in PUSH_STAGE_PULSES:  # the push its own control interval: other plans than before
            d["ocp"]["push_interval"] = "own"
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def _grid_key(grid) -> dict | None:
    """The grid's part of the result hash: its fields, less a surface grid's patch fields when
    it has none (point targets keep the hash they had before patches)."""
    if not grid:
        return None
    d = dataclasses.asdict(grid)
    if isinstance(grid, SurfaceGrid) and grid.patch_m == 0.0:
        d.pop("patch_m")
        d.pop("foot_tol_m")
    return d


def _target_key(grid) -> dict | None:
    """What of the grid decides a row beyond the target's coordinates (which the row stores):
    a surface grid's landing patch (``patch_m``, ``foot_tol_m``) when it has one; None for point
    targets, so that every grid of point targets of one model shares a dataset."""
    if isinstance(grid, SurfaceGrid) and grid.patch_m != 0.0:
        return {"patch_m": grid.patch_m, "foot_tol_m": grid.foot_tol_m}
    return None
