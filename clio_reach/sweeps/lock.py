"""The lock of a dataset's folder: an ``flock`` on its ``_clio_reach.lock`` (:data:`LOCK_FILE`),
which holds who took it (pid, host, start time).  The kernel releases an ``flock`` when its
holder dies, so a lock file left behind by a killed sweep is recognised as stale and taken over
(the caller reports it, :func:`stale_reason` says why).  POSIX only.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import fcntl
import json
import os
import socket
from pathlib import Path

from ..errors import InputError
from .dataset import LOCK_FILE


def now_iso() -> str:
    """Now (UTC, ISO 8601, to the second): the lock's start time, a dataset's creation time."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def take_lock(root: Path, owner: dict, on_stale) -> int:
    """Take the exclusive lock of the folder ``root`` (which exists) and write into its lock
    file who holds it (pid, host, start time, then the fields of ``owner``); returns the file
    descriptor (:func:`release_lock` releases it).  A lock that another process (or another
    descriptor of this one) holds is an InputError naming the holder's pid, host and start
    time.  A lock file that no process holds but that has contents is stale:
    ``on_stale(path, info)`` is called with its contents (a dict, empty when unreadable)
    before it is taken over."""
    path = root / LOCK_FILE
    for _ in range(20):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise InputError("--out", str(root), "a folder you can write to",
                             f"cannot create {path}: {exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            info = _parse_lock(_read_fd(fd))
            os.close(fd)
            who = (f"pid {info.get('pid', '?')} on host {info.get('host', '?')}, "
                   f"running since {info.get('started', '?')}") if info else \
                  "a process that is just starting"
            raise InputError("--out", str(root), "a folder no other sweep is using",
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
            on_stale(path, _parse_lock(old))
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": now_iso(), **owner}
        data = (json.dumps(me) + "\n").encode()
        os.ftruncate(fd, 0)
        os.pwrite(fd, data, 0)
        os.fsync(fd)
        return fd
    raise RuntimeError(f"could not take the lock {path}: it keeps changing")  # pragma: no cover


def release_lock(root: Path, fd: int) -> None:
    """Remove the lock file of the folder ``root`` and close ``fd`` (which releases the flock)."""
    with contextlib.suppress(OSError):
        os.unlink(root / LOCK_FILE)
    os.close(fd)  # releases the flock


def stale_reason(info: dict) -> str:
    """Why the stale lock whose contents are ``info`` (empty: unreadable) was left behind."""
    pid, host = info.get("pid"), info.get("host")
    if not info:
        return "its contents are unreadable and no process holds it"
    if host == socket.gethostname() and isinstance(pid, int) and _pid_alive(pid):
        return (f"pid {pid} is running but does not hold the lock (pid reused, or the lock "
                "file was left behind)")
    if host == socket.gethostname():
        return f"pid {pid} is not running"
    return f"no process holds it (it was taken by pid {pid} on host {host})"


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
