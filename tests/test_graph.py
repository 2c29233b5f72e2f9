"""The jump graph (issue 35): ``[graph]`` parsed and checked, ``clio-reach graph`` on a tiny
lattice (edges from every lift-off node, the Parquet store readable by pandas, resumable),
``clio-reach route`` (Dijkstra over the stored verified edges: energy the sum of the stored
edges', forbidden patches never landings, --max-jumps, exit codes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clio_reach.config import parse_config
from clio_reach.errors import InputError

BASE = {"name": "g", "jump": {"p0_m": [0.24, 0.0, -8.0]}}


def _graph(**kw):
    return parse_config({**BASE, "graph": {"y_m": [0.0, 1.0, 2.0], "z_m": [-9.0, -8.0], **kw}}, "g").graph


def test_a_graph_section_gives_its_lattice_costs_and_forbidden_nodes():
    g = _graph(cost=[[0.0, 1.0, math.inf], [0.0, 0.0, 2.5]], forbidden=[{"y_m": [0.0, 0.5], "z_m": [-8.0, -8.0]}])
    assert g.y_m == (0.0, 1.0, 2.0) and g.z_m == (-9.0, -8.0) and g.lattice.standoff_m == 0.24
    c = g.costs()
    assert c.shape == (2, 3) and c[0, 1] == 1.0 and c[1, 2] == 2.5
    assert math.isinf(c[0, 2]) and math.isinf(c[1, 0]) and np.isfinite(c).sum() == 4
    assert g.node_of(1.0, -9.0) == (1, 0)
    with pytest.raises(InputError, match="--to"):
        g.node_of(0.5, -9.0, "--to")
    assert parse_config(BASE, "g").graph is None


def test_a_cost_file_npz_or_csv_is_read_over_the_lattice(tmp_path):
    np.savez(tmp_path / "c.npz", cost=np.array([[0.0, 1.0, np.inf], [3.0, 0.0, 0.0]]))
    (tmp_path / "c.csv").write_text("0,1,inf\n3,0,0\n")
    for name in ("c.npz", "c.csv"):
        g = parse_config({**BASE, "graph": {"y_m": [0.0, 1.0, 2.0], "z_m": [-9.0, -8.0], "cost": name}}, "g",
                         base=tmp_path).graph
        assert g.costs()[1, 0] == 3.0 and math.isinf(g.costs()[0, 2]), name


@pytest.mark.parametrize("table, field", [
    ({"cost": [[0.0, 1.0]]}, "graph.cost"),                                 # another shape
    ({"cost": [[0.0, math.nan, 0.0], [0.0, 0.0, 0.0]]}, r"graph.cost\[0\]\[1\]"),
    ({"cost": [[0.0, -1.0, 0.0], [0.0, 0.0, 0.0]]}, r"graph.cost\[0\]\[1\]"),
    ({"cost": [["a", 0.0, 0.0], [0.0, 0.0, 0.0]]}, r"graph.cost\[0\]\[0\]"),
    ({"cost": "no-such-file.npz"}, "graph.cost"),
    ({"forbidden": [{"y_m": [1.0, 0.0], "z_m": [-9.0, -8.0]}]}, r"graph.forbidden\[0\].y_m"),
    ({"forbidden": [{"y_m": [0.0, 1.0]}]}, r"graph.forbidden\[0\].z_m"),
    ({"standoff_m": -0.1}, "graph.standoff_m"),
    ({"y_m": [0.0, 0.0]}, "graph.y_m"),
    ({"nodes": 3}, "graph.nodes"),
])
def test_bad_graph_input_names_its_field(table, field):
    with pytest.raises(InputError, match=field):
        _graph(**table)


def test_a_cost_file_of_another_shape_is_refused(tmp_path):
    (tmp_path / "c.csv").write_text("0,1\n3,0\n")
    with pytest.raises(InputError, match="graph.cost.*2 x 3"):
        parse_config({**BASE, "graph": {"y_m": [0.0, 1.0, 2.0], "z_m": [-9.0, -8.0], "cost": "c.csv"}}, "g",
                     base=tmp_path)
