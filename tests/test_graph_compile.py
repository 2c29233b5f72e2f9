"""``clio-reach compile`` of a jump graph's config (a [graph], no sweep grid): the NLPs of its
edges, not a crash on the missing grid (compile_nlps took its targets from sweep.grid)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from clio_reach.config import load_config, load_config_text
from clio_reach.sweeps.runner import compile_nlps

ROOT = Path(__file__).resolve().parents[1]


def test_compile_nlps_of_a_graph_config_takes_the_lattice_as_targets():
    cfg = load_config(ROOT / "configs" / "routes-two-ropes.toml")
    assert cfg.sweep.grid is None and cfg.graph is not None
    cfg = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, compiled=True))
    # the test run compiles nothing (its environment says so): the call finds the edges' NLPs
    # and returns how many it compiled here, none
    assert compile_nlps(cfg) == 0


def test_a_graph_build_has_its_edges_nlps_compiled_first_when_it_is_large(tmp_path, monkeypatch):
    """A graph's workers compile nothing (no target's time limit goes to a compile), and
    ``build_graph`` asked for no compile either, so a graph built on an empty NLP cache stayed
    interpreted for its whole build (the 143-node plane graph's first build: 429.9 s, against
    241.9 s compiling first; benchmarks/RESULTS.md, thirteenth session).  It now has its edges' NLPs compiled as a large
    sweep does, before its workers start (``first``) where it has more than COMPILE_FIRST_ROWS
    pairs to plan; a tiny graph compiles them in the background."""
    import pytest

    import clio_reach.sweeps.runner as runner
    import clio_reach.sweeps.workers as workers
    from clio_reach.sweeps.graph import build_graph

    class Asked(Exception):
        pass

    calls = []

    def asked(cfg, *args, **kw):
        calls.append(kw)
        raise Asked   # the build stops here: no solve

    def no_pool(*args, **kw):
        raise AssertionError("the workers started before a compile was asked for")

    monkeypatch.setattr(runner, "compile_nlps", asked)
    monkeypatch.setattr(workers, "_pool", no_pool)
    big = load_config(ROOT / "configs" / "routes-two-ropes.toml")
    with pytest.raises(Asked):
        build_graph(big, tmp_path / "big", jobs=1)
    tiny = load_config_text('name = "t"\n[jump]\np0_m = [0.24, 0.0, -8.0]\n[graph]\ny_m = [0.0, 1.0]\n'
                            'z_m = [-9.0, -8.0]\n', "t")
    with pytest.raises(Asked):
        build_graph(tiny, tmp_path / "tiny", jobs=1)
    assert [kw["first"] for kw in calls] == [True, False]   # 18 886 pairs; 12
