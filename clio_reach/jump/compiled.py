"""IPOPT's derivatives of a jump NLP as compiled C, cached on disk (``[ocp] compiled``).

IPOPT calls three derivative functions of the NLP every iteration: the gradient of the cost,
the constraint Jacobian and the Hessian of the Lagrangian (CasADi's ``nlp_grad_f``,
``nlp_jac_g``, ``nlp_hess_l``); interpreted by CasADi's SX virtual machine they are about a
third of a solve.  Here they are written out as C by CasADi's code generator (one file per
function), compiled once with ``cc -O1 -ffp-contract=off`` (the files in parallel, then linked)
into a shared library, and loaded with ``casadi.external``;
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
never sees half a file), after its size and SHA-256 were written beside it (``<name>.sum``); a
library is loaded only when it matches them (a truncated or altered file would crash the
process in ``dlopen``: it is removed instead, with a one-line notice, and compiled again or
left interpreted), and one without them (a crash between the two renames) is compiled again.
A process that finds another one compiling the same key (a lock file) goes on interpreted rather
than waiting.  Without a working C compiler (``$CC``, else ``cc``), or when the cache folder
cannot be used (``$CLIO_REACH_CACHE`` a file, or a folder that cannot be created or written),
the NLP stays interpreted, with a one-line notice.

A compile blocks no small run: a missing library is compiled in the background, by a detached
process (``nice``; the C source is generated here, the compiler runs there, ~20 s to a minute an
NLP), while the run goes on interpreted (``CLIO_REACH_NO_COMPILE=1``: nothing is compiled, as in
the test suite); the next run (or a sweep's worker at its next task,
:meth:`~clio_reach.jump.solver.JumpSolver.load_new_libraries`) loads it.  ``clio-reach compile``
compiles in the foreground (:func:`foreground`), and so does a large sweep's client before its
workers start (:func:`clio_reach.sweeps.runner.compile_nlps`: its interpreted solves would cost
more than the compile), several compilers at a time (:func:`parallel_builds`).

One file per function, not one per library: a compiler works on one file, and the C of a
library is mostly its Hessian (configs/paper.toml's fine far fatrop NLP: 3.4 of 5.4 MB, ~9 s of
the ~16 s that gcc -O1 takes for the whole), so that one file per library kept one of two cores
idle for most of a first run's compile (the screening NLP's library: ~4.5 s).  Per function, the
files of every library of a batch share the compilers, the largest first, and two cores finish
a config's two fatrop libraries in about half their CPU time (with ONCE at -O0: 18.0 s of gcc,
the Hessian's file 9.3 s of it and the other 15 files 8.6 s on the other core: ~9.3 s, against
~16 s); the same code per function (each file is what CasADi's generator writes for it alone),
so the same iterates; ~6 % more CPU (each file parses its own preamble, runs its own compiler).  The
Hessian itself is not split: cut into parts passing their live values through memory, gcc took
35 % more CPU for the parts than for the whole (the register allocator, no longer in its mode for
huge functions, does more work per statement) and the Hessian evaluated ~10 % slower.

A library in the cache serves every run of its NLP but those with ``compiled = false``: the
results are the same to the bit (tests/test_compiled.py), only faster, and a fresh process
skips the derivative build.  ``compiled = true`` (the default) compiles what is missing, in the
background; ``compiled = "cached"`` compiles nothing, ``clio-reach compile`` fills the cache for
the NLPs of a config's sweep and experiments (the 12 m jump: 0.43 s a process, cached, against
0.77 s).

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
# the functions a solve calls once, not every iteration: CasADi's ``nlp_grad`` (the multipliers,
# once the solver is done: Nlpsol::eval) and fatrop's oracle ``nlp`` (the NLP itself), compiled
# with these flags (no optimisation: the same arithmetic, operation for operation, so the same
# bits; the fine far fatrop NLP's nlp_grad: 0.6 s of gcc against 2.8 s, 19 us a call against 13)
ONCE = ("nlp", "nlp_grad")
ONCE_FLAGS = ("-O0", "-ffp-contract=off")
DERIVATIVES = (("grad_f", "nlp_grad_f"), ("jac_g", "nlp_jac_g"), ("hess_lag", "nlp_hess_l"))
# IPOPT's derivatives of a sweep's screening NLP under fatrop are called rarely too: the screen
# takes miss-distance solves only, fatrop's, and IPOPT solves one only where fatrop fails it (the
# default sweep: a few of its 1494 screens; none on the two-rope wall), so their library
# (``<key>.rare.so``) is compiled at ONCE_FLAGS, every file: configs/paper.toml's, 2.5 s of gcc
# CPU against 10.3 s at -O1, the same iterates; it still spares a process the interpreted
# derivative build (~0.2 s) that a fallback would cost.  Not the fine NLP's: IPOPT solves its cold
# starts and polishes, 21 of the default sweep's 2474 solves but 351 of the two-rope wall's 1500,
# and at -O0 its solves took 2.6x as long there (a two-rope graph: 89 s of CPU against 56 s)
RARE_SUFFIX = ".rare.so"
_notices: set = set()


CACHE_ENV = "CLIO_REACH_CACHE"
NO_COMPILE_ENV = "CLIO_REACH_NO_COMPILE"   # "1": compile nothing (CI, the test suite); cached ones load
_foreground = False   # compile in this process (clio-reach compile), not in the background
_batch: dict | None = None   # parallel_builds(): its compilers, and its builds (library path -> future)
_deferred: dict | None = None   # deferred(): library path -> the start of its background compile, asked for in its block


def cache_dir() -> Path:
    """The folder of the compiled NLPs: ``$CLIO_REACH_CACHE`` or ``~/.cache/clio-reach/nlp``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path.home() / ".cache" / "clio-reach" / "nlp"


def cache_problem() -> str | None:
    """Why the cache folder cannot be used (created, written), or None when it can."""
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"{exc.__class__.__name__}: {exc.strerror or exc}"
    if not os.access(folder, os.W_OK | os.X_OK):
        return "not writable"
    return None


def usable_cache(notice: bool = True) -> Path | None:
    """The cache folder, or None (with a one-line notice) when it cannot be used."""
    problem = cache_problem()
    if problem is None:
        return cache_dir()
    if notice:
        _notice(f"{CACHE_ENV}={os.environ.get(CACHE_ENV, '')!s} ({cache_dir()}) is not a usable folder "
                f"({problem}): the NLP stays interpreted")
    return None


def in_foreground() -> bool:
    """Whether compiles run in this process (:func:`foreground`)."""
    return _foreground


def may_compile() -> bool:
    """Whether this process may start a compile: not under ``CLIO_REACH_NO_COMPILE=1`` (a sweep's
    workers, the test suite), unless :func:`foreground`."""
    return _foreground or os.environ.get(NO_COMPILE_ENV) != "1"


@contextlib.contextmanager
def foreground():
    """Compile missing libraries in this process, waiting for them (``clio-reach compile``)."""
    global _foreground
    before, _foreground = _foreground, True
    try:
        yield
    finally:
        _foreground = before


@contextlib.contextmanager
def deferred():
    """Background compiles asked for in the block start at its end, not beside it: a ``solve``
    plans interpreted at full speed (two detached compiles beside it took ~0.2 s of its 0.55 s,
    a quiet machine) and leaves its compiles to run after it.  Each starts as outside the block
    (its lock, then the detached process: :func:`_compile`); one asked for twice starts once."""
    global _deferred
    outer, _deferred = _deferred, {}
    try:
        yield
    finally:
        starts, _deferred = _deferred, outer
        for start in starts.values():
            start()


@contextlib.contextmanager
def parallel_builds(jobs: int):
    """In the foreground (:func:`foreground`): each compile asked for in the block generates its
    C (one file per function) and is built at once, beside the block, its files compiled by up
    to ``jobs`` compilers shared by every library of the block (:class:`_Compilers`: the largest
    file waiting first) and linked when they are done; the block's end waits for them all.  A
    config's fatrop libraries on 2 cores: both compilers busy to the end, where one compiler a
    library left one idle while the largest compiled (configs/paper.toml: ~16 s -> ~9.5 s, the
    fine NLP's Hessian file on one core and the 15 other files on the other).
    Yields a list that holds, after the block, the paths of the libraries built."""
    import concurrent.futures

    global _batch
    compilers = _Compilers(jobs)
    libraries = concurrent.futures.ThreadPoolExecutor(max_workers=8, thread_name_prefix="clio-build")
    before, _batch = _batch, {"compilers": compilers, "libraries": libraries, "builds": {}}
    built: list = []
    try:
        yield built
    finally:
        batch, _batch = _batch, before
        try:
            for future in batch["builds"].values():
                so = future.result()
                if so is not None and built_here(so):   # (not one another process compiled meanwhile)
                    built.append(so)
        finally:
            libraries.shutdown()
            compilers.close()


class _Compilers:
    """Up to ``jobs`` compiler processes at a time, over the files of one or several libraries:
    :meth:`submit` queues a job (a callable that runs one compiler) with the size of its file,
    and the largest file waiting goes first (the longest job first keeps every core busy to the
    end)."""

    def __init__(self, jobs: int):
        import itertools
        import queue
        import threading

        self._queue: queue.PriorityQueue = queue.PriorityQueue()
        self._order = itertools.count()
        self._threads = [threading.Thread(target=self._work, daemon=True, name="clio-cc")
                         for _ in range(max(1, jobs))]
        for thread in self._threads:
            thread.start()

    def submit(self, size: int, job):
        """A future of ``job()``, run by the next free compiler thread."""
        import concurrent.futures

        future = concurrent.futures.Future()
        self._queue.put((-size, next(self._order), job, future))
        return future

    def _work(self) -> None:
        while True:
            _, _, job, future = self._queue.get()
            if job is None:
                return
            if not future.set_running_or_notify_cancel():
                continue
            try:
                future.set_result(job())
            except BaseException as exc:  # noqa: BLE001 - handed to whoever waits for it
                future.set_exception(exc)

    def close(self) -> None:
        """End the threads once every job queued is done."""
        for _ in self._threads:
            self._queue.put((float("inf"), next(self._order), None, None))
        for thread in self._threads:
            thread.join()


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
    h.update(f"\0{ca.__version__}\0{compiler()}\0{' '.join(FLAGS)}\0{ONCE}{' '.join(ONCE_FLAGS)}".encode())
    return h.hexdigest()[:24]


def _notice(msg: str) -> None:
    if msg not in _notices:
        _notices.add(msg)
        logger.warning(msg)


def _sum_file(so: Path) -> Path:
    return so.with_name(so.name + ".sum")


def _digest(path: Path) -> dict:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return {"size": path.stat().st_size, "sha256": h.hexdigest()}


_verified: set = set()   # (path, size, mtime_ns) of the libraries checked in this process


def library_ok(so: Path) -> bool:
    """Whether the library ``so`` is the file its compile wrote (the size and SHA-256 recorded
    beside it); loading another one (truncated, altered) may crash the process in ``dlopen``."""
    try:
        st = so.stat()
        key = (str(so), st.st_size, st.st_mtime_ns)
        if key in _verified:
            return True
        ok = json.loads(_sum_file(so).read_text()) == _digest(so)
    except (OSError, ValueError):
        return False
    if ok:
        _verified.add(key)
    return ok


def library_ready(so: Path) -> bool:
    """A library at ``so`` that can be loaded (it exists and is verified: :func:`library_ok`);
    a damaged one is removed (one line), so that it is compiled again."""
    if not so.is_file():
        return False
    if library_ok(so):
        return True
    _notice(f"removing the damaged compiled NLP {so} (not the file its compile wrote): compiled again")
    for path in (so, _sum_file(so)):
        with contextlib.suppress(OSError):
            path.unlink()
    return False


def _load(so: Path, names: dict) -> dict | None:
    """``{key: casadi.external(name, so)}`` for the ``{key: name}`` of ``names``; None (with a
    notice) when the library ``so`` is missing, damaged or cannot be loaded."""
    if not library_ready(so):
        return None
    try:
        loaded = {key: ca.external(name, str(so)) for key, name in names.items()}
    except RuntimeError as exc:  # a file that dlopen refuses: interpreted (deleting it compiles it again)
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
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps({"libraries": names}))
        os.replace(tmp, path)
    except OSError:   # no stamp: the next run builds its NLPs to find their libraries
        with contextlib.suppress(OSError):
            tmp.unlink()


def stamped(stamp: str) -> bool:
    """Whether ``stamp`` was recorded (:func:`stamp_libraries`) and each of its libraries is still
    in the cache with the size it had."""
    try:
        names = json.loads(_stamp_file(stamp).read_text())["libraries"]
        return bool(names) and all((cache_dir() / n).stat().st_size == size for n, size in names.items())
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False


def derivatives_library(nlp: dict, key: str | None = None, rare: bool = False) -> Path:
    """The path of the NLP ``nlp``'s library of IPOPT's derivatives in the cache (it may not
    exist); ``rare``: the rarely called kind (a sweep's screening NLP under fatrop: RARE_SUFFIX)."""
    return cache_dir() / f"{key or nlp_key(nlp)}{RARE_SUFFIX if rare else '.so'}"


def cached_derivatives(nlp: dict, key: str | None = None, rare: bool = False) -> dict | None:
    """The compiled derivative functions of ``nlp`` (its :func:`nlp_key`, if known; ``rare``:
    see :func:`derivatives_library`) from the cache, as nlpsol options (``grad_f``, ``jac_g``,
    ``hess_lag``), or None when it holds none."""
    return _load(derivatives_library(nlp, key, rare), dict(DERIVATIVES))


def compile_derivatives(nlp: dict, solver, key: str | None = None, rare: bool = False) -> dict | None:
    """Compile the derivative functions of ``solver`` (an IPOPT nlpsol of ``nlp``) into the
    cache and load them (nlpsol options as :func:`cached_derivatives`; ``rare``: at ONCE_FLAGS,
    see RARE_SUFFIX); None when no compiler works, another process is compiling the same NLP,
    or it is compiled in the background (all: interpreted, as before)."""
    so = _compile(derivatives_library(nlp, key, rare), [solver.get_function(name) for _, name in DERIVATIVES],
                  f"the NLP's derivatives ({nlp['x'].numel()} variables, {nlp['g'].numel()} rows; about "
                  f"{'5' if rare else '20'} s")
    return None if so is None else _load(so, dict(DERIVATIVES))


def fatrop_library(nlp: dict, key: str | None = None) -> Path:
    """The path of the stage-wise NLP ``nlp``'s fatrop library in the cache (it may not exist)."""
    return cache_dir() / f"{key or nlp_key(nlp)}.fatrop.so"


def fatrop_oracle(nlp, opts: dict, key: str | None = None, compile: bool = True):
    """The stage-wise NLP ``nlp`` as a compiled library holding fatrop's NLP functions too
    (``casadi.external``; fatrop's solvers built on it, ``ca.nlpsol(name, "fatrop", oracle,
    opts)``, call the compiled functions), from the cache or compiled into it; ``nlp``: the NLP
    dict, or a function that returns it (called only to compile: a cached library needs ``key``
    alone); ``opts``: the nlpsol options of a fatrop solver of ``nlp`` (its structure), for the
    interpreted solver whose functions are compiled.  None when no compiler works or another
    process is compiling it (then fatrop stays interpreted); ``compile=False``: from the cache
    only, None when it holds none."""
    if callable(nlp) and key is None:
        nlp = nlp()
    so = fatrop_library(None if callable(nlp) else nlp, key)
    loaded = _load(so, {"nlp": "nlp"})
    if loaded is None:
        if not compile or not may_compile() or working_compiler() is None:
            return None
        if not _foreground and compiling(so):   # another process at it: no need to derive its functions
            return None
        if callable(nlp):
            nlp = nlp()
        def functions():   # the NLP and the functions an interpreted fatrop solver derives from it
            oracle = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])
            derived = ca.nlpsol("fatrop_functions", "fatrop", nlp, opts)
            return [oracle] + [derived.get_function(name) for name in derived.get_function()]

        so = _compile(so, functions,
                      f"fatrop's NLP functions ({nlp['x'].numel()} variables, {nlp['g'].numel()} rows; "
                      "about a minute")
        loaded = None if so is None else _load(so, {"nlp": "nlp"})
    return None if loaded is None else loaded["nlp"]


def _compile(so: Path, functions, what: str) -> Path | None:
    """Generate C for ``functions`` (a list, or a callable that makes it; each function under
    its own name) and compile it with the compiler's FLAGS into the shared library ``so``
    (:func:`build`: atomically, under a lock), in a detached background process unless
    :func:`foreground`; ``what`` names it in the log line.  The library's path once it is there,
    else None (no compiler, no usable cache, another process holds the lock, or compiling in the
    background).

    The background process is a fork of this one (:func:`in_background`): it derives the functions
    (``functions`` a callable), generates their C and compiles it, while this process goes on at
    once (generating the C of a fatrop NLP takes ~0.75 s, a third of a first ``solve``); inside
    :func:`deferred`, at the block's end.  A library named with RARE_SUFFIX is compiled at
    ONCE_FLAGS, every file."""
    if not may_compile():
        return None
    cc = working_compiler()
    folder = usable_cache()
    if cc is None or folder is None:
        return None
    if library_ready(so):
        return so
    if _foreground and _batch is not None and str(so) in _batch["builds"]:   # already in this batch
        return None
    if _foreground:
        logger.warning("compiling %s, once: cached in %s)", what, folder)
        tmp = _generate(folder, functions, rare=so.name.endswith(RARE_SUFFIX))
        if _batch is not None:   # built beside the block of parallel_builds(), with the others
            compilers = _batch["compilers"]
            _batch["builds"][str(so)] = _batch["libraries"].submit(build, tmp, str(so), cc, compilers=compilers)
            return None
        return build(tmp, str(so), cc)
    if _deferred is not None:   # deferred(): started at the block's end, once
        _deferred.setdefault(str(so), lambda: _start_background(so, functions, what, folder, cc))
        return None
    _start_background(so, functions, what, folder, cc)
    return None


def _start_background(so: Path, functions, what: str, folder: Path, cc) -> None:
    """The compile of :func:`_compile` started in a detached process holding the library's lock
    (nothing when another process holds it: this one goes on interpreted)."""
    import fcntl

    if library_ready(so):
        return
    lock = open(folder / f"{so.name}.lock", "w")  # noqa: SIM115 - handed to the background process
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:   # another process at it: go on interpreted
        lock.close()
        return
    try:
        fd = lock.fileno()
        # one compiler: the run goes on beside it (a second one would take a core from it)
        rare = so.name.endswith(RARE_SUFFIX)
        if in_background(lambda: build(_generate(folder, functions, rare), str(so), cc, lock_fd=fd, jobs=1),
                         keep_fd=fd):
            logger.warning("compiling %s) in the background, once, cached in %s: interpreted until then",
                           what, folder)
    finally:
        lock.close()   # the background process holds the lock now (the same open file)


def _generate(folder: Path, functions, rare: bool = False) -> str:
    """A new build folder in ``folder`` holding the C of ``functions`` (a list, or a callable
    that makes it), one file per function (``clio_nlp.c``, ``clio_nlp_1.c``, ...: translation
    units that compile in parallel, :func:`build`, each the code CasADi's generator writes for
    that function alone, its internal symbols prefixed with its file's name; a function of ONCE,
    or any with ``rare``: ``clio_nlp_<i>_once.c``, compiled with ONCE_FLAGS)."""
    import shutil
    import tempfile
    import time

    for old in folder.glob(".build-*"):   # a compile killed half-way (its process ended) left it
        with contextlib.suppress(OSError):
            if time.time() - old.stat().st_mtime > STALE_BUILD_S:
                shutil.rmtree(old, ignore_errors=True)
    tmp = tempfile.mkdtemp(dir=folder, prefix=".build-")
    for i, f in enumerate(functions() if callable(functions) else functions):
        name = (f"clio_nlp_{i}_once.c" if rare or f.name() in ONCE
                else "clio_nlp.c" if i == 0 else f"clio_nlp_{i}.c")
        gen = ca.CodeGenerator(name, {"with_header": False})
        gen.add(f)
        gen.generate(tmp + os.sep)
    return tmp


BACKGROUND_LIMIT_S = 1800   # a background compile still running after this is ended [s]
STALE_BUILD_S = 6 * 3600    # a build folder this old belongs to no running compile [s]: removed


def in_background(job, keep_fd: int | None = None) -> bool:
    """Run ``job()`` in a detached grandchild of this process (a double fork: no zombie is left,
    and this process waits only for the first child, which exits at once) at a low priority,
    its output to /dev/null, no other file of this process open in it but ``keep_fd``, in the
    foreground mode, ended after BACKGROUND_LIMIT_S; it leaves with ``os._exit``, running none
    of this process's exit handlers.  False (nothing run) when
    the fork fails.  Every compile that outlives the run that asked for it runs so (here, and
    a sweep's client's, :func:`clio_reach.sweeps.runner.compile_nlps`)."""
    try:
        pid = os.fork()
    except OSError:
        return False
    if pid:
        with contextlib.suppress(ChildProcessError):
            os.waitpid(pid, 0)
        return True
    code = 1
    try:
        os.setsid()
        if os.fork():
            os._exit(0)
        import signal

        signal.alarm(BACKGROUND_LIMIT_S)
        os.nice(10)
        null = os.open(os.devnull, os.O_RDWR)
        for fd in (0, 1, 2):
            os.dup2(null, fd)
        # none of this process's other files: a lock it holds (a dataset's, a test's) would be
        # held by the compile too, for minutes, and a compile waiting for a library's lock that
        # it holds through such a copy would wait for ever; ``keep_fd``: the lock handed over
        keep = sorted({2, *(() if keep_fd is None else (keep_fd,))})
        for lo, hi in zip(keep, [*keep[1:], os.sysconf("SC_OPEN_MAX")]):
            os.closerange(lo + 1, hi)
        global _foreground, _batch
        _foreground, _batch = True, None   # (a batch's compiler threads are not in this process)
        job()
        code = 0
    finally:
        os._exit(code)


def compiling(so: Path) -> bool:
    """Whether another process holds the lock of the library ``so`` (is compiling it)."""
    import fcntl

    try:
        with open(so.parent / f"{so.name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(lock, fcntl.LOCK_UN)
    except BlockingIOError:
        return True
    except OSError:
        return False
    return False


_built: set = set()   # the libraries this process compiled (:func:`build`; not those it found compiled)


def built_here(so: Path) -> bool:
    """Whether this process compiled the library ``so`` (another one that held its lock first may
    have: then :func:`build` returned the library that one wrote)."""
    return str(so) in _built


def build(tmp: str, so: str, cc: str, nice: bool = False, lock_fd: int | None = None,
          compilers: _Compilers | None = None, jobs: int | None = None) -> Path | None:
    """Compile the generated C in the folder ``tmp`` (its ``*.c``: :func:`_generate`) into the
    library ``so`` under its lock (``lock_fd``: a lock file already held, handed over; else taken
    here, waiting for another process that holds it: then the library it wrote), write its size
    and checksum beside it, rename it into place, and remove ``tmp``; ``nice``: at a low priority
    (a compile in the background leaves the CPU to the run); ``compilers``: the compiler threads
    shared with other libraries (:func:`parallel_builds`), else ``jobs`` of them (default: as many
    as there are cores) for this library alone.  Each file is compiled into an object, then they are linked; if one
    fails, no library is written.  The library's path, or None."""
    import fcntl
    import shutil

    so = Path(so)
    if nice:
        with contextlib.suppress(OSError):
            os.nice(10)
    try:
        with (os.fdopen(lock_fd, "w") if lock_fd is not None else open(so.parent / f"{so.name}.lock", "w")) as lock:
            if lock_fd is None:
                fcntl.flock(lock, fcntl.LOCK_EX)
            if library_ready(so):
                return so
            out = Path(tmp) / "lib.so"
            failed = _compile_units(Path(tmp), out, cc, compilers, jobs)
            if failed is not None:
                _notice(f"compiling the NLP failed ({cc}: {failed[:160]}): it stays interpreted")
                return None
            sums = Path(tmp) / "lib.sum"
            sums.write_text(json.dumps(_digest(out)))
            os.replace(sums, _sum_file(so))   # the sum first: a library without one is compiled again
            os.replace(out, so)
            _built.add(str(so))
            return so
    except OSError as exc:
        _notice(f"compiling the NLP failed ({exc}): it stays interpreted")
        return None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _compile_units(tmp: Path, out: Path, cc: str, compilers: _Compilers | None,
                   jobs: int | None = None) -> str | None:
    """Compile every ``*.c`` of ``tmp`` into an object (on ``compilers``, the largest first; else
    on ``jobs`` compiler threads, default one per core) and link them into the shared library ``out``.  None when it
    is written, else the last line of the first compiler error (every compile started has
    ended by then: none writes into ``tmp`` after)."""
    import subprocess

    def run(args) -> str | None:
        done = subprocess.run(args, capture_output=True, text=True)
        return None if done.returncode == 0 else ((done.stderr.strip().splitlines() or ["?"])[-1]
                                                   or f"exit status {done.returncode}")

    def once(src: Path) -> bool:
        return src.stem.endswith("_once")

    # a job's cost for the compilers' order: its size (-O0: ~1/4 of the time per byte)
    sources = sorted(tmp.glob("*.c"), key=lambda src: -src.stat().st_size)
    own = compilers is None
    if own:
        compilers = _Compilers(min(len(sources), jobs or os.cpu_count() or 1))
    try:
        futures = [compilers.submit(src.stat().st_size // (4 if once(src) else 1),
                                    lambda src=src: run([cc, *(ONCE_FLAGS if once(src) else FLAGS),
                                                         "-fPIC", "-c", "-o", str(src.with_suffix(".o")), str(src)]))
                   for src in sources]
        errors = [f.result() for f in futures]   # (all: a failed file does not stop the others)
    finally:
        if own:
            compilers.close()
    failed = next((e for e in errors if e is not None), None)
    if failed is not None or not sources:
        return failed or "no C file"
    objects = [str(src.with_suffix(".o")) for src in sources]
    return run([cc, *FLAGS, "-shared", "-fPIC", "-o", str(out), *objects, "-lm"])
