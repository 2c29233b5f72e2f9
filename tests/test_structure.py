"""The shape of the package, read from the modules' own source (``ast``, nothing imported):

* the subpackages' import graph has no circle and only goes down the layers
  (:data:`LAYERS`: physics -> jump -> config -> sweeps -> report -> fullbody -> api -> cli);
* only ``clio_reach/cli/`` imports click;
* no module imports an underscore name of another subpackage;
* every package ``__init__.py`` has a docstring;
* no function is longer than :data:`MAX_FUNCTION_LINES` lines;
* no module but ``clio_reach/keys.py`` rounds to a literal number of decimals that is the key's
  (:data:`clio_reach.keys.KEY_DECIMALS`): the rounding that names a target has one definition.

Every import counts, a function's lazy one too: a lazy import is still an edge of the graph.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "clio_reach"
MAX_FUNCTION_LINES = 120
# the unit of a module (its subpackage, or the top-level module itself) -> its layer; a unit may
# import only units of a lower layer.  The package face ``clio_reach`` (``__version__``, the
# API imported lazily by name), the error type, the verdict vocabulary and the rounding that names
# a target are under everything.
LAYERS = {"clio_reach": 0, "errors": 0, "status": 0, "keys": 0,
          "physics": 1, "jump": 2, "config": 3, "sweeps": 4, "report": 5,
          "fullbody": 6,   # a plan replayed on the full-body robot: the plan, its config, a figure
          "api": 7,        # the Python API: config, sweeps and report, as the CLI uses them
          "cli": 8}


def _modules() -> dict:
    """{dotted module name: file} of every module of the package."""
    mods = {}
    for f in sorted(PKG.rglob("*.py")):
        name = ".".join(f.relative_to(PKG.parent).with_suffix("").parts)
        mods[name.removesuffix(".__init__")] = f
    return mods


MODULES = _modules()
TREES = {m: ast.parse(f.read_text(encoding="utf-8"), str(f)) for m, f in MODULES.items()}


def unit(module: str) -> str:
    """``clio_reach.sweeps.store`` -> ``sweeps``; ``clio_reach.api`` -> ``api``;
    ``clio_reach`` -> ``clio_reach``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def _imports():
    """(module, line, imported module, names) of every import of the package's modules;
    relative imports resolved, ``from a import b`` naming module ``a.b`` when that is one."""
    out = []
    for m, tree in TREES.items():
        base = m.split(".") if MODULES[m].name == "__init__.py" else m.split(".")[:-1]
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                out.extend((m, node.lineno, a.name, ()) for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                if node.level:
                    mod = ".".join(base[: len(base) - node.level + 1] + ([mod] if mod else []))
                names = tuple(a.name for a in node.names)
                out.append((m, node.lineno, mod, names))
                out.extend((m, node.lineno, f"{mod}.{a}", ()) for a in names if f"{mod}.{a}" in MODULES)
    return out


IMPORTS = _imports()


def _own(target: str) -> str | None:
    """The package module ``target`` is (or is in), or None for another package's."""
    while target and target not in MODULES:
        target = target.rpartition(".")[0]
    return target or None


def unit_graph() -> dict:
    """{unit: {unit it imports: [where, ...]}} between different units."""
    graph = {unit(m): {} for m in MODULES}
    for m, line, target, _ in IMPORTS:
        t = _own(target)
        if t is not None and unit(t) != unit(m):
            graph[unit(m)].setdefault(unit(t), []).append(f"{MODULES[m].relative_to(PKG.parent)}:{line}")
    return graph


def test_every_unit_has_a_layer():
    assert set(unit_graph()) <= set(LAYERS), sorted(set(unit_graph()) - set(LAYERS))


def test_no_import_circle_between_subpackages():
    graph = {u: set(ts) for u, ts in unit_graph().items()}
    index, low, stack, on, circles, counter = {}, {}, [], set(), [], [0]

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    where = {tuple(c): [f"{a} -> {b}: {unit_graph()[a][b][0]}" for a in c for b in c if b in unit_graph()[a]]
             for c in circles}
    assert not circles, where


def test_imports_only_go_down_the_layers():
    up = [f"{where[0]}: {u} (layer {LAYERS[u]}) imports {t} (layer {LAYERS[t]})"
          for u, targets in unit_graph().items() for t, where in targets.items()
          if LAYERS.get(t, 99) >= LAYERS.get(u, -1)]
    assert not up, "\n".join(up)


def test_only_cli_imports_click():
    bad = [f"{MODULES[m].relative_to(PKG.parent)}:{line}" for m, line, target, _ in IMPORTS
           if target.split(".")[0] == "click" and unit(m) != "cli"]
    assert not bad, bad


def test_no_underscore_name_from_another_subpackage():
    bad = [f"{MODULES[m].relative_to(PKG.parent)}:{line} {name} from {target}"
           for m, line, target, names in IMPORTS for name in names
           if _own(target) is not None and unit(_own(target)) != unit(m)
           and name.startswith("_") and not name.startswith("__")]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("module", sorted(m for m, f in MODULES.items() if f.name == "__init__.py"))
def test_every_package_init_has_a_docstring(module):
    doc = ast.get_docstring(TREES[module])
    assert doc and len(doc.split()) >= 5, f"{MODULES[module]}: say what lives in this package"


def test_no_function_over_120_lines():
    long = [f"{MODULES[m].relative_to(PKG.parent)}:{node.lineno} {node.name} "
            f"({node.end_lineno - node.lineno + 1} lines)"
            for m, tree in TREES.items() for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, "\n".join(long)


def _literal_key_roundings(tree, decimals: int) -> list:
    """Lines of ``round(v, d)``, ``np.round(v, d)`` and ``x.round(d)`` calls (``decimals=d`` too)
    whose ``d`` is the literal ``decimals``."""
    lines = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
        if name not in ("round", "around"):
            continue
        method = isinstance(f, ast.Attribute) and not (isinstance(f.value, ast.Name) and f.value.id in ("np", "numpy"))
        pos = 0 if method else 1
        args = list(node.args[pos:pos + 1]) + [k.value for k in node.keywords if k.arg in ("decimals", "ndigits")]
        if any(isinstance(a, ast.Constant) and a.value == decimals and not isinstance(a.value, bool) for a in args):
            lines.append(node.lineno)
    return lines


def test_the_key_rounding_has_one_definition():
    from clio_reach.keys import KEY_DECIMALS

    bad = [f"{MODULES[m].relative_to(PKG.parent)}:{line}" for m, tree in TREES.items() if m != "clio_reach.keys"
           for line in _literal_key_roundings(tree, KEY_DECIMALS)]
    assert not bad, "round with clio_reach.keys (key_round, KEY_DECIMALS): " + ", ".join(bad)
    # the check sees what it checks
    seen = ast.parse("a = round(v, 6)\nb = np.round(x, 6)\nc = df.round(6)\nd = np.round(x, decimals=6)\n"
                     "e = round(v, KEY_DECIMALS)\nf = round(v, 3)")
    assert _literal_key_roundings(seen, 6) == [1, 2, 3, 4]


def test_the_graph_is_read_from_the_source():
    """The checks see what they check: a known edge of each kind is in the graph."""
    graph = unit_graph()
    assert "physics" in graph["jump"] and "jump" in graph["config"] and "config" in graph["sweeps"]
    assert "sweeps" in graph["cli"] and "errors" in graph["config"]
    assert any(t == "click" for m, _, t, _ in IMPORTS if unit(m) == "cli")
    assert len(MODULES) > 50
