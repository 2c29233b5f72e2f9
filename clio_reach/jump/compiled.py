"""IPOPT's derivatives of a jump NLP as compiled C, cached on disk (``[ocp] compiled = true``).

IPOPT calls three derivative functions of the NLP every iteration: the gradient of the cost,
the constraint Jacobian and the Hessian of the Lagrangian (CasADi's ``nlp_grad_f``,
``nlp_jac_g``, ``nlp_hess_l``); interpreted by CasADi's SX virtual machine they are about a
third of a solve.  Here they are written out as C by CasADi's code generator, compiled once
with ``cc -O1`` into a shared library, and loaded with ``casadi.external``; IPOPT gets them as
its ``grad_f``, ``jac_g`` and ``hess_lag`` (the same functions, so the same iterates).

Measured (configs/paper.toml, the 12 m jump, quiet machine): 41 ms per cold plan against
53-58 ms interpreted, the same 37 iterations and plan; compiling one NLP takes ~20 s (-O1; -O2
takes minutes for the same gain), a cached one loads in < 1 ms and skips IPOPT's derivative
build (~0.18 s of a fresh process).

The cache: one ``<key>.so`` per NLP in :func:`cache_dir` (``$CLIO_REACH_CACHE``, else
``~/.cache/clio-reach/nlp``), the key a SHA-256 of the NLP itself (the serialised cost and
constraints, which determine the derivatives), the CasADi version, the compiler and its flags:
any change of the model, the scene, the settings or the code that builds the NLP gives a new
key.  A library is compiled into a temporary file and renamed into place (atomic: a reader
never sees half a file); a process that finds another one compiling the same key (a lock file)
goes on interpreted rather than waiting.  Without a working C compiler (``$CC``, else ``cc``)
the NLP stays interpreted, with a one-line notice.

fatrop (``[ocp] solver = "fatrop"``) takes no derivative functions from outside: each of its
solvers (one per option set) generates and compiles its own NLP functions (CasADi's JIT,
:func:`jit_nlpsol`).  The C compiler is then called through :mod:`clio_reach.jump.cc_cache`,
which keeps the objects in ``objects/`` of the same folder, keyed by their source: an NLP
compiles once (about a minute) for every option set, worker and later run.  The built solver
is kept too (``solvers/``: CasADi's serialisation, the library embedded, zlib-compressed; keyed
by the NLP key, the solver's options and the CasADi version): a later build of the same solver
loads it instead of deriving and generating its code again (the fine NLP of configs/paper.toml:
1.2-1.6 s against 2.7-4.1 s built, on a slow day; a one-job default sweep's builds 6.6 s
against 14.5 s).
"""

from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path

import casadi as ca

logger = logging.getLogger(__name__)

FLAGS = ("-O1",)
DERIVATIVES = (("grad_f", "nlp_grad_f"), ("jac_g", "nlp_jac_g"), ("hess_lag", "nlp_hess_l"))
_notices: set = set()


def cache_dir() -> Path:
    """The folder of the compiled NLPs: ``$CLIO_REACH_CACHE`` or ``~/.cache/clio-reach/nlp``."""
    env = os.environ.get("CLIO_REACH_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "clio-reach" / "nlp"


def compiler() -> str:
    return os.environ.get("CC") or "cc"


def _working_compiler() -> str | None:
    """The C compiler (:func:`compiler`), or None with a one-line notice when there is none."""
    import shutil

    cc = compiler()
    if shutil.which(cc) is None:
        _notice(f"no C compiler '{cc}' found (set CC): the NLP stays interpreted")
        return None
    return cc


def jit_options() -> dict | None:
    """nlpsol options that compile the NLP's functions (CasADi's shell JIT) through the object
    cache (:mod:`clio_reach.jump.cc_cache`); None without a C compiler (with a notice)."""
    import shlex
    import sys

    cc = _working_compiler()
    if cc is None:
        return None
    wrapper = " ".join(shlex.quote(a) for a in (sys.executable, str(Path(__file__).with_name("cc_cache.py")),
                                                 str(cache_dir() / "objects"), cc))
    # a fixed name (the generated source, symbols included, is then the same for every option
    # set of one NLP); the build runs in a private folder (jit_nlpsol)
    return {"jit": True, "compiler": "shell", "jit_cleanup": False, "jit_temp_suffix": False,
            "jit_name": "clio_jit",
            "jit_options": {"compiler": wrapper, "flags": list(FLAGS), "verbose": False, "cleanup": False}}


def jit_nlpsol(name: str, plugin: str, nlp: dict, opts: dict, key: str | None = None):
    """``ca.nlpsol(name, plugin, nlp, opts)`` with the NLP functions compiled (:func:`jit_options`),
    the built solver itself kept in the cache (:func:`solver_path`) and loaded from there by
    every later build of the same solver; interpreted without a compiler."""
    import zlib

    jit = jit_options()
    if jit is None:
        return ca.nlpsol(name, plugin, nlp, opts)
    key = key or nlp_key(nlp)
    path = solver_path(name, plugin, opts, key)
    if path.is_file():
        try:
            return ca.Function.deserialize(zlib.decompress(path.read_bytes()).decode("ascii"))
        except (OSError, RuntimeError, UnicodeDecodeError, zlib.error) as exc:  # damaged: built again
            _notice(f"ignoring the cached solver {path} ({str(exc).splitlines()[0][:120]})")
    solver, text = _jit_build(name, plugin, nlp, opts, jit, key)
    if text is not None:
        import tempfile

        tmp = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".part")
            with os.fdopen(fd, "wb") as fh:   # zlib: its checksum finds a damaged file before CasADi reads it
                fh.write(zlib.compress(text.encode("ascii"), 1))
            os.replace(tmp, path)   # atomic: a reader finds the whole file or none
        except OSError as exc:   # a full disk, a read-only cache: built again next time
            _notice(f"cannot keep the built solver in {path.parent} ({exc})")
            if tmp is not None and os.path.exists(tmp):
                os.unlink(tmp)
    return solver


def solver_path(name: str, plugin: str, opts: dict, key: str) -> Path:
    """Where :func:`jit_nlpsol` keeps a built solver: ``solvers/<hash>.casadi.z`` in
    :func:`cache_dir`, the hash of the NLP's :func:`nlp_key`, the plugin, the solver's name and
    options and the CasADi version (the NLP key holds the compiler and its flags)."""
    import json

    text = json.dumps([key, plugin, name, opts, ca.__version__], sort_keys=True, default=repr)
    return cache_dir() / "solvers" / f"{hashlib.sha256(text.encode()).hexdigest()[:32]}.casadi.z"


def _jit_build(name: str, plugin: str, nlp: dict, opts: dict, jit: dict, key: str):
    """Build the compiled solver in a private temporary folder (the generated source, object
    and library are written to the working directory; the loaded library stays mapped after
    the folder is gone): (solver, its serialisation with the library embedded, or None when
    the compiler failed and the solver is interpreted).  Logs a line when the NLP is not yet
    in the object cache."""
    import tempfile

    marker = cache_dir() / "objects" / f"{key}.{plugin}"
    if not marker.is_file():
        logger.warning("compiling the NLP's functions for %s (%d variables, %d rows; about a minute, "
                       "once: cached in %s)", plugin, nlp["x"].numel(), nlp["g"].numel(), marker.parent)
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="clio-jit-") as tmp:
        os.chdir(tmp)
        try:
            try:
                solver = ca.nlpsol(name, plugin, nlp, {**opts, **jit, "jit_serialize": "embed"})
            except RuntimeError as exc:  # the compiler failed: interpreted
                _notice(f"compiling the NLP failed ({str(exc).splitlines()[0][:160]}): it stays interpreted")
                return ca.nlpsol(name, plugin, nlp, opts), None
            try:
                text = solver.serialize()   # here, while the library is on disk
            except RuntimeError as exc:  # not serialisable: built again next time
                _notice(f"cannot keep the built solver ({str(exc).splitlines()[0][:160]})")
                text = None
        finally:
            os.chdir(cwd)
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.touch()
    return solver, text


def nlp_key(nlp: dict) -> str:
    """The cache key of an NLP dict (x, p, f, g as SX): what its derivatives depend on."""
    oracle = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    h = hashlib.sha256(oracle.serialize().encode())
    h.update(f"\0{ca.__version__}\0{compiler()}\0{' '.join(FLAGS)}".encode())
    return h.hexdigest()[:24]


def _notice(msg: str) -> None:
    if msg not in _notices:
        _notices.add(msg)
        logger.warning(msg)


def _load(so: Path) -> dict | None:
    try:
        return {opt: ca.external(name, str(so)) for opt, name in DERIVATIVES}
    except RuntimeError as exc:  # a damaged file: interpreted (deleting the file compiles it again)
        _notice(f"ignoring the compiled NLP {so} ({str(exc).splitlines()[0][:120]})")
        return None


def cached_derivatives(nlp: dict, key: str | None = None) -> dict | None:
    """The compiled derivative functions of ``nlp`` (its :func:`nlp_key`, if known) from the
    cache, as nlpsol options (``grad_f``, ``jac_g``, ``hess_lag``), or None when it holds none."""
    so = cache_dir() / f"{key or nlp_key(nlp)}.so"
    return _load(so) if so.is_file() else None


def compile_derivatives(nlp: dict, solver, key: str | None = None) -> dict | None:
    """Compile the derivative functions of ``solver`` (an IPOPT nlpsol of ``nlp``) into the
    cache and load them (nlpsol options as :func:`cached_derivatives`); None when no compiler
    works or another process is compiling the same NLP (both: interpreted, as before)."""
    import fcntl
    import subprocess
    import tempfile

    cc = _working_compiler()
    if cc is None:
        return None
    key = key or nlp_key(nlp)
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    so = folder / f"{key}.so"
    with open(folder / f"{key}.lock", "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:   # another process compiles it: go on interpreted
            return None
        try:
            if not so.is_file():
                logger.warning("compiling the NLP's derivatives (%d variables, %d rows; about "
                               "20 s, once: cached in %s)", nlp["x"].numel(), nlp["g"].numel(), folder)
                with tempfile.TemporaryDirectory(dir=folder) as tmp:
                    gen = ca.CodeGenerator(f"clio_nlp_{key}.c", {"with_header": False})
                    for _, name in DERIVATIVES:
                        gen.add(solver.get_function(name))
                    gen.generate(tmp + os.sep)
                    out = Path(tmp) / "lib.so"
                    run = subprocess.run([cc, *FLAGS, "-shared", "-fPIC", "-o", str(out),
                                          str(Path(tmp) / f"clio_nlp_{key}.c"), "-lm"],
                                         capture_output=True, text=True)
                    if run.returncode != 0:
                        _notice(f"compiling the NLP failed ({cc}: "
                                f"{(run.stderr.strip().splitlines() or ['?'])[-1][:160]}): it stays interpreted")
                        return None
                    os.replace(out, so)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return _load(so)
