"""Files that appear complete or not at all: written into a new temporary file beside them,
flushed and fsync'ed, renamed with :func:`os.replace`, and their folder fsync'ed (POSIX).
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path


def fsync_dir(path: Path) -> None:
    """fsync the folder ``path``: the names created, renamed or removed in it are on disk."""
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, write, tmp: Path | None = None) -> None:
    """``write(f)`` into the new file ``tmp``, fsync it, rename it to ``path`` and fsync the
    folder: ``path`` appears complete or not at all; ``tmp`` is removed on any failure.
    ``tmp`` defaults to a uniquely named hidden file beside ``path``."""
    if tmp is None:
        tmp = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(3)}.tmp")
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
    fsync_dir(path.parent)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """:func:`atomic_write` of ``data`` (through a uniquely named hidden temporary file)."""
    atomic_write(path, lambda f: f.write(data))
