"""The on-disk format of a sweep's dataset and its readers (the writer is :mod:`clio_reach.sweeps.store`).

Layout of a dataset folder (default ``results/<config name>/``)::

    _clio_reach.json                 dataset metadata: config TOML text, hash, name, created
                                     time, provenance (versions, git commit, solver source hash)
    _clio_reach.lock                 present while a sweep writes (pid, host, start time)
    _clio_reach_fill.json            the mu whose hole filling finished (config hash, mu list)
    mu_0.7/part-00000000-<pid>-<token>.parquet      result rows (zstd-compressed Parquet)
    mu_0.7/part-00000001-<pid>-<token>.parquet
    mu_0.8/...
    _warm/mu_0.7/warm-00000002-<pid>-<token>.arrow  the NLP solutions behind reachable rows
                                                    (warm starts; read only by the sweep)

* One folder per friction coefficient, ``mu_<repr of mu rounded to 1e-6>``; the ``mu`` column
  (float64) inside every file is the value.  The folders are deliberately not Hive
  ``mu=...`` names, so that every generic reader sees one float ``mu`` column:
  ``pandas.read_parquet(root)``, ``pyarrow.dataset.dataset(root, partitioning="hive")``,
  DuckDB ``read_parquet('root/**/*.parquet', hive_partitioning=true)`` all read the dataset
  (tested; names starting with ``_`` or ``.`` -- metadata, lock, warm starts, temporary files
  -- are ignored by pyarrow's readers, and the warm starts are not ``*.parquet``).  Datasets of
  format 1 (``mu=0.7`` folders, ``failed`` / ``unverified`` statuses) are still read.
  :func:`load_results` is the supported reader: it reads file by file, so one bad file cannot
  poison the dataset.
* A finished mu's part files (one per warm-start chain while the sweep runs) are compacted into
  one (:meth:`SweepStore.compact`), atomically and resumably.
* Every part file appears atomically: it is written to ``.part-....parquet.tmp`` in the same
  folder, flushed and fsync'ed, renamed with :func:`os.replace`, and the folder is fsync'ed.  A
  crash leaves at most a temporary file, which readers skip (and report) and the next writer
  removes.  Names starting with ``.`` or ``_`` are ignored by pyarrow's dataset readers as well.
* Part files are numbered by a dataset-wide sequence number (continued from the files on disk
  when a store opens), so "last written" is well defined across runs: a key written twice
  (see ``on_existing="replace"``) resolves to the row of the highest-numbered file.
* Every file's schema metadata carries the dataset metadata (key ``clio_reach``), so a file
  copied out of its folder still says which config made it, and the dataset can be recovered if
  the JSON file is lost.

Writers must hold the folder's lock (:meth:`clio_reach.sweeps.store.SweepStore.lock`).
"""

from __future__ import annotations

import json
import logging
import math
import numbers
import os
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .. import status as _status
from ..errors import InputError
from ..keys import KEY_DECIMALS, key_round

logger = logging.getLogger("clio_reach.sweeps.store")

_F = pa.float64()
_I = pa.int64()
_S = pa.string()
_B = pa.bool_()
_L = pa.list_(pa.float64())
_LL = pa.list_(pa.list_(pa.float64()))  # one list per rope

COLUMNS: list[tuple[str, pa.DataType]] = [
    ("mu", _F), ("x_m", _F), ("y_m", _F), ("z_m", _F),
    ("status", _S), ("reason", _S), ("solver_status", _S),
    ("iterations", _I), ("attempts", _I), ("warm_start", _S),
    ("solve_time_s", _F), ("tf_s", _F), ("fun_N", _F), ("fut_N", _F), ("kf_J", _F),
    ("winch_energy_J", _F), ("winch_motor_J", _F), ("winch_brake_J", _F), ("winch_effort", _F),
    ("final_error_m", _F), ("miss_distance_m", _F), ("min_clearance_m", _F),
    # which OCP made a reachable row's plan ("hard" | "miss"), and which transcription computed
    # the miss distance of a row that is not reachable ("fine" | "screen": an upper bound)
    ("plan_source", _S), ("miss_source", _S),
    ("fr_N", _L), ("impulse_model", _S), ("tth_s", _F), ("mass_kg", _F),
    ("p0_m", _L), ("normal", _L), ("tangent", _L), ("mirrored", _B),
    ("config_hash", _S), ("clio_reach_version", _S), ("casadi_version", _S),
    # the K-rope, 3-D push plan: every rope's Fr profile [N] (fr_N is the first rope's), every
    # rope's winch energies [J] and effort (the winch_* columns above are their totals), the
    # push's third component Fub [N] and its frame ("surface" | "rope"); datasets written before
    # these columns read them as nulls (a single-rope, 2-D push plan: fr_N, Fub = 0, "surface")
    ("fub_N", _F), ("push_frame", _S), ("fr_ropes_N", _LL),
    ("winch_energy_ropes_J", _L), ("winch_motor_ropes_J", _L), ("winch_brake_ropes_J", _L),
    ("winch_effort_ropes", _L),
    # landing patches (issue 11): the patch's side [m] (0: a point target) and where the
    # replayed jump lands (its p(tf) [m]; the planned one without a replay)
    ("patch_m", _F), ("land_x_m", _F), ("land_y_m", _F), ("land_z_m", _F),
    # the frontier's refinement (clio_reach.sweeps.frontier): 0 for a grid target, l >= 1 for the
    # midpoint planned at bisection level l; datasets written before read it as nulls (= 0)
    ("refine_level", _I),
    # the boundaries [s] of the plan's control intervals (fr_N[k] acts on [t_k, t_k+1]: for a box
    # or gaussian pulse the push [0, Tth] and N equal intervals of [Tth, tf]); datasets written
    # before read it as nulls (N equal intervals of [0, tf], the grid of every plan then)
    ("t_controls_s", _L),
    # the lift-off point [m] (p0_m's components, as columns: a jump graph, clio_reach.sweeps.graph,
    # holds the edges of many lift-off points); datasets written before read them as nulls (p0_m)
    ("p0_x_m", _F), ("p0_y_m", _F), ("p0_z_m", _F),
]
# the NLP solution behind a reachable row (primal, bound and constraint multipliers), kept so
# that hole filling and the next mu can warm-start from it after a crash or a resume: not a
# result, so it lives in the warm-start store beside the tables (``_warm/``), read by the sweep
WARM_COLUMNS: list[tuple[str, pa.DataType]] = [
    ("x_m", _F), ("y_m", _F), ("z_m", _F), ("sol_w", _L), ("sol_lam_x", _L), ("sol_lam_g", _L),
]
WARM_NAMES = ("sol_w", "sol_lam_x", "sol_lam_g")
WARM_SCHEMA = pa.schema([pa.field(name, typ) for name, typ in WARM_COLUMNS])
WARM_DIR = "_warm"
COMPRESSION = "zstd"  # every Parquet reader (pyarrow, DuckDB, polars, Spark) reads it
COLUMN_NAMES: list[str] = [name for name, _ in COLUMNS]
SCHEMA = pa.schema([pa.field(name, typ) for name, typ in COLUMNS])
KEY_COLUMNS = ("mu", "x_m", "y_m", "z_m")
STATUSES = _status.STATUSES

METADATA_FILE = "_clio_reach.json"
LOCK_FILE = "_clio_reach.lock"
FILL_FILE = "_clio_reach_fill.json"
SCHEMA_METADATA_KEY = b"clio_reach"
FORMAT_NAME = "clio-reach-sweep"
FORMAT_VERSION = 2  # 2: mu_<value> folders, warm starts in _warm/, statuses of clio_reach.status

_PART_RE = re.compile(r"^part-(\d{8,})-(\d+)-([0-9a-f]+)\.parquet$")
_WARM_RE = re.compile(r"^warm-(\d{8,})-(\d+)-([0-9a-f]+)\.arrow$")
_TMP_RE = re.compile(r"^\.(part|warm)-.*\.tmp$")
_ROOT_TMP_RE = re.compile(r"^\.(" + re.escape(METADATA_FILE) + "|" + re.escape(FILL_FILE) + r")\..*\.tmp$")
_MU_DIR_RE = re.compile(r"^mu[_=](.+)$")  # mu_0.7 (format 2), mu=0.7 (format 1, read only)


class StoreWarning(UserWarning):
    """Something in a dataset was skipped or taken over; the message names the file."""


# --------------------------------------------------------------------------- keys and names

def _round_key(v) -> float:
    r = key_round(v)
    if not math.isfinite(r):
        raise ValueError(f"key value must be finite, got {v!r}")
    return r


def target_key(mu, x, y, z) -> tuple[float, float, float, float]:
    """The key identifying a (mu, target): each value rounded to 1e-6 (so 0.1 + 0.2 and 0.3 are
    the same target, and -0.0 is 0.0).  Raises ValueError on NaN or infinite values."""
    return (_round_key(mu), _round_key(x), _round_key(y), _round_key(z))


def point_key(x, y, z) -> tuple[float, float, float]:
    """The key of a target point [m] in the store's (and its warm starts') dicts: each coordinate
    rounded as :func:`target_key` rounds it."""
    return (_round_key(x), _round_key(y), _round_key(z))


def mu_dir_name(mu) -> str:
    """The folder of a friction coefficient: ``mu_<repr of mu rounded to 1e-6>``.  Not a Hive
    ``key=value`` name on purpose: ``mu`` is a float64 column inside every file, and a Hive
    folder name would make generic readers add a second, string-typed ``mu`` that clashes."""
    return f"mu_{_round_key(mu)!r}"



def _warn(msg: str) -> None:
    logger.warning(msg)
    warnings.warn(msg, StoreWarning, stacklevel=3)




# --------------------------------------------------------------------------- reading a folder

def _read_metadata_json(root: Path) -> tuple[dict | None, str | None]:
    """(metadata, problem): metadata None when missing or unreadable; problem says why if
    it is corrupt."""
    path = root / METADATA_FILE
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return None, None
    except OSError as exc:
        return None, f"{path}: unreadable ({exc})"
    try:
        meta = json.loads(raw.decode("utf-8"))
        if not isinstance(meta, dict) or not isinstance(meta.get("config_hash"), str):
            raise ValueError("no config_hash")
    except (ValueError, UnicodeDecodeError) as exc:
        return None, f"{path}: corrupt metadata ({exc})"
    return meta, None


def _file_metadata(path: Path) -> dict | None:
    """The dataset metadata stored in a part file's schema, or None (unreadable / not ours)."""
    try:
        md = pq.read_schema(path).metadata or {}
        meta = json.loads(md[SCHEMA_METADATA_KEY].decode("utf-8"))
        return meta if isinstance(meta, dict) and isinstance(meta.get("config_hash"), str) else None
    except Exception:
        return None


def _mu_of_dir(name: str) -> float | None:
    m = _MU_DIR_RE.match(name)
    if not m:
        return None
    try:
        return _round_key(m.group(1))
    except ValueError:
        return None


def _scan(root: Path, mu_filter: set | None = None):
    """Walk a dataset folder.  Returns (parts, temps, others): parts a list of
    (seq, path) sorted in write order; temps the temporary files (interrupted or in-progress
    writes); others unexpected files inside partition folders."""
    parts, temps, others = [], [], []
    try:
        entries = sorted(os.scandir(root), key=lambda e: e.name)
    except FileNotFoundError:
        return parts, temps, others
    for entry in entries:
        if not entry.is_dir(follow_symlinks=False):
            continue
        mu = _mu_of_dir(entry.name)
        if mu is None or (mu_filter is not None and mu not in mu_filter):
            continue
        for f in sorted(os.scandir(entry.path), key=lambda e: e.name):
            p = Path(f.path)
            m = _PART_RE.match(f.name)
            if m and f.is_file(follow_symlinks=False):
                parts.append((int(m.group(1)), p))
            elif _TMP_RE.match(f.name):
                temps.append(p)
            else:
                others.append(p)
    parts.sort(key=lambda sp: (sp[0], sp[1].name))
    return parts, temps, others


def _conform(table: pa.Table, schema: pa.Schema = SCHEMA) -> pa.Table:
    """Cast a part file's table to ``schema`` (missing columns as nulls, extra columns dropped)."""
    if table.schema.equals(schema, check_metadata=False):  # a file of this version: as it is
        return table.replace_schema_metadata(schema.metadata)
    cols = []
    for field in schema:
        if field.name in table.column_names:
            col = table[field.name]
            if col.type != field.type:
                try:
                    col = col.cast(field.type)
                except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError) as exc:
                    raise ValueError(f"column {field.name} has type {col.type}, expected "
                                     f"{field.type} ({exc})") from None
            cols.append(col)
        else:
            cols.append(pa.nulls(table.num_rows, field.type))
    return pa.Table.from_arrays(cols, schema=schema)


def _check_rows(table: pa.Table) -> str | None:
    """Why a part file's rows cannot be results (None: they can): a key column missing, null or
    not finite, or a status outside the vocabulary."""
    import pyarrow.compute as pc

    for name in KEY_COLUMNS:
        col = table[name]
        if col.null_count:
            return f"{col.null_count} row(s) with a null {name}"
        bad = table.num_rows - pc.sum(pc.is_finite(col)).as_py() if table.num_rows else 0
        if bad:
            return f"{bad} row(s) with a NaN or infinite {name}"
    if "status" in table.column_names:
        st = table["status"]
        if st.null_count:
            return f"{st.null_count} row(s) without a status"
        unknown = set(pc.unique(st).to_pylist()) - set(STATUSES) - set(_status.LEGACY_STATUSES)
        if unknown:
            return f"unknown status(es) {sorted(unknown)}"
    return None


def _dataset_hash(root: Path, parts) -> tuple[str | None, dict | None, str | None]:
    """(config_hash, metadata, problem) of a dataset folder: from the JSON file, or, when that is
    missing or corrupt, from the first readable part file."""
    meta, problem = _read_metadata_json(root)
    if meta is not None:
        return meta["config_hash"], meta, None
    for _, p in parts:
        fm = _file_metadata(p)
        if fm is not None:
            return fm["config_hash"], fm, problem
    return None, None, problem


def _read_parts(root: Path, columns=None, mu_filter=None, expected_hash=None, parts=None, known=None):
    """Read every complete part file of a dataset, file by file (only ``columns``, plus what the
    checks need, when given).  ``known``: path -> the table a store wrote there under the lock it
    holds (taken as it is instead of read back; the same checks).

    A file is skipped, never read as data, when it is not a Parquet file of this store, was
    written by another config, lacks a key or status column, has a key that is null, NaN or
    infinite, a status outside :data:`STATUSES`, or a column of another type.
    Returns (tables, skipped, ref_hash): ``tables`` in write order, ``skipped`` a list of
    (path, reason) for every file that was not read as data."""
    scanned, temps, others = _scan(root, mu_filter)
    parts = scanned if parts is None else parts
    skipped: list[tuple[str, str]] = []
    for p in temps:
        skipped.append((str(p), "incomplete temporary file (a write in progress or interrupted "
                                "by a crash); not data"))
    for p in others:
        skipped.append((str(p), "not a part file of this store; ignored"))
    ref_hash = expected_hash
    if ref_hash is None:
        ref_hash, _, _ = _dataset_hash(root, parts)
    wanted = list(COLUMN_NAMES) if columns is None else list(columns)
    needed = list(dict.fromkeys([*wanted, *KEY_COLUMNS, "status", "reason", "miss_distance_m"]))
    schema = pa.schema([SCHEMA.field(n) for n in needed])
    tables = []
    for _, p in parts:
        try:
            written = known.get(str(p)) if known else None
            if written is not None:
                file_schema, read = written.schema, written.select
            else:
                pf = pq.ParquetFile(p)
                file_schema, read = pf.schema_arrow, lambda cols, pf=pf: pf.read(columns=cols)
            md = file_schema.metadata or {}
            if SCHEMA_METADATA_KEY not in md:
                raise ValueError("no clio-reach metadata in its schema")
            fmeta = json.loads(md[SCHEMA_METADATA_KEY].decode("utf-8"))
            fhash = fmeta.get("config_hash") if isinstance(fmeta, dict) else None
            if ref_hash is not None and fhash != ref_hash:
                skipped.append((str(p), f"written by another config (hash {fhash}, dataset "
                                        f"{ref_hash}); not mixed in"))
                continue
            have = set(file_schema.names)
            lacking = [c for c in (*KEY_COLUMNS, "status") if c not in have]
            if lacking:
                skipped.append((str(p), f"another schema: no column(s) {', '.join(lacking)}; "
                                        "skipped, not counted"))
                continue
            table = _conform(read([c for c in needed if c in have]), schema)
        except Exception as exc:  # corrupt, truncated, unreadable: never poison the dataset
            skipped.append((str(p), f"corrupt or truncated Parquet file ({type(exc).__name__}: "
                                    f"{exc}); skipped"))
            continue
        why = _check_rows(table)
        if why:
            skipped.append((str(p), f"bad rows: {why}; skipped, not counted"))
            continue
        table = _legacy_statuses(table, fmeta)
        tables.append(table.select(wanted))
    return tables, skipped, ref_hash


def _verify_tol(meta: dict) -> float:
    """``checks.verify_tol_m`` [m] of the config a dataset's metadata holds (default 0.01)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    try:
        tol = tomllib.loads(meta.get("config_toml") or "").get("checks", {}).get("verify_tol_m", 0.01)
        return float(tol)
    except Exception:  # noqa: BLE001 - an unreadable config text: the default tolerance
        return 0.01


def _legacy_statuses(table: pa.Table, meta: dict) -> pa.Table:
    """Rows written with the old vocabulary (``failed``, ``unverified``) in the current one
    (:func:`clio_reach.status.from_legacy`)."""
    st = table["status"].to_pylist()
    if not any(v in _status.LEGACY_STATUSES for v in st):
        return table
    tol = _verify_tol(meta if isinstance(meta, dict) else {})
    reasons, miss = table["reason"].to_pylist(), table["miss_distance_m"].to_pylist()
    new = [_status.from_legacy(v, r, m, tol) for v, r, m in zip(st, reasons, miss)]
    return table.set_column(table.schema.get_field_index("status"), "status", pa.array(new, _S))


def _final_keys(tables) -> set:
    """Keys whose last written row is final (not a status retried on resume: timeout, error)."""
    done: set = set()
    retried = set(_status.RETRIED_ON_RESUME)
    for t in tables:
        for key, st in zip(_keys_of(t), t["status"].to_pylist()):
            if st in retried:
                done.discard(key)
            else:
                done.add(key)
    return done


def _keys_of(table: pa.Table) -> list[tuple]:
    cols = [table[c].to_pylist() for c in KEY_COLUMNS]
    return [target_key(*vals) for vals in zip(*cols)]


def _mu_set(mu) -> set | None:
    if mu is None:
        return None
    if isinstance(mu, (numbers.Real, np.floating, np.integer, str)):
        mu = [mu]
    return {_round_key(m) for m in mu}


def _check_dataset_path(path: Path, field: str) -> None:
    if not path.exists():
        raise InputError(field, str(path), "a results folder written by clio-reach sweep",
                         "it does not exist")
    if not path.is_dir():
        raise InputError(field, str(path), "a results folder written by clio-reach sweep",
                         "it is not a folder")


_PANDAS_TYPES = {_I: pd.Int64Dtype(), _B: pd.BooleanDtype()}


def _to_pandas(table: pa.Table) -> pd.DataFrame:
    return table.to_pandas(types_mapper=_PANDAS_TYPES.get)


# --------------------------------------------------------------------------- the warm-start store

def _scan_warm(root: Path, mu_key: float) -> list:
    """(seq, path) of the warm-start files of one mu, in write order."""
    folder = Path(root) / WARM_DIR / mu_dir_name(mu_key)
    out = []
    try:
        entries = list(os.scandir(folder))
    except (FileNotFoundError, NotADirectoryError):
        return out
    for e in entries:
        m = _WARM_RE.match(e.name)
        if m and e.is_file(follow_symlinks=False):
            out.append((int(m.group(1)), Path(e.path)))
    return sorted(out, key=lambda sp: (sp[0], sp[1].name))


def _read_warm_file(path: Path, config_hash: str | None) -> pa.Table | None:
    try:
        with pa.memory_map(str(path)) as src:
            table = pa.ipc.open_file(src).read_all()
        md = table.schema.metadata or {}
        meta = json.loads(md[SCHEMA_METADATA_KEY].decode("utf-8"))
        if config_hash is not None and meta.get("config_hash") != config_hash:
            return None
        table = _conform(table, WARM_SCHEMA)
        if any(table[c].null_count for c in ("x_m", "y_m", "z_m")):
            return None
        return table
    except Exception as exc:  # noqa: BLE001 - a bad warm-start file only costs a cold start
        logger.warning("%s: unreadable warm-start file (%s: %s); ignored", path, type(exc).__name__, exc)
        return None


def _last_written_xyz(table: pa.Table) -> pa.Table:
    keep = _last_row_indices([table[c].to_numpy() for c in ("x_m", "y_m", "z_m")])
    return table.take(pa.array(keep, _I))


def load_warm_starts(path, mu, config_hash: str | None = None) -> dict:
    """{(x, y, z) rounded to 1e-6: (w, lam_x, lam_g)} of the reachable plans stored at ``mu``
    (the NLP solutions the sweep warm-starts from; not results).  Only the sweep reads this."""
    root = Path(path)
    tables = [t for t in (_read_warm_file(p, config_hash) for _, p in _scan_warm(root, _round_key(mu)))
              if t is not None]
    if not tables:
        return {}
    out = {}
    t = pa.concat_tables(tables)
    xs, ys, zs = (t[c].to_pylist() for c in ("x_m", "y_m", "z_m"))
    ws, lxs, lgs = (_float_lists(t[c]) for c in WARM_NAMES)
    for x, y, z, w, lx, lg in zip(xs, ys, zs, ws, lxs, lgs):
        if w is not None and len(w):
            out[point_key(x, y, z)] = (w, lx, lg)
    return out


def _float_lists(column: pa.ChunkedArray) -> list:
    """The list column's entries as float arrays (None for a null entry), cut from its values
    at once (a plan holds hundreds of floats: converting them one by one to Python floats was
    most of a graph's seed loading)."""
    column = column.combine_chunks() if column.num_chunks != 1 else column.chunk(0)
    valid = column.is_valid().to_numpy(zero_copy_only=False)
    lengths = column.value_lengths().fill_null(0).to_numpy(zero_copy_only=False).astype(np.int64)
    values = column.flatten().to_numpy(zero_copy_only=False).astype(float, copy=False)
    parts = np.split(values, np.cumsum(lengths)[:-1]) if len(column) else []
    return [part.copy() if ok else None for part, ok in zip(parts, valid)]


# --------------------------------------------------------------------------- public readers

def load_results(path, columns=None, mu=None, status=None, *, written=None) -> pd.DataFrame:
    """Load a dataset as one DataFrame, sorted by (mu, x_m, y_m, z_m).

    ``columns``: the columns to read (default all of :data:`COLUMNS`; the key columns are always
    included); reading only what you need is much faster (the plans' ``fr_N`` lists are the
    bulk of a file).  ``mu``: a value or an iterable of values to load only those (matched at
    1e-6).  ``status``: a status or an iterable of statuses (:data:`STATUSES`) to keep.
    Files are read one by one with pyarrow: a corrupt or truncated file, a temporary file of an
    interrupted write, a stray file, a file written by another config, or one whose rows cannot
    be results (a null / NaN key, another schema, an unknown status) is skipped and reported
    (a :class:`StoreWarning` and a log record naming the file) and listed in
    ``df.attrs["skipped_files"]`` as (path, reason) pairs.  A key stored more than once (a row
    replaced later, e.g. by hole filling) keeps its last written row; the number of older rows
    dropped is logged and kept in ``df.attrs["duplicates_dropped"]``.

    Dtypes: floats float64 (NaN for missing), ``iterations`` / ``attempts`` nullable Int64,
    ``mirrored`` nullable boolean, list columns numpy float arrays (None when missing).
    Raises InputError when ``path`` is not a dataset folder or a column / status is unknown.
    ``written``: path -> the table a store holding the folder's lock wrote there (not read back,
    :meth:`~clio_reach.sweeps.store.SweepStore.results`).  A jump graph's folder
    (:mod:`clio_reach.sweeps.graph`) reads as the rows of all its lift-off nodes' datasets."""
    root = Path(path)
    _check_dataset_path(root, "PATH")
    if is_graph(root):  # a jump graph (clio_reach.sweeps.graph): its lift-off nodes' datasets
        return load_graph(root, columns=columns, mu=mu, status=status)
    if columns is not None:
        columns = [columns] if isinstance(columns, str) else list(columns)
        unknown = [c for c in columns if c not in COLUMN_NAMES]
        if unknown:
            raise InputError("columns", unknown[0], ", ".join(COLUMN_NAMES))
        columns = list(dict.fromkeys([*KEY_COLUMNS, *columns]))
    statuses = None
    if status is not None:
        statuses = {status} if isinstance(status, str) else set(status)
        unknown = sorted(statuses - set(STATUSES))
        if unknown:
            raise InputError("status", unknown[0], ", ".join(STATUSES))
    parts, _, _ = _scan(root)
    meta, _ = _read_metadata_json(root)
    if meta is None and not parts:
        raise InputError("PATH", str(root), "a results folder written by clio-reach sweep",
                         f"no {METADATA_FILE} and no part files in it")
    mus = _mu_set(mu)
    read_cols = columns if columns is None or statuses is None else [*columns, "status"]
    read_cols = None if read_cols is None else list(dict.fromkeys(read_cols))
    tables, skipped, _ = _read_parts(root, columns=read_cols, mu_filter=mus,
                                     parts=[sp for sp in parts if mus is None
                                            or _mu_of_dir(sp[1].parent.name) in mus], known=written)
    for p, reason in skipped:
        _warn(f"{p}: {reason}")
    schema = SCHEMA if read_cols is None else pa.schema([SCHEMA.field(n) for n in read_cols])
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    if mus is not None and table.num_rows:
        keep = [i for i, m in enumerate(table["mu"].to_pylist()) if _round_key(m) in mus]
        table = table.take(pa.array(keep, pa.int64()))
    table, dropped = _last_written(table)
    if dropped:
        logger.info("%s: %d older row(s) of keys written again were dropped (kept the last "
                    "written)", root, dropped)
    if statuses is not None:
        import pyarrow.compute as pc

        table = table.filter(pc.is_in(table["status"], pa.array(sorted(statuses), _S)))
        if columns is not None and "status" not in columns:
            table = table.drop_columns(["status"])
    table = table.sort_by([(c, "ascending") for c in KEY_COLUMNS])
    df = _to_pandas(table)
    df.attrs["skipped_files"] = skipped
    df.attrs["duplicates_dropped"] = dropped
    return df


def _last_row_indices(cols) -> np.ndarray:
    """Ascending indices of the last row of every distinct key (the key columns ``cols``, each
    rounded to 1e-6, -0.0 as 0.0)."""
    n = len(cols[0])
    k = np.column_stack([np.round(np.asarray(c, float), KEY_DECIMALS) + 0.0 for c in cols])
    _, first_of_reversed = np.unique(k[::-1], axis=0, return_index=True)
    return np.sort(n - 1 - first_of_reversed)


def _last_written(table: pa.Table) -> tuple[pa.Table, int]:
    """The table with only the last written row of every key, and the number dropped."""
    if table.num_rows == 0:
        return table, 0
    keep = _last_row_indices([table[c].to_numpy() for c in KEY_COLUMNS])
    if len(keep) == table.num_rows:
        return table, 0
    return table.take(pa.array(keep, _I)), table.num_rows - len(keep)


def warn_if_other_solver(path) -> str | None:
    """Warn (a :class:`StoreWarning` and a log record) when the dataset at ``path`` was made or
    resumed by solver code other than this checkout's (:mod:`clio_reach.sweeps.provenance`); returns
    the message, or None."""
    from .provenance import other_solver_warning

    meta, _ = _read_metadata_json(Path(path))
    msg = other_solver_warning(meta, path) if meta else None
    if msg:
        _warn(msg)
    return msg


def dataset_metadata(path) -> dict:
    """The dataset's metadata: ``format``, ``format_version``, ``config_hash``, ``config_name``,
    ``config_toml`` (the config text), ``created`` (ISO 8601, UTC), ``clio_reach_version``,
    ``provenance`` (:func:`clio_reach.sweeps.provenance.provenance` of the sweep that created it) and
    ``resumed_by`` (the provenance of later runs by other solver code, if any).
    Read from ``_clio_reach.json``; when that is missing or corrupt (reported), from the schema
    metadata of the first readable part file.  Raises InputError when there is neither."""
    root = Path(path)
    _check_dataset_path(root, "PATH")
    parts, _, _ = _scan(root)
    h, meta, problem = _dataset_hash(root, parts)
    if meta is not None and problem is None and not (root / METADATA_FILE).exists():
        problem = f"{root / METADATA_FILE}: missing"
    if problem:
        _warn(problem + ("; using the metadata stored in the part files" if meta else ""))
    if meta is None:
        raise InputError("PATH", str(root), "a results folder written by clio-reach sweep",
                         "no readable dataset metadata in it")
    return dict(meta)


# --- a jump graph's folder (clio_reach.sweeps.graph writes it): read as its nodes' datasets -----

GRAPH_FILE = "_clio_reach_graph.json"
GRAPH_FORMAT = "clio-reach-graph"


def read_graph_meta(out) -> dict:
    """The graph's metadata (:func:`clio_reach.sweeps.graph.write_graph_meta`); InputError when
    ``out`` holds no graph."""
    p = Path(out) / GRAPH_FILE
    try:
        meta = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise InputError("DIR", str(out), "a graph folder written by clio-reach graph",
                         f"no readable {GRAPH_FILE} in it") from None
    if not isinstance(meta, dict) or meta.get("format") != GRAPH_FORMAT:
        raise InputError("DIR", str(out), "a graph folder written by clio-reach graph", f"{GRAPH_FILE} is not a graph's")
    return meta


def is_graph(path) -> bool:
    return (Path(path) / GRAPH_FILE).is_file()


def load_graph(out, columns=None, mu=None, status=None):
    """Every edge tried of the graph in ``out``: one DataFrame of the node datasets' rows
    (:func:`clio_reach.sweeps.dataset.load_results`' columns and dtypes, ``p0_x_m``, ``p0_y_m``,
    ``p0_z_m`` the lift-off point), sorted by lift-off point then target."""
    meta = read_graph_meta(out)
    cols = None if columns is None else list(dict.fromkeys([*([columns] if isinstance(columns, str) else columns),
                                                            "p0_x_m", "p0_y_m", "p0_z_m"]))
    frames = []
    for n in meta["nodes"]:
        d = Path(out) / n["dir"]
        if d.is_dir():
            frames.append(load_results(d, columns=cols, mu=mu, status=status))
    if not frames:
        return load_results_empty(cols)
    df = pd.concat(frames, ignore_index=True)
    return df.sort_values(["mu", "p0_y_m", "p0_z_m", "y_m", "z_m"], kind="stable").reset_index(drop=True)


def load_results_empty(columns):
    """An empty DataFrame of ``columns`` (default: every column of the store)."""
    return pd.DataFrame({c: [] for c in (columns or COLUMN_NAMES)})
