"""Studies: one sweep per value of any config field (``[sweep.study]``).

A config with ::

    [sweep.study]
    parameter = "robot.anchors[1].position_m[1]"   # a config field, as a path into the TOML
    values = [2.0, 3.0, 4.0, 5.0, 6.0]
    name = "anchor_spacing_m"                      # the column (default: from the path)

is run as one sweep per value: the config with that field set to the value (every value is
validated as the field itself is: exit 2 naming ``sweep.study.values[i]``, the field and what
is allowed).  Paths are dotted keys with ``[i]`` list indices: ``robot.fr_max_N``,
``robot.mass_kg``, ``robot.leg.fu_max_N``, ``ocp.n_intervals``, ``jump.p0_m[2]``.  Named
parameters: ``ropes`` -- the number of ropes, the first k of ``[[robot.anchors]]`` (the
one-vs-two-ropes study).  The mu list (``sweep.mu``) stays the inner study of every value.

Layout of a study folder (default ``results/<config name>/``)::

    _clio_reach_study.json                 the study: parameter, column, values, config TOML
    anchor_spacing_m=2.0/                  one ordinary dataset per value (its own metadata,
        _clio_reach.json                   mu_<value> partitions, warm starts, lock; see
        mu_0.8/part-....parquet            clio_reach.sweeps.dataset)
    anchor_spacing_m=3.0/...

The value folders are Hive ``column=value`` names and the value is not stored inside the files,
so a generic reader of the study folder sees the study parameter as one more column beside
``mu``: ``pandas.read_parquet(root)``, ``pyarrow.dataset.dataset(root, partitioning="hive")``,
DuckDB ``read_parquet('root/**/*.parquet', hive_partitioning=true)``.  Their type inference
makes it a string (``"2.0"``); give the type to get numbers (pyarrow:
``partitioning=ds.partitioning(pa.schema([("anchor_spacing_m", pa.float64())]), flavor="hive")``,
DuckDB: ``hive_types={'anchor_spacing_m': 'DOUBLE'}``).  :func:`load_study` (the supported
reader) returns it as float64.

Each value's sweep resumes on its own (its dataset is keyed by its own config hash).  A value
whose dataset has no plans at a mu yet is seeded from the plans of the nearest value already
done (at the same mu), as a mu is seeded from the nearest mu; a seed whose NLP has another size
(another N, another number of ropes) is not used (:func:`clio_reach.sweeps.chains.run_chain`).
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from .atomic import atomic_write_bytes

STUDY_FILE = "_clio_reach_study.json"
MAX_STUDY_VALUES = 100
NAMED = {"ropes": "the number of ropes: the first k of [[robot.anchors]]"}
# sections a study may change (sweep, name and experiments describe the study itself)
STUDY_SECTIONS = ("robot", "ocp", "weights", "checks", "scene", "jump")
_PATH_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\[\d+\])*(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+\])*)*$")
# columns of a dataset's rows that a study column may not shadow
_TAKEN = ("mu", "x_m", "y_m", "z_m", "status", "mirrored")


@dataclass(frozen=True)
class Study:
    """``[sweep.study]``: the config field ``parameter`` (a path or a named parameter), its
    ``values`` (in run order) and the ``column`` that holds the value in the study's rows."""

    parameter: str
    values: tuple
    column: str

    def folder(self, value) -> str:
        """The value's dataset folder name, ``column=value`` (Hive style)."""
        return f"{self.column}={_value_text(value)}"


def _value_text(value) -> str:
    if isinstance(value, int):
        return str(value)
    return repr(round(float(value), 6) + 0.0)


def parse_path(parameter: str, fieldname: str = "sweep.study.parameter") -> list:
    """``"robot.anchors[1].position_m[1]"`` -> ``["robot", "anchors", 1, "position_m", 1]``."""
    allowed = (f"a config field as a path, e.g. robot.fr_max_N or robot.anchors[1].position_m[1], "
               f"in {', '.join(STUDY_SECTIONS)}; or one of: {', '.join(NAMED)}")
    if not isinstance(parameter, str) or not _PATH_RE.match(parameter):
        raise InputError(fieldname, parameter, allowed)
    steps = []
    for part in parameter.split("."):
        key, *idx = re.split(r"\[", part)
        steps.append(key)
        steps.extend(int(i.rstrip("]")) for i in idx)
    if parameter not in NAMED and (steps[0] not in STUDY_SECTIONS or len(steps) < 2):
        raise InputError(fieldname, parameter, allowed)
    return steps


def parse_study(table, data: dict) -> Study:
    """Validate the ``[sweep.study]`` table of the config ``data`` (the parsed TOML); the
    config parser then checks every value by parsing its config (:func:`variant_data`)."""
    f = "sweep.study"
    if not isinstance(table, dict):
        raise InputError(f, table, "a table with parameter, values and optionally name")
    unknown = sorted(set(table) - {"parameter", "values", "name"})
    if unknown:
        raise InputError(f"{f}.{unknown[0]}", table[unknown[0]], "one of parameter, values, name")
    if "parameter" not in table:
        raise InputError(f"{f}.parameter", "(missing)", "a config field, e.g. robot.fr_max_N")
    parameter = table["parameter"]
    steps = parse_path(parameter)
    values = table.get("values")
    if not isinstance(values, list) or not values or len(values) > MAX_STUDY_VALUES:
        raise InputError(f"{f}.values", values, f"a list of 1 to {MAX_STUDY_VALUES} numbers")
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{f}.values[{i}]", v, "a finite number")
    if len({_value_text(v) for v in values}) != len(values):
        raise InputError(f"{f}.values", values, "distinct values (to 1e-6)")
    default = parameter if parameter in NAMED else (
        str(steps[-1]) if len(steps) == 2 else re.sub(r"\W+", "_", parameter.split(".", 1)[1]).strip("_"))
    column = table.get("name", default)
    if not isinstance(column, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,63}", column) or column in _TAKEN:
        raise InputError(f"{f}.name", column, "a column name of letters, digits and _ (not "
                         + ", ".join(_TAKEN) + ")")
    return Study(parameter, tuple(values), column)


def variant_data(data: dict, study: Study, value, fieldname: str = "sweep.study.values") -> dict:
    """A copy of the config ``data`` with the study's field set to ``value`` and without the
    study table (an ordinary config of one sweep)."""
    out = copy.deepcopy(data)
    out["sweep"].pop("study", None)
    if study.parameter == "ropes":
        anchors = out.get("robot", {}).get("anchors")
        if not isinstance(anchors, list) or not anchors:
            raise InputError("sweep.study.parameter", "ropes", "a study of a robot with [[robot.anchors]]")
        if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= len(anchors):
            raise InputError(fieldname, value, f"an integer from 1 to {len(anchors)} (the anchors listed)")
        out["robot"]["anchors"] = anchors[:value]
        return out
    steps = parse_path(study.parameter)
    node, where = out, steps[0]
    for step, nxt in zip(steps[:-1], steps[1:]):
        if isinstance(step, int):
            ok = isinstance(node, list) and step < len(node)
        else:
            ok = isinstance(node, dict)
            if ok and step not in node and not isinstance(nxt, int):
                node[step] = {}  # a table the config leaves at its defaults
            ok = ok and step in node
        if not ok:
            raise InputError("sweep.study.parameter", study.parameter,
                             f"a field of this config ({where} is not in it)")
        node = node[step]
        where += f"[{nxt}]" if isinstance(nxt, int) else f".{nxt}"
    last = steps[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise InputError("sweep.study.parameter", study.parameter, f"a field of this config ({where} is not in it)")
    elif not isinstance(node, dict):
        raise InputError("sweep.study.parameter", study.parameter, f"a field of this config ({where} is not a table)")
    old = node[last] if isinstance(last, int) or last in node else None
    if isinstance(old, (dict, list)) or isinstance(old, str):
        raise InputError("sweep.study.parameter", study.parameter, "a numeric field (not a table, list or string)")
    node[last] = float(value) if isinstance(old, float) else value
    return out


def variant_configs(cfg) -> list:
    """[(value, Config)] of a config with a study, in the study's order; each config named
    ``<name>/<folder>`` and carrying its own TOML text (what the workers parse)."""
    from ..config import parse_config

    data = tomllib.loads(cfg.source_text)
    out = []
    for i, v in enumerate(cfg.study.values):
        d = variant_data(data, cfg.study, v, f"sweep.study.values[{i}]")
        text = (f"# {cfg.name}: the study {cfg.study.parameter} = {v!r} (made from the config below by "
                f"clio_reach.sweeps.study)\n" + to_toml(d))
        try:
            vcfg = parse_config(d, cfg.name, text)
        except InputError as exc:
            raise InputError(f"sweep.study.values[{i}]", v, f"{exc.field}: {exc.allowed}") from None
        out.append((v, vcfg))
    return out


# --- a TOML writer for the parsed config (tables, arrays of tables, numbers, strings, bools) ---

def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if not isinstance(v, float) or math.isfinite(v) else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_scalar(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def to_toml(data: dict, prefix: str = "") -> str:
    """TOML text of ``data`` (what :mod:`tomllib` reads back as ``data``)."""
    lines, tables = [], []
    for k, v in data.items():
        key = json.dumps(k)
        if isinstance(v, dict):
            tables.append((f"{prefix}{key}", v, False))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            tables.extend((f"{prefix}{key}", x, True) for x in v)
        else:
            lines.append(f"{key} = {_scalar(v)}")
    for name, t, array in tables:
        lines.append(f"\n[[{name}]]" if array else f"\n[{name}]")
        lines.append(to_toml(t, name + ".").strip("\n"))
    return "\n".join(x for x in lines if x != "") + "\n"


# --- running and reading a study --------------------------------------------------------------

def study_root_metadata(cfg) -> dict:
    return {"format": "clio-reach study", "parameter": cfg.study.parameter, "column": cfg.study.column,
            "values": list(cfg.study.values), "config_name": cfg.name, "config_toml": cfg.source_text,
            "folders": [cfg.study.folder(v) for v in cfg.study.values]}


def _write_root(root: Path, meta: dict) -> None:
    root.mkdir(parents=True, exist_ok=True)
    path = root / STUDY_FILE
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old = None
        if isinstance(old, dict) and old.get("column") not in (None, meta["column"]):
            raise InputError("--out", str(root), f"a study folder of {meta['column']} (it holds a study of "
                             f"{old.get('column')}); another --out")
    atomic_write_bytes(path, json.dumps(meta, indent=1).encode("utf-8"))  # fsync'ed, as the store's files


def nearest_done(value, done: list):
    """The value of ``done`` nearest ``value`` (ties: the smaller), or None."""
    return min(done, key=lambda d: (abs(d - value), d)) if done else None


def run_study(cfg, out, echo=print, refine: int = 0, **sweep_kw) -> list:
    """Run (or resume) the sweep of every study value into ``out/<column>=<value>/``; each
    value's first plans at a mu seeded from the nearest value done before it; with ``refine``
    K > 0 each value's frontier is then refined (:func:`clio_reach.sweeps.refine.run_refine`,
    its reports in ``SweepReport.refine``).  Returns [(value, SweepReport)]."""
    import dataclasses

    from .refine import run_refine
    from .runner import run_sweep

    root = Path(out)
    # the mu list of ``cfg`` (e.g. sweep --mu) for every value: the workers get mu as an argument
    variants = [(v, dataclasses.replace(c, sweep=dataclasses.replace(c.sweep, mu=cfg.sweep.mu)))
                for v, c in variant_configs(cfg)]
    _write_root(root, study_root_metadata(cfg))
    reports, done = [], []
    for value, vcfg in variants:
        seed_value = nearest_done(value, done)
        seed_dir = root / cfg.study.folder(seed_value) if seed_value is not None else None
        echo(f"{cfg.study.column} = {value:g}" + (f" (seeded from {cfg.study.column} = {seed_value:g})"
                                                 if seed_value is not None else ""))
        rep = run_sweep(vcfg, root / cfg.study.folder(value), seed_dataset=seed_dir, **sweep_kw)
        if refine:
            rep.refine = run_refine(vcfg, root / cfg.study.folder(value), refine, **sweep_kw)
        reports.append((value, rep))
        done.append(value)
    return reports


def read_study_metadata(path) -> dict | None:
    p = Path(path) / STUDY_FILE
    if not p.is_file():
        return None
    try:
        meta = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise InputError("PATH", str(path), f"a study folder with a readable {STUDY_FILE}") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("column"), str) or not isinstance(meta.get("values"), list):
        raise InputError("PATH", str(path), f"a study folder ({STUDY_FILE} names no column and values)")
    return meta


def load_study(path, columns=None) -> pd.DataFrame:
    """The rows of every value's dataset of the study at ``path``, with the study column
    (float64) first; values not swept yet are left out."""
    from .dataset import load_results

    meta = read_study_metadata(path)
    if meta is None:
        raise InputError("PATH", str(path), f"a study folder (with {STUDY_FILE})")
    col = meta["column"]
    frames = []
    for v, folder in zip(meta["values"], meta.get("folders") or []):
        d = Path(path) / folder
        if not d.is_dir():
            continue
        df = load_results(d, columns=columns)
        df.insert(0, col, float(v))
        frames.append(df)
    if not frames:
        raise InputError("PATH", str(path), "a study with at least one value swept")
    return pd.concat(frames, ignore_index=True)


def wall_area_m2(df: pd.DataFrame) -> float:
    """Reachable wall area [m^2] of sweep rows of one mu: the (Y, Z) grid cells of the
    reachable targets (the Voronoi cell of each grid line, :func:`clio_reach.sweeps.summary.grid_widths`),
    as seen facing the wall (the front-view map); on a surface grid with refined rows (``sweep
    --refine``), corrected by the refined frontier (:func:`clio_reach.sweeps.frontier.refined_area`)."""
    from ..status import REACHABLE
    from .frontier import is_surface, map_grid, refined_area, split_refined
    from .summary import KEY_DECIMALS, grid_widths

    df, refined = split_refined(df)
    if len(refined) and len(df) and is_surface(df):  # the wall's frontier refined (sweep --refine)
        return refined_area(map_grid(df, surface=True), refined)
    ys = np.round(df["y_m"].astype(float).to_numpy(), KEY_DECIMALS) + 0.0
    zs = np.round(df["z_m"].astype(float).to_numpy(), KEY_DECIMALS) + 0.0
    wy, wz = grid_widths(ys), grid_widths(zs)
    reach = df["status"].to_numpy(dtype=object) == REACHABLE
    return float(sum(wy[y] * wz[z] for y, z in set(zip(ys[reach].tolist(), zs[reach].tolist()))))


def summarise_study(df: pd.DataFrame, column: str) -> pd.DataFrame:
    """One row per (study value, mu): the study column, then :func:`clio_reach.sweeps.summary.summarise`'s
    columns, then ``reachable_wall_area_m2`` (:func:`wall_area_m2`)."""
    from .summary import summarise

    rows = []
    for v in sorted(df[column].unique()):
        part = df[df[column] == v]
        s = summarise(part)
        s.insert(0, column, float(v))
        s["reachable_wall_area_m2"] = [wall_area_m2(part[np.isclose(part["mu"].astype(float), m)])
                                       for m in s["mu"]]
        rows.append(s)
    return pd.concat(rows, ignore_index=True)
