"""The docs stay true to the code: docs/config.md documents every key of every shipped config and
every key the parser accepts (asked of the parser itself), with the parser's defaults and the
units the key names carry; the README stays short; every relative link of the docs resolves."""

from __future__ import annotations

import copy
import dataclasses
import re
import tomllib
from pathlib import Path

import pytest

from clio_reach.config import parse_config
from clio_reach.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
CONFIG_MD = ROOT / "docs" / "config.md"
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "benchmarks" / "RESULTS.md"]
AXIS_KEYS = ("start", "stop", "step")

BASE = {"name": "docs", "jump": {"p0_m": [0.24, 0.0, -8.0]}}
# the tables the parser reads, each as (its documented path, how to reach it in a config that
# parses, the smallest content it needs): the parser is asked which keys each one accepts
TABLES = {
    "": ((), {}),
    "robot": (("robot",), {}),
    "robot.leg": (("robot", "leg"), {}),
    "robot.anchors[]": (("robot", "anchors", 0), {"position_m": [0.0, 0.0, 0.0]}),
    "ocp": (("ocp",), {}),
    "weights": (("weights",), {}),
    "checks": (("checks",), {}),
    "scene": (("scene",), {}),
    "scene.wall": (("scene", "wall"), {}),
    "scene.wall.generate": (("scene", "wall", "generate"), {}),
    "scene.obstacles[]": (("scene", "obstacles", 0), {"apex_m": [0.0, 1.5, 0.0]}),
    "jump": (("jump",), {"p0_m": [0.24, 0.0, -8.0]}),
    "sweep": (("sweep",), {}),
    "sweep.grid": (("sweep", "grid"), {"x_m": [0.754], "y_m": [0.0], "z_m": [-14.0]}),
    "sweep.grid.x_m": (("sweep", "grid", "x_m"), {"start": 0.5, "stop": 1.0, "step": 0.5}),
    "sweep.surface_grid": (("sweep", "surface_grid"), {"y_m": [0.0], "z_m": [-14.0]}),
    "sweep.grow": (("sweep", "grow"), {}),
    "sweep.study": (("sweep", "study"), {"parameter": "robot.mass_kg", "values": [5.0]}),
    "experiments[]": (("experiments", 0), {"name": "e", "target_m": [0.754, 0.0, -14.0]}),
    "graph": (("graph",), {"y_m": [0.0], "z_m": [-14.0]}),
    "graph.forbidden[]": (("graph", "forbidden", 0), {"y_m": [0.0, 1.0], "z_m": [-14.0, -13.0]}),
}
# what a table needs around it (a generated wall is a height map; a grid needs its other axes)
CONTEXT = {"scene.wall.generate": {"scene": {"wall": {"kind": "heightmap"}},
                                   "jump": {"p0_on_wall": {"y_m": 0.0, "z_m": -8.0, "standoff_m": 0.24}}},
           "sweep.grid.x_m": {"sweep": {"grid": {"y_m": [0.0], "z_m": [-14.0]}}},
           "graph.forbidden[]": {"graph": {"y_m": [0.0], "z_m": [-14.0]}}}
UNITS = (("_mps2", "m/s²"), ("_m2", "m²"), ("_Ns", "N·s"), ("_kg", "kg"), ("_N", "N"), ("_s", "s"),
         ("_m", "m"))


def _cells(line: str) -> list[str]:
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]


def documented() -> dict[str, list[str]]:
    """The rows of config.md's key tables: key -> [unit, default, allowed, meaning]."""
    rows = {}
    for line in CONFIG_MD.read_text(encoding="utf-8").splitlines():
        m = re.match(r"\| `([^`]+)` \|", line)
        if m and len(_cells(line)) == 5:
            rows[m.group(1)] = _cells(line)[1:]
    return rows


def _config_keys(table, prefix="") -> set[str]:
    keys = set()
    for k, v in table.items():
        path = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            keys |= _config_keys(v, path)
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for x in v:
                keys |= _config_keys(x, path + "[]")
        else:
            keys.add(path)
    return keys


def _with(data: dict, where: tuple, table: dict) -> dict:
    """A copy of ``data`` with the keys of ``table`` added at ``where`` (dict keys; a 0 after a
    key: the first table of its list)."""
    data = copy.deepcopy(data)
    node = data
    for i, step in enumerate(where):
        if step == 0:
            continue
        node = (node.setdefault(step, [{}])[0] if i + 1 < len(where) and where[i + 1] == 0
                else node.setdefault(step, {}))
    node.update(copy.deepcopy(table))
    return data


def _merge(a: dict, b: dict) -> dict:
    out = copy.deepcopy(a)
    for k, v in b.items():
        both = isinstance(v, dict) and isinstance(out.get(k), dict) and k != "jump"  # one lift-off point
        out[k] = _merge(out[k], v) if both else copy.deepcopy(v)
    return out


def _base(name: str) -> tuple[dict, tuple]:
    where, needed = TABLES[name]
    data = _merge(BASE, CONTEXT.get(name, {}))
    return _with(data, where, needed), where


def accepted_keys(name: str) -> set[str]:
    """The keys the parser accepts in the table ``name``: its unknown-key error lists them."""
    data, where = _base(name)
    probe = _with(data, where, {"zz_no_such_key": 1})
    with pytest.raises(InputError) as err:
        parse_config(probe, "docs")
    assert err.value.field.endswith("zz_no_such_key"), err.value
    allowed = err.value.allowed.removeprefix("one of ")
    return {k.strip() for k in allowed.split(",")}


def test_every_key_of_every_shipped_config_is_documented():
    rows = documented()
    missing = []
    for path in sorted((ROOT / "configs").glob("*.toml")):
        for key in _config_keys(tomllib.loads(path.read_text(encoding="utf-8"))):
            leaf = key.rsplit(".", 1)[-1]
            if key not in rows and not (leaf in AXIS_KEYS and f"<axis>.{leaf}" in rows):
                missing.append(f"{path.name}: {key}")
    assert not missing, missing


@pytest.mark.parametrize("table", sorted(TABLES))
def test_every_key_the_parser_accepts_is_documented(table):
    rows = documented()
    text = CONFIG_MD.read_text(encoding="utf-8")
    for key in accepted_keys(table):
        path = f"{table}.{key}" if table else key
        if table == "sweep.grid.x_m":
            path = f"<axis>.{key}"
        # a key is a row of its own, or a table whose keys are rows (robot.leg, sweep.grid, ...)
        named = any(f"`{form}`" in text for form in (path, f"[{path}]", f"[[{path}]]"))
        assert path in rows or named and any(r.startswith((path + ".", path + "[]")) for r in rows), \
            f"{path} is not in docs/config.md"


def test_the_documented_keys_exist():
    """No row documents a key the parser refuses (a renamed or removed key)."""
    accepted = set()
    for table in TABLES:
        for key in accepted_keys(table):
            accepted.add(f"{table}.{key}" if table and table != "sweep.grid.x_m" else
                         (f"<axis>.{key}" if table else key))
    for name in ("sweep.grid.y_m", "sweep.grid.z_m", "sweep.surface_grid.y_m", "sweep.surface_grid.z_m",
                 "graph.y_m", "graph.z_m"):
        accepted.add(name)
    accepted |= {f"jump.p0_on_wall.{k}" for k in ("y_m", "z_m", "standoff_m")}
    assert sorted(set(documented()) - accepted) == []


def _comparable(cfg):
    """A config's contents, comparable with ==: the scene by the description the hash uses."""
    return (cfg.result_hash(), dataclasses.replace(cfg, scene=None, source_text=""))


# rows whose default is written but not a value that gives the same config when written out:
# a plane given by a point or a normal is a general plane, the default wall is X = 0 itself
NOT_COMPARED = {"scene.wall.point_m", "scene.wall.normal"}


@pytest.mark.parametrize("table", sorted(t for t in TABLES if t not in ("", "sweep.grid.x_m")))
def test_the_documented_defaults_are_the_parsers(table):
    """A config that writes a key's documented default parses to the config that leaves it out."""
    rows = documented()
    data, where = _base(table)
    base = _comparable(parse_config(data, "docs"))
    checked = 0
    for key, (_unit, default, _allowed, _meaning) in rows.items():
        if not key.startswith(table + ".") or "." in key[len(table) + 1:] or key in NOT_COMPARED:
            continue
        m = re.fullmatch(r"`([^`]+)`", default)
        if not m:
            continue  # (required), from the path, ...: no literal to compare
        value = tomllib.loads(f"v = {m.group(1)}")["v"]
        cfg = parse_config(_with(data, where, {key[len(table) + 1:]: value}), "docs")
        assert _comparable(cfg) == base, f"{key}: the documented default {m.group(1)} is not the parser's"
        checked += 1
    assert checked or table in ("scene", "jump", "sweep.grid", "sweep.study", "experiments[]", "graph.forbidden[]")


def test_every_unit_is_the_one_its_key_names():
    for key, (unit, *_rest) in documented().items():
        for suffix, expected in UNITS:
            if key.endswith(suffix):
                assert unit == expected, f"{key}: unit {unit!r}, its name says {expected}"
                break


def test_the_shipped_configs_are_all_listed():
    text = CONFIG_MD.read_text(encoding="utf-8")
    for path in (ROOT / "configs").glob("*.toml"):
        assert f"`{path.name}`" in text, path.name


def test_the_readme_is_short():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 250


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(doc):
    text = doc.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
        if "://" in target:
            continue
        assert (doc.parent / target).exists(), f"{doc.name}: {target}"
