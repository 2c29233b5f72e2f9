"""The buffered call of a CasADi function (clio_reach.jump.buffered): the numbers, errors and
statistics of a normal call, one buffer per thread, Ctrl-C raised."""

from __future__ import annotations

import os
import signal
import threading
import time

import casadi as ca
import numpy as np
import pytest

from clio_reach.jump.buffered import BufferedCall

QUIET = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}


def _nlp():
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 2)
    f = (x[0] - p[0]) ** 4 + ca.sumsqr(x[1:] - p[1]) + x[0] * x[1]
    return {"x": x, "p": p, "f": f, "g": ca.vertcat(x[0] + x[1] + x[2], x[0] ** 2 - x[2])}


CASES = [
    dict(x0=[1, 1, 1], p=[2, -1], lbx=[-5, -5, -5], ubx=[5, 5, 5], lbg=[-1, -10], ubg=[1, 10]),
    dict(x0=[4, -3, 0.5], p=[-1, 3], lbg=[0, 0], ubg=[0, 0]),   # lbx, ubx: the defaults (+-inf)
    dict(x0=[0, 0, 0], p=[0.5, 0.5], lbx=0, ubx=[1, 2, 3], lbg=[-2, -np.inf], ubg=[2, 1]),
]


def _same(res, ref):
    for k, v in ref.items():
        np.testing.assert_array_equal(res[k], np.asarray(v).ravel(), err_msg=k)


def test_numbers_and_stats_as_a_normal_call():
    s = ca.nlpsol("s", "ipopt", _nlp(), QUIET)
    call = BufferedCall(s)
    for case in CASES + CASES[::-1]:
        ref = s(**case)
        ref_stats = s.stats()
        other = CASES[0] if case is not CASES[0] else CASES[1]
        res = call(**case)
        s(**other)  # a normal call in between: the buffer's statistics are still its own
        st = call.stats()
        _same(res, ref)
        assert st["iter_count"] == ref_stats["iter_count"]
        assert st["return_status"] == ref_stats["return_status"]
        assert st["success"] == ref_stats["success"]
    iters = set()
    for case in CASES:
        call(**case)
        iters.add(call.stats()["iter_count"])
    assert len(iters) > 1  # the cases take different iterations: stale statistics would show


def test_errors_as_a_normal_call():
    s = ca.nlpsol("s", "ipopt", _nlp(), QUIET)
    call = BufferedCall(s)
    bad = dict(CASES[0], lbx=[3, 0, 0], ubx=[1, 5, 5])  # lbx > ubx
    with pytest.raises(RuntimeError):
        s(**bad)
    with pytest.raises(RuntimeError):
        call(**bad)
    with pytest.raises(TypeError, match="no input named"):
        call(x0=[0, 0, 0], lbz=[0, 0, 0])
    with pytest.raises(ValueError, match="has 2 values, not 3"):
        call(x0=[0, 0])
    _same(call(**CASES[0]), s(**CASES[0]))  # still usable after the errors


def test_one_buffer_per_thread():
    s = ca.nlpsol("s", "ipopt", _nlp(), QUIET)
    refs = []
    for case in CASES:
        r = s(**case)
        refs.append(({k: np.asarray(v).ravel() for k, v in r.items()}, s.stats()["iter_count"]))
    call = BufferedCall(s)
    errors = []

    def work(i):
        try:
            for _ in range(30):
                res = call(**CASES[i])
                st = call.stats()
                for k, v in refs[i][0].items():
                    np.testing.assert_array_equal(res[k], v)
                assert st["iter_count"] == refs[i][1]
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(CASES))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors


def test_ctrl_c_raises_keyboard_interrupt():
    # an NLP that does not converge for minutes (a tolerance it cannot meet); max_wall_time
    # ends it if Ctrl-C did not
    n = 2000
    x = ca.SX.sym("x", n)
    f = ca.sum1(100 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2)
    s = ca.nlpsol("s", "ipopt", {"x": x, "f": f},
                  {**QUIET, "ipopt.tol": 1e-300, "ipopt.acceptable_iter": 0, "ipopt.max_iter": 10 ** 8,
                   "ipopt.max_wall_time": 120.0, "ipopt.hessian_approximation": "limited-memory"})
    call = BufferedCall(s)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    t0 = time.perf_counter()
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            call(x0=np.full(n, -1.2))
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, old)
    assert time.perf_counter() - t0 < 100.0  # stopped, not ended by max_wall_time


def test_positional_gives_the_nonzeros_of_each_output():
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p")
    f = ca.Function("f", [x, p], [ca.triu(ca.hessian(x[0] ** 2 * x[1] + p * x[2] ** 3, x)[0]), ca.vertcat(x, p)])
    call = BufferedCall(f)
    args = ([0.5, -2.0, 3.0], 1.5)
    for got, ref in zip(call.positional(*args), f(*args)):
        np.testing.assert_array_equal(got, np.asarray(ref.nonzeros()))
    assert len(call.positional(*args)[0]) == f.sparsity_out(0).nnz() < 9  # a sparse triangle
    np.testing.assert_array_equal(call.positional([0.5, -2.0, 3.0])[1], [0.5, -2.0, 3.0, 0.0])  # p: its default
    with pytest.raises(TypeError):
        call.positional(1, 2, 3)
