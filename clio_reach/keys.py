"""The rounding that names a target: every coordinate [m] and mu of a stored row, a grid line or
a midpoint is compared after rounding to KEY_DECIMALS = 6 decimals (1 um), so that 0.1 + 0.2
and 0.3 are the same target and -0.0 is 0.0.  One definition for the config
(distinct ``sweep.mu`` values, a study value's folder name), the store
(:func:`clio_reach.sweeps.dataset.target_key`, which also refuses non-finite keys), the workers,
growing and refining, the summaries, the plots and the CLI's options: here, beside
:mod:`clio_reach.status` and :mod:`clio_reach.errors`, since every layer imports it.  No
dependency: a worker imports it without pandas or pyarrow."""

from __future__ import annotations

KEY_DECIMALS = 6


def key_round(v) -> float:
    """``v`` rounded to KEY_DECIMALS, -0.0 made 0.0 (no check of finiteness)."""
    return round(float(v), KEY_DECIMALS) + 0.0
