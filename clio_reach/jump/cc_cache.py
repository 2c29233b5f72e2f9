"""A content-addressed cache in front of the C compiler, for CasADi's shell JIT (fatrop).

CasADi's ``shell`` compiler runs ``COMPILER FLAGS... SETUP... SOURCE -o OBJECT`` for every
JIT-compiled solver; ``COMPILER`` is this script, its cache folder and the real compiler::

    python cc_cache.py FOLDER CC -O1 -fPIC -c clio_jit.c -o /tmp/.../x.o

The object is looked up under the SHA-256 of the compiler's arguments, its version line and the
source; on a miss the real compiler runs and the object is copied into place atomically
(a temporary file renamed).  The NLP functions of a fatrop solver do not depend on its options
(tolerances, iteration caps), so each NLP compiles once for every option set, every worker
and every later run (:func:`clio_reach.jump.compiled.jit_nlpsol`).  Run as a script, without
importing clio_reach: it is a compiler, started once per solver build.
"""

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile


def object_key(command: list) -> str:
    """The cache key of a compile command: its arguments (less source and object), the
    compiler's version line and the source's bytes."""
    cc, src = command[0], command[-3]
    h = hashlib.sha256("\0".join(command[:-3]).encode())
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[:1]
    h.update(repr(version).encode())
    with open(src, "rb") as fh:
        h.update(fh.read())
    return h.hexdigest()[:32]


def main(argv: list) -> int:
    folder, command = argv[1], argv[2:]
    if len(command) < 4 or command[-2] != "-o":
        return subprocess.call(command)  # not a compile command of CasADi's: run it as it is
    obj = command[-1]
    cached = os.path.join(folder, object_key(command) + ".o")
    if os.path.isfile(cached):
        shutil.copyfile(cached, obj)
        return 0
    rc = subprocess.call(command)
    if rc == 0:
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".part")
        os.close(fd)
        shutil.copyfile(obj, tmp)
        os.replace(tmp, cached)
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv))
