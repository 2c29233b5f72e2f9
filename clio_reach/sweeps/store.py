"""The sweep's Parquet store: the writer of one dataset per sweep, incremental and safe under
crashes (:class:`SweepStore`: lock, atomic part files, warm starts, compaction).  The format and
the readers are in :mod:`clio_reach.sweeps.dataset`; their names are re-exported here.  The
store's generic pieces have their own modules: the folder's lock (:mod:`clio_reach.sweeps.lock`),
atomic file writes (:mod:`clio_reach.sweeps.atomic`), the rows' checks and conversion to the
column types (:mod:`clio_reach.sweeps.rows`).

Writers must hold the folder's lock (:meth:`SweepStore.lock`); the lock is an ``flock`` on
``_clio_reach.lock``, which the kernel releases when the holder dies, so a lock left behind by a
killed sweep is recognised as stale and taken over (and reported).  POSIX only.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import secrets
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from .. import __version__
from .dataset import (  # noqa: F401 - the format and the readers, re-exported
    COLUMN_NAMES, COLUMNS, COMPRESSION, FILL_FILE, FORMAT_NAME, FORMAT_VERSION, KEY_COLUMNS,
    KEY_DECIMALS, LOCK_FILE, METADATA_FILE, SCHEMA, SCHEMA_METADATA_KEY, STATUSES, WARM_COLUMNS,
    WARM_DIR, WARM_NAMES, WARM_SCHEMA, StoreWarning, _B, _F, _I, _L, _LL, _PART_RE, _ROOT_TMP_RE, _S,
    _TMP_RE, _WARM_RE, _dataset_hash, _final_keys, _last_written, _last_written_xyz,
    _mu_of_dir, _read_metadata_json, _read_parts, _read_warm_file, _round_key, _scan, _scan_warm,
    _warn, dataset_metadata, load_results, load_warm_starts, mu_dir_name, target_key,
    warn_if_other_solver)
from ..errors import InputError
from .atomic import atomic_write, atomic_write_bytes, fsync_dir
from .lock import now_iso, release_lock, stale_reason, take_lock
from .provenance import provenance, solver_source_hash
from .rows import clean_row

logger = logging.getLogger(__name__)


def _nearest_existing(path: Path) -> Path:
    p = path
    while not os.path.lexists(p):
        if p.parent == p:
            break
        p = p.parent
    return p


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
        # the part files this store wrote under its current lock, path -> the table written:
        # compaction merges them without reading them back (nobody else writes while it holds
        # the lock; the chains of the default sweep write 114 small files, ~5 ms each to read)
        self._written: dict[str, pa.Table] = {}
        self._constants: dict | None = None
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
                "config_toml": self.config_toml, "created": now_iso(),
                "clio_reach_version": __version__,
                "provenance": provenance(),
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
            self._written = {}
            release_lock(self.root, fd)

    def _acquire(self) -> int:
        return take_lock(self.root, {"config_hash": self.config_hash, "config_name": self.config_name},
                         self._report_stale)

    def _report_stale(self, path: Path, info: dict) -> None:
        self.stale_lock = info or {}
        _warn(f"{path}: taking over a stale lock (started {info.get('started', '?')}): {stale_reason(info)}")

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
            known = {p.get("solver_source_hash") for p in [meta.get("provenance") or {},
                                                           *meta.get("resumed_by", [])]
                     if isinstance(p, dict)}
            if solver_source_hash() not in known:  # resumed by other solver code: say so
                meta.setdefault("resumed_by", []).append(provenance())
                atomic_write_bytes(root / METADATA_FILE, json.dumps(meta, indent=1).encode("utf-8"))
        else:
            h, recovered, _ = _dataset_hash(root, _scan(root)[0])
            if recovered is not None and h == self.config_hash:
                self._meta = recovered  # JSON lost: restore it from the part files
            if problem:
                _warn(problem + "; rewritten")
            atomic_write_bytes(root / METADATA_FILE,
                               json.dumps(self.metadata(), indent=1).encode("utf-8"))
        parts, temps, _ = _scan(root)
        temps += [Path(e.path) for e in os.scandir(root)
                  if e.is_file(follow_symlinks=False) and _ROOT_TMP_RE.match(e.name)]
        warm_root = root / WARM_DIR
        if warm_root.is_dir():
            for d in os.scandir(warm_root):
                if d.is_dir(follow_symlinks=False):
                    temps += [Path(e.path) for e in os.scandir(d.path) if _TMP_RE.match(e.name)]
                    parts += _scan_warm(root, _mu_of_dir(d.name)) if _mu_of_dir(d.name) is not None else []
        for p in temps:
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
                logger.warning("%s: removed an incomplete temporary file left by an "
                               "interrupted write", p)
        if temps:
            for d in {p.parent for p in temps}:
                fsync_dir(d)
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
        warm_root = root / WARM_DIR
        if warm_root.is_dir():
            for d in list(os.scandir(warm_root)):
                if d.is_dir(follow_symlinks=False) and _mu_of_dir(d.name) is not None:
                    for f in list(os.scandir(d.path)):
                        if _WARM_RE.match(f.name) or _TMP_RE.match(f.name):
                            os.unlink(f.path)
                            removed += 1
                    with contextlib.suppress(OSError):
                        os.rmdir(d.path)
            with contextlib.suppress(OSError):
                os.rmdir(warm_root)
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
        fsync_dir(root)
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
        atomic_write_bytes(self.root / FILL_FILE,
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
            clean = clean_row(i, row, extra, self.config_hash)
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
        md = self._schema_metadata()
        for mu_key in sorted(groups):
            group = groups[mu_key]
            warm = [r for r in group if r["sol_w"] is not None]
            if warm:  # first: a part file never lacks the warm starts of its rows
                arrays = [pa.array([r[name] for r in warm], type=typ) for name, typ in WARM_COLUMNS]
                self._write_warm(mu_key, pa.Table.from_arrays(arrays, schema=WARM_SCHEMA)
                                 .replace_schema_metadata(md))
            arrays = [pa.array([r[name] for r in group], type=typ) for name, typ in COLUMNS]
            table = pa.Table.from_arrays(arrays, schema=SCHEMA).replace_schema_metadata(md)
            written.append(self._write_part(self.root / mu_dir_name(mu_key), table))
            self._done.update(keys_by_mu[mu_key])
        return written

    def _schema_metadata(self) -> dict:
        return {SCHEMA_METADATA_KEY: json.dumps(self.metadata()).encode("utf-8")}

    def _write_warm(self, mu_key: float, table: pa.Table) -> Path:
        folder = self.root / WARM_DIR / mu_dir_name(mu_key)
        if not folder.is_dir():
            folder.mkdir(parents=True, exist_ok=True)
            fsync_dir(folder.parent)
        seq = self._next_seq
        self._next_seq += 1
        name = f"warm-{seq:08d}-{os.getpid()}-{secrets.token_hex(3)}.arrow"

        def write(f):
            with pa.ipc.new_file(f, table.schema,
                                 options=pa.ipc.IpcWriteOptions(compression="zstd")) as w:
                w.write_table(table)

        final = folder / name
        atomic_write(final, write, folder / f".{name}.tmp")
        return final

    def results(self, columns=None, mu=None, status=None):
        """:func:`load_results` of this store's folder, under its lock: the part files it wrote
        since it took the lock are taken as written, not read back."""
        if self._lock_fd is None:
            raise RuntimeError("SweepStore.results needs the lock: use `with store.lock(): ...`")
        return load_results(self.root, columns, mu, status, written=self._written)

    # ---- compaction --------------------------------------------------------------------
    def compact(self, mu) -> tuple[int, int]:
        """Merge the part files (and the warm-start files) of ``mu`` into one each, atomically:
        the merged file (the last written row of every key) gets the next sequence number, so it
        wins over the files it replaces, which are removed only once it is on disk; a crash in
        between leaves duplicates that readers resolve and the next compaction removes.  Files
        that are skipped as bad are left alone.  Needs the lock.  Returns (files before, after)."""
        if self._lock_fd is None:
            raise RuntimeError("SweepStore.compact needs the lock: use `with store.lock(): ...`")
        mu_key = _round_key(mu)
        parts = [sp for sp in _scan(self.root, {mu_key})[0]]
        before = len(parts)
        if before > 1:
            tables, skipped, _ = _read_parts(self.root, mu_filter={mu_key}, parts=parts,
                                             expected_hash=self.config_hash, known=self._written)
            bad = {p for p, _ in skipped}
            good = [p for _, p in parts if str(p) not in bad]
            if len(good) > 1:
                table, _ = _last_written(pa.concat_tables(tables))
                table = table.sort_by([(c, "ascending") for c in KEY_COLUMNS])
                self._write_part(self.root / mu_dir_name(mu_key),
                                 table.replace_schema_metadata(self._schema_metadata()))
                for p in good:
                    self._written.pop(str(p), None)
                    with contextlib.suppress(FileNotFoundError):
                        p.unlink()
                fsync_dir(self.root / mu_dir_name(mu_key))
        warm = _scan_warm(self.root, mu_key)
        if len(warm) > 1:
            tables = [t for t in (_read_warm_file(p, self.config_hash) for _, p in warm) if t is not None]
            if tables:
                table = _last_written_xyz(pa.concat_tables(tables))
                self._write_warm(mu_key, table.replace_schema_metadata(self._schema_metadata()))
                for _, p in warm:
                    with contextlib.suppress(FileNotFoundError):
                        p.unlink()
                fsync_dir(self.root / WARM_DIR / mu_dir_name(mu_key))
        return before, len(_scan(self.root, {mu_key})[0])

    def constants(self) -> dict:
        """{column: value} written into every part file beside the rows' columns: the
        :data:`CONSTANTS_FILE` of the folder (a study's value, :mod:`clio_reach.sweeps.study`,
        so that every reader of the study folder sees it as a float64 column); {} without one."""
        if self._constants is None:
            self._constants = read_constants(self.root)
        return self._constants

    def _write_part(self, folder: Path, table: pa.Table) -> Path:
        for name, value in self.constants().items():
            if name not in table.schema.names:
                table = table.append_column(pa.field(name, pa.float64()), pa.array([value] * len(table), pa.float64()))
        if not folder.is_dir():
            folder.mkdir(exist_ok=True)
            fsync_dir(self.root)
        seq = self._next_seq
        self._next_seq += 1
        name = f"part-{seq:08d}-{os.getpid()}-{secrets.token_hex(3)}.parquet"
        final = folder / name
        atomic_write(final, lambda f: pq.write_table(table, f, compression=COMPRESSION),
                     folder / f".{name}.tmp")
        self._written[str(final)] = table
        return final


CONSTANTS_FILE = "_clio_reach_constants.json"  # {"columns": {name: value}}: columns of every part file


def read_constants(root) -> dict:
    """The constant columns of the dataset folder ``root`` (:data:`CONSTANTS_FILE`: finite
    numbers under names no dataset column has), {} without the file; ValueError when it is
    malformed (written by clio-reach only)."""
    path = Path(root) / CONSTANTS_FILE
    if not path.is_file():
        return {}
    cols = json.loads(path.read_text(encoding="utf-8")).get("columns")
    import math

    if not isinstance(cols, dict) or not all(
            isinstance(k, str) and k not in SCHEMA.names and isinstance(v, (int, float)) and not isinstance(v, bool)
            and math.isfinite(v) for k, v in cols.items()):
        raise ValueError(f"{path}: constant columns must be finite numbers under new names, got {cols!r}")
    return {k: float(v) for k, v in cols.items()}


def write_constants(root, columns: dict) -> None:
    """Write the constant columns ``columns`` ({name: number}) of the dataset folder ``root``
    (created; atomically), which every part file written there then carries."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(root / CONSTANTS_FILE, json.dumps({"columns": columns}).encode("utf-8"))
    read_constants(root)  # checked as it will be read


# --------------------------------------------------------------------------- the config's hash

def resolve_config_hash(root, cfg) -> str:
    """The hash a sweep of the config ``cfg`` stores its rows under in the folder ``root``.

    ``cfg.result_hash()`` (the grid left out: a dataset holds the rows of every grid of one
    model), except for a dataset stored before the grid left the hash, which keeps its own
    (legacy) hash, so that it is read and resumed without recomputing anything: when its hash
    is ``cfg.legacy_result_hash()`` (the same grid), or when the config it was made by (its
    metadata's ``config_toml``) has ``cfg``'s result hash and that legacy hash (the same model,
    another grid, e.g. grown by ``sweep --grow``), or when it is one of
    ``cfg.earlier_result_hashes()`` (this model's hash in an earlier version: see there; a
    one-line notice says so).  A folder of another model gets
    ``cfg.result_hash()``, which the store refuses as usual."""
    new = cfg.result_hash()
    root = Path(root)
    if not root.is_dir():
        return new
    parts, _, _ = _scan(root)
    h, meta, _ = _dataset_hash(root, parts)
    if h is None or h == new:
        return new
    if h == cfg.legacy_result_hash():
        return h
    if h in cfg.earlier_result_hashes():  # this model's hash in an earlier version: kept, with one line
        _warn(f"{root}: stored under {h}, this model's result hash in an earlier clio-reach (the solver in "
              f"the hash, the robot in its former syntax, or a generated wall's heights not yet rounded "
              f"to 1 nm; now {new}): read and resumed under {h}")
        return h
    text = (meta or {}).get("config_toml")
    if isinstance(text, str) and text:
        from ..config import load_config_text

        try:
            made_by = load_config_text(text, str((meta or {}).get("config_name") or cfg.name))
        except Exception:  # noqa: BLE001 - a config this version no longer reads: not the same model
            return new
        if made_by.result_hash() == new and made_by.legacy_result_hash() == h:
            return h
    return new
