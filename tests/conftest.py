"""Shared fixtures: the paper's facts (tests/data/paper-facts.toml) and small configs."""

from __future__ import annotations

import os
import signal
import tomllib
from contextlib import contextmanager
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the paper's facts, shipped with the tests (a copy of ../shared/reference/paper-facts.toml,
# whose header names the source), so that no test skips on a clone outside this workspace
FACTS_PATH = ROOT / "tests" / "data" / "paper-facts.toml"

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(autouse=True, scope="session")
def _own_nlp_cache(tmp_path_factory):
    """The tests' own cache of compiled NLPs (clio_reach.jump.compiled), not the user's: a
    library in the cache serves every run of its NLP, so a test of the interpreted path must
    not find one there, and no test writes into the user's cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("CLIO_REACH_CACHE", str(tmp_path_factory.mktemp("nlp-cache")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def facts():
    return tomllib.loads(FACTS_PATH.read_text())


SMALL_SWEEP = """
name = "small"
[ocp]
n_intervals = 30
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
[sweep.grid]
x_m = [0.754, 1.508]
y_m = {{ start = 0.0, stop = 2.0, step = 0.5 }}
z_m = [-14.0, -18.0]
{extra}
"""


@pytest.fixture
def small_config(tmp_path):
    def make(extra: str = "", name="small.toml"):
        p = tmp_path / name
        p.write_text(SMALL_SWEEP.format(extra=extra))
        return p
    return make


@contextmanager
def alarm(seconds: int, what: str):
    """Fail (TimeoutError) instead of hanging the suite when a test runs past ``seconds``."""
    def expired(signum, frame):
        raise TimeoutError(f"{what}: a test ran for more than {seconds} s")

    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
