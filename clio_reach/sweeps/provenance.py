"""Where a dataset comes from: package version, git commit, a hash of the solver source, library
versions, machine and command line -- recorded in the dataset metadata by the sweep, shown by
``clio-reach summary``, checked by the figures (a dataset made by other solver code is
flagged).

The *solver source* is the code that decides a row's numbers: the model, the scene, the OCP,
the guesses, the replay, the planner and the sweep's per-target logic (:data:`SOLVER_FILES`).
Its hash changes with any edit of those files, committed or not, unlike the package version.
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import socket
import subprocess
import sys
from pathlib import Path

from .. import __version__

PACKAGE_DIR = Path(__file__).resolve().parent.parent
# paths relative to PACKAGE_DIR: the physics, one jump, and the sweep's per-target logic
# (the compiled replay and the reach bound decide verdicts, the tangent predictor warm starts,
# the stage layout is the NLP fatrop solves)
SOLVER_FILES = ("physics/model.py", "physics/leg.py", "physics/scene.py", "physics/heightmap.py",
                "physics/targets.py", "physics/reach_bound.py", "jump/ocp.py", "jump/guess.py",
                "jump/simulate.py", "jump/fast_replay.py", "jump/sensitivity.py", "jump/planner.py",
                "jump/stages.py", "jump/solver.py", "jump/buffered.py", "jump/hard_limit.py",
                "jump/pipeline.py", "jump/warm_start.py", "sweeps/chains.py", "sweeps/grid_chains.py", "status.py")
LIBRARIES = ("casadi", "numpy", "scipy", "pyarrow", "pandas")


def _files_hash(names) -> str:
    """SHA-256 (16 hex digits) of the package files ``names`` (paths relative to PACKAGE_DIR),
    each name and content in turn."""
    h = hashlib.sha256()
    for name in names:
        p = PACKAGE_DIR / name
        h.update(name.encode() + b"\0")
        h.update(p.read_bytes() if p.is_file() else b"(missing)")
    return h.hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def package_source_hash() -> str:
    """:func:`_files_hash` of every Python file of the package, by path."""
    return _files_hash(p.relative_to(PACKAGE_DIR).as_posix() for p in sorted(PACKAGE_DIR.rglob("*.py")))


@functools.lru_cache(maxsize=1)
def solver_source_hash() -> str:
    """:func:`_files_hash` of the solver source files, in :data:`SOLVER_FILES` order."""
    return _files_hash(SOLVER_FILES)


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """The checkout's commit (``+dirty`` when the solver files differ from it), or None when the
    package is not in a git checkout (an installed wheel) or git is missing."""
    try:
        head = subprocess.run(["git", "-C", str(PACKAGE_DIR), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=5)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(PACKAGE_DIR), "status", "--porcelain", "--",
                                *SOLVER_FILES], capture_output=True, text=True, timeout=5)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def library_versions() -> dict:
    """Python's and :data:`LIBRARIES`' versions (None: not installed)."""
    return dict(_library_versions())


@functools.lru_cache(maxsize=1)
def _library_versions() -> tuple:
    # read once a process: a graph writes one dataset per lift-off node (19 ms each, measured)
    from importlib.metadata import PackageNotFoundError, version

    out = [("python", platform.python_version())]
    for name in LIBRARIES:
        try:
            out.append((name, version(name)))
        except PackageNotFoundError:
            out.append((name, None))
    return tuple(out)


def provenance(argv=None) -> dict:
    """The provenance of a sweep started now by the command line ``argv`` (default sys.argv)."""
    argv = sys.argv if argv is None else argv
    return {
        "clio_reach_version": __version__,
        "git_commit": git_commit(),
        "solver_source_hash": solver_source_hash(),
        "libraries": library_versions(),
        "machine": {"host": socket.gethostname(), "platform": platform.platform(),
                    "cpus": os.cpu_count()},
        "command": " ".join([Path(argv[0]).name, *argv[1:]]) if argv else "",
    }


def other_solver_warning(meta: dict, path) -> str | None:
    """A one-line warning when the dataset (metadata ``meta``) was made by solver code other
    than this checkout's; None when it was made by the same code or says nothing about it."""
    recorded = {p.get("solver_source_hash") for p in [meta.get("provenance") or {}, *meta.get("resumed_by", [])]
                if isinstance(p, dict) and p.get("solver_source_hash")}
    if not recorded:
        return None
    here = solver_source_hash()
    if recorded == {here}:
        return None
    return (f"{path}: made by other solver code (solver source hash {', '.join(sorted(recorded))}, "
            f"this checkout {here}); re-run the sweep (--fresh) to draw this code's results")
