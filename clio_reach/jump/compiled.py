"""IPOPT's derivatives of a jump NLP as compiled C, cached on disk (``[ocp] compiled``).

IPOPT calls three derivative functions of the NLP every iteration: the gradient of the cost,
the constraint Jacobian and the Hessian of the Lagrangian (CasADi's ``nlp_grad_f``,
``nlp_jac_g``, ``nlp_hess_l``); interpreted by CasADi's SX virtual machine they are about a
third of a solve.  Here they are written out as C by CasADi's code generator, compiled once
with ``cc -O1 -ffp-contract=off`` into a shared library, and loaded with ``casadi.external``;
IPOPT gets them as its ``grad_f``, ``jac_g`` and ``hess_lag`` (the same functions, so the same
iterates).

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

A library in the cache serves every run of its NLP but those with ``compiled = false``: the
results are the same to the bit (tests/test_compiled.py), only faster, and a fresh process
skips the derivative build.  The default, ``compiled = "cached"``, compiles nothing;
``compiled = true`` compiles what is missing, as does
``clio-reach compile`` for the NLPs of a config's sweep and experiments, e.g. before many
``clio-reach solve`` runs (the 12 m jump: 0.43 s a process, cached, against 0.77 s).

fatrop (``[ocp] solver = "fatrop"``) takes no derivative functions as options, but it asks
its NLP (the stage-wise one, :mod:`clio_reach.jump.stages`) for them by name (``nlp_f``,
``nlp_g``, ``nlp_grad_f``, ``nlp_jac_g``, ``nlp_hess_l``, ``nlp_grad``), and an NLP loaded with
``casadi.external`` answers from its library.  So :func:`fatrop_oracle` compiles the NLP and the
functions an interpreted fatrop solver derives from it into one library (``<key>.fatrop.so``,
the same cache and rules), and every fatrop solver of that NLP, one per option set, is built on
it: in ~13 ms, against 2.7-4 s for a solver with CasADi's JIT (which derives, generates and
links its functions again for every option set), the same iterates (configs/paper.toml, the
fine far NLP: 35 ms a warm solve against 87 ms interpreted, a slow day).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
from pathlib import Path

import casadi as ca

logger = logging.getLogger(__name__)

# -ffp-contract=off: no fused multiply-adds (GCC fuses a*b+c by default where the CPU has them,
# e.g. on ARM), so that the compiled functions do the interpreter's arithmetic, operation for
# operation, on any machine: the same iterates to the bit (on x86-64 without it too)
FLAGS = ("-O1", "-ffp-contract=off")
DERIVATIVES = (("grad_f", "nlp_grad_f"), ("jac_g", "nlp_jac_g"), ("hess_lag", "nlp_hess_l"))
_notices: set = set()


def cache_dir() -> Path:
    """The folder of the compiled NLPs: ``$CLIO_REACH_CACHE`` or ``~/.cache/clio-reach/nlp``."""
    env = os.environ.get("CLIO_REACH_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "clio-reach" / "nlp"


def compiler() -> str:
    return os.environ.get("CC") or "cc"


def working_compiler(notice: bool = True) -> str | None:
    """The C compiler (:func:`compiler`), or None (with a one-line notice) when there is none."""
    import shutil

    cc = compiler()
    if shutil.which(cc) is None:
        if notice:
            _notice(f"no C compiler '{cc}' found (set CC): the NLP stays interpreted")
        return None
    return cc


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


def _load(so: Path, names: dict) -> dict | None:
    """``{key: casadi.external(name, so)}`` for the ``{key: name}`` of ``names``; None (with a
    notice) when the library ``so`` cannot be loaded."""
    try:
        loaded = {key: ca.external(name, str(so)) for key, name in names.items()}
    except RuntimeError as exc:  # a damaged file: interpreted (deleting the file compiles it again)
        _notice(f"ignoring the compiled NLP {so} ({str(exc).splitlines()[0][:120]})")
        return None
    for record in _recorders:
        record.append(Path(so))
    return loaded


# --- stamps: "these libraries serve that sweep", so that its client need not build its NLPs to know

_recorders: list = []


@contextlib.contextmanager
def recording_libraries():
    """A list that collects the path of every library loaded in the block."""
    record: list = []
    _recorders.append(record)
    try:
        yield record
    finally:
        _recorders.remove(record)


def _stamp_file(stamp: str) -> Path:
    h = hashlib.sha256(f"{stamp}\0{ca.__version__}\0{compiler()}\0{' '.join(FLAGS)}".encode())
    return cache_dir() / "stamps" / f"{h.hexdigest()[:24]}.json"


def stamp_libraries(stamp: str, libraries) -> None:
    """Record that the libraries ``libraries`` (paths in the cache) serve ``stamp`` (the caller's
    key of what it would have built, e.g. a sweep's config, targets and code): their names and
    sizes, in a small file written into place (a torn one reads as no stamp)."""
    names = {Path(p).name: Path(p).stat().st_size for p in libraries}
    path = _stamp_file(stamp)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"libraries": names}))
    os.replace(tmp, path)


def stamped(stamp: str) -> bool:
    """Whether ``stamp`` was recorded (:func:`stamp_libraries`) and each of its libraries is still
    in the cache with the size it had."""
    try:
        names = json.loads(_stamp_file(stamp).read_text())["libraries"]
        return bool(names) and all((cache_dir() / n).stat().st_size == size for n, size in names.items())
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False


def derivatives_library(nlp: dict, key: str | None = None) -> Path:
    """The path of the NLP ``nlp``'s library of IPOPT's derivatives in the cache (it may not exist)."""
    return cache_dir() / f"{key or nlp_key(nlp)}.so"


def cached_derivatives(nlp: dict, key: str | None = None) -> dict | None:
    """The compiled derivative functions of ``nlp`` (its :func:`nlp_key`, if known) from the
    cache, as nlpsol options (``grad_f``, ``jac_g``, ``hess_lag``), or None when it holds none."""
    so = derivatives_library(nlp, key)
    return _load(so, dict(DERIVATIVES)) if so.is_file() else None


def compile_derivatives(nlp: dict, solver, key: str | None = None) -> dict | None:
    """Compile the derivative functions of ``solver`` (an IPOPT nlpsol of ``nlp``) into the
    cache and load them (nlpsol options as :func:`cached_derivatives`); None when no compiler
    works or another process is compiling the same NLP (both: interpreted, as before)."""
    so = _compile(derivatives_library(nlp, key), [solver.get_function(name) for _, name in DERIVATIVES],
                  f"the NLP's derivatives ({nlp['x'].numel()} variables, {nlp['g'].numel()} rows; about 20 s")
    return None if so is None else _load(so, dict(DERIVATIVES))


def fatrop_library(nlp: dict, key: str | None = None) -> Path:
    """The path of the stage-wise NLP ``nlp``'s fatrop library in the cache (it may not exist)."""
    return cache_dir() / f"{key or nlp_key(nlp)}.fatrop.so"


def fatrop_oracle(nlp: dict, opts: dict, key: str | None = None, compile: bool = True):
    """The stage-wise NLP ``nlp`` as a compiled library holding fatrop's NLP functions too
    (``casadi.external``; fatrop's solvers built on it, ``ca.nlpsol(name, "fatrop", oracle,
    opts)``, call the compiled functions), from the cache or compiled into it; ``opts``: the
    nlpsol options of a fatrop solver of ``nlp`` (its structure), for the interpreted solver
    whose functions are compiled.  None when no compiler works or another process is compiling
    it (then fatrop stays interpreted); ``compile=False``: from the cache only, None when it
    holds none."""
    so = fatrop_library(nlp, key)
    if not so.is_file():
        if not compile or working_compiler() is None:
            return None
        oracle = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])
        derived = ca.nlpsol("fatrop_functions", "fatrop", nlp, opts)
        so = _compile(so, [oracle] + [derived.get_function(name) for name in derived.get_function()],
                      f"fatrop's NLP functions ({nlp['x'].numel()} variables, {nlp['g'].numel()} rows; "
                      "about a minute")
        if so is None:
            return None
    loaded = _load(so, {"nlp": "nlp"})
    return None if loaded is None else loaded["nlp"]


def _compile(so: Path, functions: list, what: str) -> Path | None:
    """Generate C for ``functions`` (each under its own name) and compile it with the
    compiler's FLAGS into the shared library ``so`` (atomically, under a lock); ``what`` names
    it in the log line.  None when no compiler works or another process holds the lock."""
    import fcntl
    import subprocess
    import tempfile

    cc = working_compiler()
    if cc is None:
        return None
    folder = so.parent
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / f"{so.name}.lock", "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:   # another process compiles it: go on interpreted
            return None
        try:
            if not so.is_file():
                logger.warning("compiling %s, once: cached in %s)", what, folder)
                with tempfile.TemporaryDirectory(dir=folder) as tmp:
                    source = Path(tmp) / "clio_nlp.c"
                    gen = ca.CodeGenerator(source.name, {"with_header": False})
                    for f in functions:
                        gen.add(f)
                    gen.generate(tmp + os.sep)
                    out = Path(tmp) / "lib.so"
                    run = subprocess.run([cc, *FLAGS, "-shared", "-fPIC", "-o", str(out), str(source), "-lm"],
                                         capture_output=True, text=True)
                    if run.returncode != 0:
                        _notice(f"compiling the NLP failed ({cc}: "
                                f"{(run.stderr.strip().splitlines() or ['?'])[-1][:160]}): it stays interpreted")
                        return None
                    os.replace(out, so)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return so
