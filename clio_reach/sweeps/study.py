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
    anchor_spacing_m_2.0/                  one ordinary dataset per value (its own metadata,
        _clio_reach.json                   mu_<value> partitions, warm starts, lock; see
        _clio_reach_constants.json         clio_reach.sweeps.dataset), the value a float64
        mu_0.8/part-....parquet            column of every part file
    anchor_spacing_m_3.0/...

The value is a column of every part file (``anchor_spacing_m``, float64; the store's constant
columns, :func:`clio_reach.sweeps.store.write_constants`) and the folders are deliberately not
Hive ``column=value`` names (as ``mu_<value>`` is not), so every generic reader of the study
folder sees the study parameter as one more float64 column beside ``mu``, with no type to give:
``pandas.read_parquet(root)``, ``pyarrow.dataset.dataset(root, partitioning="hive")``, DuckDB
``read_parquet('root/**/*.parquet', hive_partitioning=true)``; :func:`load_study` (the supported
reader) too.  The column never takes a dataset column's name: a study of ``robot.mass_kg`` is
the column ``study_mass_kg`` (:func:`clio_reach.config.study.default_column`).  Studies stored
before (Hive ``column=value`` folders, the value not in the files) are still read and resumed
in their folders (:func:`value_folders`); generic readers need the column's type there.

Each value's sweep resumes on its own (its dataset is keyed by its own config hash).  A value
whose dataset has no plans at a mu yet is seeded from the plans of the nearest value already
done (at the same mu), as a mu is seeded from the nearest mu; a seed whose NLP has another size
(another N, another number of ropes) is not used (:func:`clio_reach.sweeps.chains.run_chain`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..config.study import to_toml, value_text  # noqa: F401 - to_toml re-exported
from ..errors import InputError
from .atomic import atomic_write_bytes

STUDY_FILE = "_clio_reach_study.json"


def variant_configs(cfg) -> list:
    """[(value, Config)] of a config with a study, in the study's order; each config named
    ``<name>`` and carrying its own TOML text (what the workers parse): the configs
    :func:`clio_reach.config.parse_config` parsed and checked, once."""
    return list(cfg.study.variants)


# --- running and reading a study --------------------------------------------------------------

def value_folders(cfg, root) -> dict:
    """{value: its dataset's folder name} of the study of ``cfg`` in the folder ``root``:
    ``<column>_<value>`` (:meth:`~clio_reach.config.study.Study.folder`), or the Hive
    ``<column>=<value>`` folder a study stored before the value was a column of its files, when
    ``root`` holds one of this column (it keeps being read and resumed as it is)."""
    old = {}
    try:
        meta = read_study_metadata(root)
    except InputError:
        meta = None
    if meta and meta.get("column") == cfg.study.column:
        for v, f in zip(meta["values"], meta.get("folders") or []):
            if isinstance(f, str) and "=" in f and (Path(root) / f).is_dir():
                old[value_text(v)] = f
    return {v: old.get(value_text(v), cfg.study.folder(v)) for v in cfg.study.values}


def study_datasets(cfg, root) -> list:
    """[(value, config, dataset folder)] of the study of ``cfg`` in ``root``, each config with
    ``cfg``'s mu list (e.g. ``sweep --mu``: the workers get mu as an argument)."""
    import dataclasses

    folders = value_folders(cfg, root)
    return [(v, dataclasses.replace(c, sweep=dataclasses.replace(c.sweep, mu=cfg.sweep.mu)), Path(root) / folders[v])
            for v, c in variant_configs(cfg)]


def prepare_study(cfg, root) -> list:
    """Write the study folder ``root``'s metadata and, in every value's dataset folder, the
    value as a constant column of its files (:func:`clio_reach.sweeps.store.write_constants`:
    every reader of the study folder sees it as a float64 column); returns
    :func:`study_datasets`.  InputError when ``root`` holds a study of another column."""
    from .store import write_constants

    root = Path(root)
    runs = study_datasets(cfg, root)
    write_study_root(root, study_root_metadata(cfg, [o.name for _, _, o in runs]))
    for v, _, folder in runs:
        if "=" not in folder.name:  # a Hive folder of an older study: the value is its name's
            write_constants(folder, {cfg.study.column: float(v)})
    return runs


def study_root_metadata(cfg, folders=None) -> dict:
    """The metadata of a study folder (:data:`STUDY_FILE`); ``folders``: the value folders'
    names (default: :meth:`~clio_reach.config.study.Study.folder`'s)."""
    return {"format": "clio-reach study", "parameter": cfg.study.parameter, "column": cfg.study.column,
            "values": list(cfg.study.values), "config_name": cfg.name, "config_toml": cfg.source_text,
            "folders": list(folders) if folders is not None else [cfg.study.folder(v) for v in cfg.study.values]}


def write_study_root(root: Path, meta: dict) -> None:
    """Write the study folder's metadata (:data:`STUDY_FILE`); InputError when the folder holds a
    study of another column."""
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
    """Run (or resume) the sweep of every study value into ``out/<column>_<value>/``; each
    value's first plans at a mu seeded from the nearest value done before it; with ``refine``
    K > 0 each value's frontier is then refined (:func:`clio_reach.sweeps.refine.run_refine`,
    its reports in ``SweepReport.refine``).  Returns [(value, SweepReport)]."""
    from .refine import run_refine
    from .runner import run_sweep

    root = Path(out)
    runs = prepare_study(cfg, root)
    folder_of = {v: o for v, _, o in runs}
    reports, done = [], []
    for value, vcfg, folder in runs:
        seed_value = nearest_done(value, done)
        seed_dir = folder_of[seed_value] if seed_value is not None else None
        echo(f"{cfg.study.column} = {value:g}" + (f" (seeded from {cfg.study.column} = {seed_value:g})"
                                                 if seed_value is not None else ""))
        rep = run_sweep(vcfg, folder, seed_dataset=seed_dir, **sweep_kw)
        if refine:
            rep.refine = run_refine(vcfg, folder, refine, **sweep_kw)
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
        if col in df.columns:  # a study stored before columns were kept apart (of robot.mass_kg: mass_kg)
            df = df.drop(columns=[col])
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
    from .frontier import is_surface, split_refined
    from .grid_edges import wall_cells_area

    df, refined = split_refined(df)
    surface = bool(len(df)) and is_surface(df)  # the wall's frontier refined (sweep --refine)
    return wall_cells_area(df, refined if surface else None)[1]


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
