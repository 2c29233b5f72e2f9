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
    import shutil
    import subprocess
    import tempfile

    cc = compiler()
    if shutil.which(cc) is None:
        _notice(f"no C compiler '{cc}' found (set CC): the NLP stays interpreted")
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
