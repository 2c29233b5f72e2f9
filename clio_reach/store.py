"""The sweep's Parquet store: one dataset per sweep, written incrementally, safe under crashes.

Layout of a dataset folder (default ``results/<config name>/``)::

    _clio_reach.json                 dataset metadata: config TOML text, hash, name, created time
    _clio_reach.lock                 present while a sweep writes (pid, host, start time)
    _clio_reach_fill.json            the mu whose hole filling finished (config hash, mu list)
    mu=0.7/part-00000000-<pid>-<token>.parquet
    mu=0.7/part-00000001-<pid>-<token>.parquet
    mu=0.8/...

* Hive-style partitions by the friction coefficient; the directory name is ``repr`` of mu
  rounded to 1e-6 (``mu=0.7``, ``mu=1.0``).  The ``mu`` column is kept inside every file too and
  is the authoritative value.  Generic readers must be told that the partition key is a float
  (``pyarrow.dataset.dataset(root, partitioning=hive_partitioning())`` or
  ``pandas.read_parquet(root, partitioning=hive_partitioning())``), otherwise pyarrow infers a
  string partition key that clashes with the ``mu`` column.  :func:`load_results` is the
  supported reader: it reads file by file, so one bad file cannot poison the dataset.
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

Writers must hold the folder's lock (:meth:`SweepStore.lock`); the lock is an ``flock`` on
``_clio_reach.lock``, which the kernel releases when the holder dies, so a lock left behind by a
killed sweep is recognised as stale and taken over (and reported).  POSIX only.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import fcntl
import json
import logging
import math
import numbers
import os
import re
import secrets
import socket
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from . import __version__
from . import status as _status
from .errors import InputError

logger = logging.getLogger(__name__)

_F = pa.float64()
_I = pa.int64()
_S = pa.string()
_B = pa.bool_()
_L = pa.list_(pa.float64())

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
    # the NLP solution behind a reachable row (primal, bound and constraint multipliers), kept so
    # that hole filling and the next mu can warm-start from it after a crash or a resume
    ("sol_w", _L), ("sol_lam_x", _L), ("sol_lam_g", _L),
]
COLUMN_NAMES: list[str] = [name for name, _ in COLUMNS]
SCHEMA = pa.schema([pa.field(name, typ) for name, typ in COLUMNS])
KEY_COLUMNS = ("mu", "x_m", "y_m", "z_m")
STATUSES = _status.STATUSES
KEY_DECIMALS = 6

METADATA_FILE = "_clio_reach.json"
LOCK_FILE = "_clio_reach.lock"
FILL_FILE = "_clio_reach_fill.json"
SCHEMA_METADATA_KEY = b"clio_reach"
FORMAT_NAME = "clio-reach-sweep"
FORMAT_VERSION = 1

_PART_RE = re.compile(r"^part-(\d{8,})-(\d+)-([0-9a-f]+)\.parquet$")
_TMP_RE = re.compile(r"^\.part-.*\.tmp$")
_ROOT_TMP_RE = re.compile(r"^\.(" + re.escape(METADATA_FILE) + "|" + re.escape(FILL_FILE) + r")\..*\.tmp$")
_MU_DIR_RE = re.compile(r"^mu=(.+)$")


class StoreWarning(UserWarning):
    """Something in a dataset was skipped or taken over; the message names the file."""


# --------------------------------------------------------------------------- keys and names

def _round_key(v) -> float:
    r = round(float(v), KEY_DECIMALS) + 0.0  # + 0.0 turns -0.0 into 0.0
    if not math.isfinite(r):
        raise ValueError(f"key value must be finite, got {v!r}")
    return r


def target_key(mu, x, y, z) -> tuple[float, float, float, float]:
    """The key identifying a (mu, target): each value rounded to 1e-6 (so 0.1 + 0.2 and 0.3 are
    the same target, and -0.0 is 0.0).  Raises ValueError on NaN or infinite values."""
    return (_round_key(mu), _round_key(x), _round_key(y), _round_key(z))


def mu_dir_name(mu) -> str:
    """The partition folder of a friction coefficient: ``mu=<repr of mu rounded to 1e-6>``."""
    return f"mu={_round_key(mu)!r}"


def hive_partitioning():
    """The partitioning to hand to generic pyarrow / pandas readers (``mu`` as float64)."""
    import pyarrow.dataset as ds
    return ds.partitioning(pa.schema([("mu", pa.float64())]), flavor="hive")


# --------------------------------------------------------------------------- small fs helpers

def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path: Path, write, tmp: Path) -> None:
    """``write(f)`` into the new file ``tmp``, fsync it, rename it to ``path`` and fsync the
    folder: ``path`` appears complete or not at all; ``tmp`` is removed on any failure."""
    try:
        with open(tmp, "xb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    _atomic_write(path, lambda f: f.write(data),
                  path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(3)}.tmp"))


def _now_iso() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _nearest_existing(path: Path) -> Path:
    p = path
    while not os.path.lexists(p):
        if p.parent == p:
            break
        p = p.parent
    return p


def _warn(msg: str) -> None:
    logger.warning(msg)
    warnings.warn(msg, StoreWarning, stacklevel=3)


def _casadi_version() -> str | None:
    global _CASADI_VERSION
    if _CASADI_VERSION is _UNSET:
        try:
            from importlib.metadata import PackageNotFoundError, version
            try:
                _CASADI_VERSION = version("casadi")
            except PackageNotFoundError:
                _CASADI_VERSION = None
        except Exception:  # pragma: no cover - importlib.metadata always present on 3.10+
            _CASADI_VERSION = None
    return _CASADI_VERSION


_UNSET = object()
_CASADI_VERSION = _UNSET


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


def _conform(table: pa.Table) -> pa.Table:
    """Cast a part file's table to SCHEMA (missing columns as nulls, extra columns dropped)."""
    cols = []
    for field in SCHEMA:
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
    return pa.Table.from_arrays(cols, schema=SCHEMA)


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


def _read_parts(root: Path, columns=None, mu_filter=None, expected_hash=None):
    """Read every complete part file of a dataset, file by file.

    Returns (tables, skipped, ref_hash): ``tables`` in write order, ``skipped`` a list of
    (path, reason) for every file that was not read as data."""
    parts, temps, others = _scan(root, mu_filter)
    skipped: list[tuple[str, str]] = []
    for p in temps:
        skipped.append((str(p), "incomplete temporary file (a write in progress or interrupted "
                                "by a crash); not data"))
    for p in others:
        skipped.append((str(p), "not a part file of this store; ignored"))
    ref_hash = expected_hash
    if ref_hash is None:
        ref_hash, _, _ = _dataset_hash(root, parts)
    tables = []
    for _, p in parts:
        try:
            pf = pq.ParquetFile(p)
            md = pf.schema_arrow.metadata or {}
            if SCHEMA_METADATA_KEY not in md:
                raise ValueError("no clio-reach metadata in its schema")
            fmeta = json.loads(md[SCHEMA_METADATA_KEY].decode("utf-8"))
            fhash = fmeta.get("config_hash") if isinstance(fmeta, dict) else None
            if ref_hash is not None and fhash != ref_hash:
                skipped.append((str(p), f"written by another config (hash {fhash}, dataset "
                                        f"{ref_hash}); not mixed in"))
                continue
            table = _legacy_statuses(_conform(pf.read()), fmeta)
        except Exception as exc:  # corrupt, truncated, unreadable: never poison the dataset
            skipped.append((str(p), f"corrupt or truncated Parquet file ({type(exc).__name__}: "
                                    f"{exc}); skipped"))
            continue
        if columns is not None:
            table = table.select(list(columns))
        tables.append(table)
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


# --------------------------------------------------------------------------- public readers

def load_results(path, mu=None) -> pd.DataFrame:
    """Load a dataset as one DataFrame with :data:`COLUMNS`, sorted by (mu, x_m, y_m, z_m).

    ``mu``: a value or an iterable of values to load only those partitions (matched at 1e-6).
    Files are read one by one with pyarrow: a corrupt or truncated file, a temporary file of an
    interrupted write, a stray file, or a file written by another config is skipped and reported
    (a :class:`StoreWarning` and a log record naming the file) and listed in
    ``df.attrs["skipped_files"]`` as (path, reason) pairs.  A key stored more than once (a row
    replaced later, e.g. by hole filling) keeps its last written row; the number of older rows
    dropped is logged and kept in ``df.attrs["duplicates_dropped"]``.

    Dtypes: floats float64 (NaN for missing), ``iterations`` / ``attempts`` nullable Int64,
    ``mirrored`` nullable boolean, list columns numpy float arrays (None when missing).
    Raises InputError when ``path`` is not a dataset folder."""
    root = Path(path)
    _check_dataset_path(root, "PATH")
    parts, _, _ = _scan(root)
    meta, _ = _read_metadata_json(root)
    if meta is None and not parts:
        raise InputError("PATH", str(root), "a results folder written by clio-reach sweep",
                         f"no {METADATA_FILE} and no part files in it")
    tables, skipped, _ = _read_parts(root, mu_filter=_mu_set(mu))
    for p, reason in skipped:
        _warn(f"{p}: {reason}")
    table = pa.concat_tables(tables) if tables else SCHEMA.empty_table()
    mus = _mu_set(mu)
    if mus is not None and table.num_rows:
        keep = [i for i, m in enumerate(table["mu"].to_pylist()) if _round_key(m) in mus]
        table = table.take(pa.array(keep, pa.int64()))
    # keep the last written row of every key
    keys = _keys_of(table)
    seen: set = set()
    keep = []
    for i in range(len(keys) - 1, -1, -1):
        if keys[i] not in seen:
            seen.add(keys[i])
            keep.append(i)
    dropped = len(keys) - len(keep)
    if dropped:
        keep.reverse()
        table = table.take(pa.array(keep, pa.int64()))
        logger.info("%s: %d older row(s) of keys written again were dropped (kept the last "
                    "written)", root, dropped)
    table = table.sort_by([(c, "ascending") for c in KEY_COLUMNS])
    df = _to_pandas(table)
    df.attrs["skipped_files"] = skipped
    df.attrs["duplicates_dropped"] = dropped
    return df


def dataset_metadata(path) -> dict:
    """The dataset's metadata: ``format``, ``format_version``, ``config_hash``, ``config_name``,
    ``config_toml`` (the config text), ``created`` (ISO 8601, UTC), ``clio_reach_version``.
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


def summary_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per mu (ascending): ``targets`` (rows, excluded ones included), one count column per
    status (:data:`clio_reach.status.STATUSES`), ``median_solve_time_s`` (over rows
    with a solve time) and ``total_solve_time_s``.  The total solve time over all mu is in
    ``table.attrs["total_solve_time_s"]``."""
    cols = ["mu", "targets", *STATUSES, "median_solve_time_s", "total_solve_time_s"]
    if len(df) == 0:
        out = pd.DataFrame({c: pd.Series(dtype="float64" if c in ("mu", "median_solve_time_s",
                                                                    "total_solve_time_s")
                                         else "int64") for c in cols})
        out.attrs["total_solve_time_s"] = 0.0
        return out
    rows = []
    times = pd.to_numeric(df["solve_time_s"], errors="coerce").astype("float64")
    status = df["status"].astype(object)
    for mu, idx in df.groupby("mu", sort=True).indices.items():
        st = status.iloc[idx]
        t = times.iloc[idx]
        row = {"mu": float(mu), "targets": int(len(idx))}
        for s in STATUSES:
            row[s] = int((st == s).sum())
        row["median_solve_time_s"] = float(t.median()) if t.notna().any() else math.nan
        row["total_solve_time_s"] = float(t.sum())
        rows.append(row)
    out = pd.DataFrame(rows, columns=cols)
    out.attrs["total_solve_time_s"] = float(times.sum())
    return out


# --------------------------------------------------------------------------- row conversion

_INT_COLS = {n for n, t in COLUMNS if t == _I}
_FLOAT_COLS = {n for n, t in COLUMNS if t == _F}
_STR_COLS = {n for n, t in COLUMNS if t == _S}
_LIST_COLS = {n for n, t in COLUMNS if t == _L}
_BOOL_COLS = {n for n, t in COLUMNS if t == _B}


def _is_nan(v) -> bool:
    return isinstance(v, (float, np.floating)) and math.isnan(v)


def _coerce(name: str, v):
    if v is None or v is pd.NA:
        return None
    if name in _FLOAT_COLS:
        if isinstance(v, (str, bytes)):
            raise ValueError(f"must be a number, got {v!r}")
        return float(v)
    if name in _INT_COLS:
        if _is_nan(v):
            return None
        if isinstance(v, (bool, np.bool_, numbers.Integral)):
            return int(v)
        if isinstance(v, (float, np.floating)) and float(v).is_integer():
            return int(v)
        raise ValueError(f"must be an integer, got {v!r}")
    if name in _STR_COLS:
        if _is_nan(v):
            return None
        if isinstance(v, str):
            return v
        raise ValueError(f"must be a string, got {v!r}")
    if name in _BOOL_COLS:
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        if isinstance(v, numbers.Integral) and v in (0, 1):
            return bool(v)
        raise ValueError(f"must be a bool, got {v!r}")
    if name in _LIST_COLS:
        if isinstance(v, (str, bytes)):
            raise ValueError(f"must be a list of numbers, got {v!r}")
        a = np.asarray(v, dtype=float)
        if a.ndim != 1:
            raise ValueError(f"must be a flat list of numbers, got shape {a.shape}")
        return a.tolist()
    raise KeyError(name)  # pragma: no cover - every column has a kind


# --------------------------------------------------------------------------- the writer

class SweepStore:
    """The dataset of one sweep in folder ``root``, for one config (``config_hash``).

    The constructor only checks (and raises :class:`InputError` for) the output folder, and
    writes nothing: ``root`` must not be a file; it, or its nearest existing parent, must be a
    writable folder; an existing ``root`` must be empty (hidden files aside) or a dataset made
    by the same ``config_hash`` -- unless ``fresh``, which deletes the old dataset's files (only
    files this store makes: metadata, part and temporary files, emptied ``mu=`` folders; other
    files are kept) when the lock is taken.  A folder holding files not made by clio-reach and
    no dataset is refused even with ``fresh``.

    Writing happens inside ``with store.lock():`` -- taking the lock creates the folder, applies
    ``fresh``, writes the metadata file (atomically; kept as is when the dataset exists), removes
    temporary files left by crashed writers and reads the keys already stored."""

    def __init__(self, root, config_hash: str, config_toml: str, config_name: str,
                 fresh: bool = False):
        if not isinstance(config_hash, str) or not config_hash:
            raise ValueError("config_hash must be a non-empty string")
        if not isinstance(config_toml, str) or not isinstance(config_name, str):
            raise ValueError("config_toml and config_name must be strings")
        self.root = Path(root)
        self.config_hash = config_hash
        self.config_toml = config_toml
        self.config_name = config_name
        self.fresh = bool(fresh)
        self._fresh_pending = self.fresh  # applied once, when the lock is first taken
        self.stale_lock: dict | None = None  # the lock taken over, if it was stale
        self._lock_fd: int | None = None
        self._done: set | None = None
        self._next_seq = 0
        self._meta: dict | None = None
        self._check_path()
        self._check_contents()

    # ---- checks -----------------------------------------------------------------------
    def _check_path(self) -> None:
        root = self.root
        if os.path.lexists(root) and not root.is_dir():
            raise InputError("--out", str(root), "a folder, not a file",
                             f"{root} exists and is not a folder")
        anc = _nearest_existing(root)
        if not anc.is_dir():
            raise InputError("--out", str(root), "a folder path whose parents are folders",
                             f"{anc} is a file")
        if not os.access(anc, os.W_OK | os.X_OK):
            raise InputError("--out", str(root), "a folder you can write to",
                             f"no write permission on {anc}")

    def _check_contents(self) -> None:
        """Refuse a folder of another config (unless fresh) or with foreign files and no dataset."""
        root = self.root
        if not root.is_dir():
            return
        parts, _, _ = _scan(root)
        h, meta, problem = _dataset_hash(root, parts)
        if h is None:
            foreign = sorted(e.name for e in os.scandir(root)
                             if not e.name.startswith((".", "_")) and _mu_of_dir(e.name) is None)
            if foreign:
                shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
                raise InputError("--out", str(root), "an empty folder or one made by the same "
                                 "config", f"it holds files not made by clio-reach ({shown}); "
                                 "choose another folder")
            if parts and not self.fresh:
                raise InputError("--out", str(root), "an empty folder or one made by the same "
                                 "config; use --fresh to start over",
                                 "it holds part files whose config cannot be read "
                                 f"({problem or 'no metadata'})")
            return
        if h != self.config_hash and not self.fresh:
            name = meta.get("config_name", "?") if meta else "?"
            raise InputError("--out", str(root), "an empty folder or one made by the same "
                             "config; use --fresh to start over",
                             f"it holds results of config {name!r} (hash {h}); this config's "
                             f"hash is {self.config_hash}")

    # ---- metadata ---------------------------------------------------------------------
    def metadata(self) -> dict:
        """The metadata this store writes (and puts in every part file's schema)."""
        if self._meta is None:
            self._meta = {
                "format": FORMAT_NAME, "format_version": FORMAT_VERSION,
                "config_hash": self.config_hash, "config_name": self.config_name,
                "config_toml": self.config_toml, "created": _now_iso(),
                "clio_reach_version": __version__,
            }
        return self._meta

    # ---- lock -------------------------------------------------------------------------
    @contextlib.contextmanager
    def lock(self):
        """Hold the folder's exclusive lock for the duration of the block (yields the store).

        A second sweep on the same folder (another process, or another store in this process)
        gets an InputError naming the holder's pid, host and start time.  A lock file left by a
        process that died (its flock is gone) is stale: it is reported (StoreWarning + log,
        and ``self.stale_lock`` holds the old lock's contents) and taken over."""
        if self._lock_fd is not None:
            raise RuntimeError("this SweepStore already holds its lock")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError("--out", str(self.root), "a folder that can be created",
                             str(exc)) from None
        fd = self._acquire()
        self._lock_fd = fd
        try:
            self._prepare()
            yield self
        finally:
            self._lock_fd = None
            self._done = None
            with contextlib.suppress(OSError):
                os.unlink(self.root / LOCK_FILE)
            os.close(fd)  # releases the flock

    def _acquire(self) -> int:
        path = self.root / LOCK_FILE
        for _ in range(20):
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                raise InputError("--out", str(self.root), "a folder you can write to",
                                 f"cannot create {path}: {exc}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                info = _parse_lock(_read_fd(fd))
                os.close(fd)
                who = (f"pid {info.get('pid', '?')} on host {info.get('host', '?')}, "
                       f"running since {info.get('started', '?')}") if info else \
                      "a process that is just starting"
                raise InputError("--out", str(self.root), "a folder no other sweep is using",
                                 f"another sweep holds its lock {path}: {who}; wait for it to "
                                 "finish, stop it, or choose another --out") from None
            except OSError:
                os.close(fd)
                raise
            # the file may have been unlinked (and re-created) by a releasing holder meanwhile
            try:
                st = os.stat(path)
            except FileNotFoundError:
                os.close(fd)
                continue
            fst = os.fstat(fd)
            if (st.st_ino, st.st_dev) != (fst.st_ino, fst.st_dev):
                os.close(fd)
                continue
            old = _read_fd(fd)
            if old.strip():
                self._report_stale(path, _parse_lock(old))
            me = {"pid": os.getpid(), "host": socket.gethostname(), "started": _now_iso(),
                  "config_hash": self.config_hash, "config_name": self.config_name}
            data = (json.dumps(me) + "\n").encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, data, 0)
            os.fsync(fd)
            return fd
        raise RuntimeError(f"could not take the lock {path}: it keeps changing")  # pragma: no cover

    def _report_stale(self, path: Path, info: dict) -> None:
        self.stale_lock = info or {}
        pid, host = info.get("pid"), info.get("host")
        if not info:
            why = "its contents are unreadable and no process holds it"
        elif host == socket.gethostname() and isinstance(pid, int) and _pid_alive(pid):
            why = (f"pid {pid} is running but does not hold the lock (pid reused, or the lock "
                   "file was left behind)")
        elif host == socket.gethostname():
            why = f"pid {pid} is not running"
        else:
            why = f"no process holds it (it was taken by pid {pid} on host {host})"
        _warn(f"{path}: taking over a stale lock (started {info.get('started', '?')}): {why}")

    # ---- preparing the folder (under the lock) ----------------------------------------
    def _prepare(self) -> None:
        root = self.root
        self._check_contents()  # the folder may have changed since the constructor
        if self._fresh_pending:
            self._delete_dataset()
            self._fresh_pending = False
        meta, problem = _read_metadata_json(root)
        if meta is not None and meta.get("config_hash") == self.config_hash:
            self._meta = meta  # keep the dataset's created time and original config text
        else:
            h, recovered, _ = _dataset_hash(root, _scan(root)[0])
            if recovered is not None and h == self.config_hash:
                self._meta = recovered  # JSON lost: restore it from the part files
            if problem:
                _warn(problem + "; rewritten")
            _atomic_write_bytes(root / METADATA_FILE,
                                json.dumps(self.metadata(), indent=1).encode("utf-8"))
        parts, temps, _ = _scan(root)
        temps += [Path(e.path) for e in os.scandir(root)
                  if e.is_file(follow_symlinks=False) and _ROOT_TMP_RE.match(e.name)]
        for p in temps:
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
                logger.warning("%s: removed an incomplete temporary file left by an "
                               "interrupted write", p)
        if temps:
            for d in {p.parent for p in temps}:
                _fsync_dir(d)
        self._next_seq = (max(s for s, _ in parts) + 1) if parts else 0
        tables, skipped, _ = _read_parts(root, columns=(*KEY_COLUMNS, "status"),
                                         expected_hash=self.config_hash)
        for p, reason in skipped:
            if _PART_RE.match(Path(p).name):  # stray files are reported by load_results
                _warn(f"{p}: {reason} (its targets count as not done)")
        self._done = _final_keys(tables)

    def _delete_dataset(self) -> None:
        root = self.root
        removed = 0
        for name in (METADATA_FILE, FILL_FILE):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(root / name)
                removed += 1
        for entry in list(os.scandir(root)):
            if entry.is_file(follow_symlinks=False) and _ROOT_TMP_RE.match(entry.name):
                os.unlink(entry.path)
            if entry.is_dir(follow_symlinks=False) and _mu_of_dir(entry.name) is not None:
                for f in list(os.scandir(entry.path)):
                    if f.is_file(follow_symlinks=False) and (_PART_RE.match(f.name)
                                                              or _TMP_RE.match(f.name)):
                        os.unlink(f.path)
                        removed += 1
                with contextlib.suppress(OSError):
                    os.rmdir(entry.path)  # only when empty: other files are kept
        _fsync_dir(root)
        logger.info("%s: --fresh removed %d file(s) of the old dataset", root, removed)

    # ---- hole filling -------------------------------------------------------------------
    def _filled(self) -> list:
        try:
            d = json.loads((self.root / FILL_FILE).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return []
        if not isinstance(d, dict) or d.get("config_hash") != self.config_hash:
            return []
        return [_round_key(m) for m in d.get("mu", []) if isinstance(m, (int, float))]

    def fill_done(self, mu) -> bool:
        """Whether the hole filling of ``mu`` ran to its end (recorded by :meth:`mark_fill_done`):
        a resumed sweep that planned nothing new at that mu need not fill again."""
        return _round_key(mu) in self._filled()

    def mark_fill_done(self, mu) -> None:
        """Record (atomically) that the hole filling of ``mu`` finished; hold the lock."""
        mus = sorted(set(self._filled()) | {_round_key(mu)})
        _atomic_write_bytes(self.root / FILL_FILE,
                            json.dumps({"config_hash": self.config_hash, "mu": mus}).encode("utf-8"))

    # ---- keys and appending -----------------------------------------------------------
    def done_keys(self) -> set:
        """Keys (:func:`target_key`) of the rows already stored for this config.  Under the lock:
        what was on disk when the lock was taken plus what this store appended since.  Outside
        it: read from disk now (empty when ``fresh``, since those rows will be deleted).
        Rows of corrupt files are not counted (their targets will be solved again), nor keys
        whose last written row is a ``timeout`` or an ``error`` (never final: a resumed sweep
        retries them)."""
        if self._done is not None:
            return set(self._done)
        if self._fresh_pending or not self.root.is_dir():
            return set()
        tables, _, _ = _read_parts(self.root, columns=(*KEY_COLUMNS, "status"),
                                   expected_hash=self.config_hash)
        return _final_keys(tables)

    def append(self, rows: list[dict], on_existing: str = "error",
               extra: str = "error") -> list[Path]:
        """Store rows: one new part file per mu present, each appearing atomically.  Returns the
        paths written, in mu order (empty list when ``rows`` is empty or every row was skipped).

        Each row is a dict with at least ``mu``, ``x_m``, ``y_m``, ``z_m`` (finite) and
        ``status`` (one of :data:`STATUSES`); other missing columns are stored as nulls, except
        ``config_hash`` (this store's; a different one is an error), ``clio_reach_version`` and
        ``casadi_version`` (the installed versions).  Values are checked and converted to the
        column types (ValueError naming the column otherwise).

        ``on_existing``: what to do with a row whose key is already stored (on disk when the lock
        was taken, or appended since): ``"error"`` (default: ValueError, nothing written --
        resume is expected to skip :meth:`done_keys`), ``"skip"`` (drop the row), or
        ``"replace"`` (write it; readers keep the last written row, e.g. for hole filling).
        Two rows with the same key in one call are always an error.  ``extra``: ``"error"``
        (default) or ``"ignore"`` for keys that are not columns.  Needs the lock."""
        if self._lock_fd is None or self._done is None:
            raise RuntimeError("SweepStore.append needs the lock: use `with store.lock(): ...`")
        if on_existing not in ("error", "skip", "replace"):
            raise ValueError("on_existing must be 'error', 'skip' or 'replace', "
                             f"got {on_existing!r}")
        if extra not in ("error", "ignore"):
            raise ValueError(f"extra must be 'error' or 'ignore', got {extra!r}")
        groups: dict[float, list[dict]] = {}
        keys_by_mu: dict[float, list[tuple]] = {}
        batch_keys: set = set()
        existing = []
        for i, row in enumerate(rows):
            clean = self._clean_row(i, row, extra)
            key = target_key(clean["mu"], clean["x_m"], clean["y_m"], clean["z_m"])
            if key in batch_keys:
                raise ValueError(f"row {i}: key {key} appears twice in one append")
            batch_keys.add(key)
            if key in self._done:
                if on_existing == "error":
                    existing.append(key)
                    continue
                if on_existing == "skip":
                    continue
            groups.setdefault(key[0], []).append(clean)
            keys_by_mu.setdefault(key[0], []).append(key)
        if existing:
            shown = ", ".join(map(str, existing[:3])) + (", ..." if len(existing) > 3 else "")
            raise ValueError(f"{len(existing)} row(s) already stored ({shown}); nothing written "
                             "(pass on_existing='skip' or 'replace')")
        written = []
        md = {SCHEMA_METADATA_KEY: json.dumps(self.metadata()).encode("utf-8")}
        for mu_key in sorted(groups):
            group = groups[mu_key]
            arrays = [pa.array([r[name] for r in group], type=typ) for name, typ in COLUMNS]
            table = pa.Table.from_arrays(arrays, schema=SCHEMA).replace_schema_metadata(md)
            written.append(self._write_part(self.root / mu_dir_name(mu_key), table))
            self._done.update(keys_by_mu[mu_key])
        return written

    def _clean_row(self, i: int, row: dict, extra: str) -> dict:
        if not isinstance(row, dict):
            raise ValueError(f"row {i}: must be a dict, got {type(row).__name__}")
        unknown = set(row) - set(COLUMN_NAMES)
        if unknown and extra == "error":
            raise ValueError(f"row {i}: unknown column(s) {sorted(unknown)}")
        clean = {}
        for name in COLUMN_NAMES:
            try:
                clean[name] = _coerce(name, row.get(name))
            except (ValueError, TypeError) as exc:
                raise ValueError(f"row {i}: column {name}: {exc}") from None
        for name in KEY_COLUMNS:
            v = clean[name]
            if v is None or not math.isfinite(v):
                raise ValueError(f"row {i}: column {name} must be a finite number, got {v!r}")
        if clean["status"] not in STATUSES:
            raise ValueError(f"row {i}: status must be one of {STATUSES}, got {clean['status']!r}")
        if clean["config_hash"] is None:
            clean["config_hash"] = self.config_hash
        elif clean["config_hash"] != self.config_hash:
            raise ValueError(f"row {i}: config_hash {clean['config_hash']!r} is not this "
                             f"store's {self.config_hash!r}")
        if clean["clio_reach_version"] is None:
            clean["clio_reach_version"] = __version__
        if clean["casadi_version"] is None:
            clean["casadi_version"] = _casadi_version()
        return clean

    def _write_part(self, folder: Path, table: pa.Table) -> Path:
        if not folder.is_dir():
            folder.mkdir(exist_ok=True)
            _fsync_dir(self.root)
        seq = self._next_seq
        self._next_seq += 1
        name = f"part-{seq:08d}-{os.getpid()}-{secrets.token_hex(3)}.parquet"
        final = folder / name
        _atomic_write(final, lambda f: pq.write_table(table, f), folder / f".{name}.tmp")
        return final


# --------------------------------------------------------------------------- lock helpers

def _read_fd(fd: int) -> str:
    chunks = []
    off = 0
    while True:
        b = os.pread(fd, 65536, off)
        if not b:
            break
        chunks.append(b)
        off += len(b)
    return b"".join(chunks).decode("utf-8", "replace")


def _parse_lock(text: str) -> dict:
    try:
        info = json.loads(text)
        return info if isinstance(info, dict) else {}
    except ValueError:
        return {}


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError as exc:  # pragma: no cover
        return exc.errno != errno.ESRCH
    return True
