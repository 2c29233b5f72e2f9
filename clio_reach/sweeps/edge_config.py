"""The config every edge of a jump graph is planned with (:func:`graph_config`): kept apart from
:mod:`clio_reach.sweeps.graph`, which builds the graph with :mod:`clio_reach.sweeps.runner`'s
machinery, so that the runner (its compile of a graph's NLPs) can use it too."""

from __future__ import annotations

import tomllib

from ..errors import InputError


def graph_config(cfg):
    """The config every edge of ``cfg``'s graph is planned with: ``cfg`` with the lattice as
    its surface grid (its landing patch), no mirroring, no grow or study, no ``[graph]``, its
    ``objective`` as ``weights.objective`` (the workers' config; its ``jump.p0_m`` is replaced by
    each node's point)."""
    from ..config import load_config_text, to_toml

    if cfg.graph is None:
        raise InputError("graph", "(missing)", "a [graph] table with y_m, z_m (the landing patches)")
    data = tomllib.loads(cfg.source_text)
    data.pop("graph", None)
    lat = cfg.graph.lattice
    sw = {k: v for k, v in data.get("sweep", {}).items() if k not in ("grid", "surface_grid", "grow", "study")}
    sw["mirror"] = "no"
    sw["surface_grid"] = {"y_m": list(lat.y_m), "z_m": list(lat.z_m), "standoff_m": lat.standoff_m,
                          "surface": lat.surface, "patch_m": lat.patch_m, "foot_tol_m": lat.foot_tol_m}
    data["sweep"] = sw
    if cfg.graph.objective is not None:  # the edges' objective (a plan of the energy or the time)
        data.setdefault("weights", {})["objective"] = cfg.graph.objective
    data["name"] = cfg.name
    return load_config_text(f"# the jump graph of {cfg.name}: the config of its edges\n" + to_toml(data), cfg.name)
