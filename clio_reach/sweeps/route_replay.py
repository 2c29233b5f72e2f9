"""A route replayed end to end (``clio-reach route --replay``, :func:`replay_route`).

A route of the graph chains stored jumps, each planned from its lift-off node's nominal point.
The robot lands where the *replay* of a jump lands, not exactly on the next node's point (within
``checks.verify_tol_m`` of its target when the jump verified).  Here each jump of the route is
planned again from where the previous replayed jump actually landed (the first from the start
node's point), towards the same target, by the sweep's one target pipeline
(:func:`clio_reach.sweeps.chains.plan_target`), warm-started from the stored plan of that edge
(its NLP solution in the lift-off node's dataset), and replayed.  The route is *certified* when
every jump verifies (``reachable``) and the last replayed landing is within ``verify_tol_m`` of
the goal's point.  The chained error is each landing's distance from its node's point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class ReplayedJump:
    """One jump replayed: where it lifted off and should land [m], its verdict, where its
    replay landed, the landing's distance from the node's point [m], its winch energy [J]."""

    p0_m: list
    target_m: list
    status: str
    land_m: list
    error_m: float
    winch_energy_J: float
    tf_s: float
    warm_start: str


@dataclass
class RouteReplay:
    certified: bool
    tol_m: float
    jumps: list = field(default_factory=list)

    @property
    def final_error_m(self) -> float:
        return self.jumps[-1].error_m if self.jumps else 0.0

    @property
    def winch_energy_J(self) -> float:
        return float(sum(j.winch_energy_J for j in self.jumps))

    def as_dict(self) -> dict:
        return {"certified": self.certified, "verify_tol_m": self.tol_m, "final_error_m": self.final_error_m,
                "winch_energy_J": self.winch_energy_J, "jumps": [j.__dict__ for j in self.jumps]}


def replay_route(path, route) -> RouteReplay:
    """Replay the found ``route`` (:class:`~clio_reach.sweeps.route.Route`) of the graph in
    ``path`` end to end (see the module docstring)."""
    from ..config import load_config_text
    from ..status import REACHABLE
    from .chains import plan_target, target_planners
    from .dataset import load_warm_starts, point_key
    from .graph import graph_config, node_config, node_dir_name, read_graph_meta

    meta = read_graph_meta(path)
    cfg = load_config_text(meta["config_toml"], meta["name"])
    gcfg = graph_config(cfg)
    fine, screen = target_planners(gcfg)
    tol = gcfg.checks.verify_tol_m
    out = RouteReplay(certified=bool(route.found), tol_m=tol)
    if not route.found:
        return out
    p0 = np.asarray(route.jumps[0]["p0_m"], float)
    for j in route.jumps:
        node_p0 = np.asarray(j["p0_m"], float)
        target = np.asarray(j["target_m"], float)
        ncfg, _ = node_config(gcfg, node_p0)
        folder = Path(path) / node_dir_name(*j["from_m"])
        sols = load_warm_starts(folder, route.mu, ncfg.result_hash())
        seed = sols.get(point_key(*target))
        got = plan_target(gcfg, fine, screen, p0, target, route.mu, None, seed, "route")
        row = got.row
        land = np.array([row.get("land_x_m", math.nan), row.get("land_y_m", math.nan),
                         row.get("land_z_m", math.nan)], float)
        ok = row["status"] == REACHABLE and bool(np.all(np.isfinite(land)))
        err = float(np.linalg.norm(land - target)) if ok else math.nan
        out.jumps.append(ReplayedJump(p0_m=[float(c) for c in p0], target_m=[float(c) for c in target],
                                      status=str(row["status"]), land_m=[float(c) for c in land], error_m=err,
                                      winch_energy_J=_num(row.get("winch_energy_J")), tf_s=_num(row.get("tf_s")),
                                      warm_start=str(row.get("warm_start"))))
        if not ok:
            out.certified = False
            break
        p0 = land
    out.certified = out.certified and all(j.status == REACHABLE for j in out.jumps) and out.final_error_m <= tol
    return out


def _num(v) -> float:
    return math.nan if v is None else float(v)
