"""``clio-reach compile`` of a jump graph's config (a [graph], no sweep grid): the NLPs of its
edges, not a crash on the missing grid (compile_nlps took its targets from sweep.grid)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from clio_reach.config import load_config
from clio_reach.sweeps.runner import compile_nlps

ROOT = Path(__file__).resolve().parents[1]


def test_compile_nlps_of_a_graph_config_takes_the_lattice_as_targets():
    cfg = load_config(ROOT / "configs" / "routes-two-ropes.toml")
    assert cfg.sweep.grid is None and cfg.graph is not None
    cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=True))
    # the test run compiles nothing (its environment says so): the call finds the edges' NLPs
    # and returns how many it compiled here, none
    assert compile_nlps(cfg) == 0
