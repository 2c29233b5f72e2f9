"""A CasADi function called through its buffer interface: numpy arrays in and out, no DM.

``casadi.Function.__call__`` converts every numpy input into a DM and every output back (SWIG,
through Python objects).  On a warm fatrop solve of configs/paper.toml's fine NLP (~10 ms) that
is about 1 ms, measured on the same 32 solves with the same results to the bit.
``Function.buffer()`` instead evaluates the function on memory it is handed: here, float64
arrays that this object owns, filled before and read after each evaluation.  The numbers, the
errors (a RuntimeError, e.g. bounds with lb > ub) and the statistics are those of a normal
call.  Ctrl-C during a call raises KeyboardInterrupt (a normal call of an nlpsol returns instead,
as a failed solve with the status NonIpopt_Exception_Thrown).

A buffer holds one of the function's memories for as long as it lives, and two threads must
not share one: each thread gets its own buffer (the normal call checks a memory out per call,
so it is thread-safe, and so is this).  ``stats()`` reads the statistics of the calling thread's
memory: ``Function.stats()`` without an argument reads memory 0, which a buffer need not hold.
The index is found when the buffer is made: CasADi hands out its free memories last in, first
out, so the buffer takes the memory that a checkout and release just before it named (under a
lock, so that two buffers of this module do not interleave; tests/test_buffered.py checks it
against normal calls).
"""

from __future__ import annotations

import threading

import numpy as np

_MAKING = threading.Lock()


class BufferedCall:
    """``f(**inputs) -> {output name: array}`` (each output's nonzeros as a flat float64 array:
    all of a dense output's values) for the casadi.Function ``f``, through its buffer interface;
    an input not given takes the function's default (an nlpsol's lbx -inf, x0 0, ...), as in a
    normal call; :meth:`positional` takes and gives them in ``f``'s order."""

    def __init__(self, f):
        self.f = f
        self.names_in = list(f.name_in())
        self.names_out = list(f.name_out())
        self.defaults = [float(f.default_in(i)) for i in range(f.n_in())]
        self._local = threading.local()

    def _buffer(self) -> tuple:
        b = getattr(self._local, "b", None)
        if b is None:
            f = self.f
            with _MAKING:
                mem = f.checkout()
                f.release(mem)
                buf, run = f.buffer()   # takes the memory just released: ``mem``
            ins = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
            outs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
            for i, a in enumerate(ins):
                buf.set_arg(i, memoryview(a))
            for i, a in enumerate(outs):
                buf.set_res(i, memoryview(a))
            b = self._local.b = (buf, run, ins, outs, mem)
        return b

    def ready(self) -> None:
        """Make this thread's buffer now (e.g. before a fork, so that the child need not)."""
        self._buffer()

    def __call__(self, **inputs) -> dict:
        unknown = set(inputs) - set(self.names_in)
        if unknown:
            raise TypeError(f"{self.f.name()}: no input named {sorted(unknown)}")
        outs = self._run([inputs.get(name) for name in self.names_in])
        return {name: o.copy() for name, o in zip(self.names_out, outs)}

    def positional(self, *args) -> list:
        """The outputs (nonzeros, in the order of ``f.sparsity_out(i)``) for the inputs in
        ``f``'s order (the missing ones its defaults)."""
        if len(args) > len(self.names_in):
            raise TypeError(f"{self.f.name()}: {len(args)} inputs, not at most {len(self.names_in)}")
        return [o.copy() for o in self._run(list(args) + [None] * (len(self.names_in) - len(args)))]

    def _run(self, values: list) -> list:
        buf, run, ins, outs, _ = self._buffer()
        for name, a, default, v in zip(self.names_in, ins, self.defaults, values):
            if v is None:
                a.fill(default)
            else:
                v = np.ravel(np.asarray(v, float))
                if v.size not in (1, a.size):
                    raise ValueError(f"{self.f.name()}: input {name} has {v.size} values, not {a.size}")
                a[:] = v
        try:
            run()
        except SystemError as exc:  # Ctrl-C in a solve: CasADi stops it and leaves the
            if isinstance(exc.__cause__, KeyboardInterrupt):  # KeyboardInterrupt behind a SystemError
                raise KeyboardInterrupt from None
            raise
        return outs

    def stats(self) -> dict:
        """The statistics of this thread's last call (``Function.stats`` of its memory)."""
        return self.f.stats(self._buffer()[4])
