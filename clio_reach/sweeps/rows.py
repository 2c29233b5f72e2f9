"""The rows of a sweep's dataset checked and converted to the column types of its schema
(:data:`~clio_reach.sweeps.dataset.COLUMNS`) before they are stored (:func:`clean_row`): a
ValueError names the row and the column.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import pandas as pd

from .. import __version__
from .dataset import _B, _F, _I, _L, _LL, _S, COLUMN_NAMES, COLUMNS, KEY_COLUMNS, STATUSES, WARM_NAMES


def clean_row(i: int, row: dict, extra: str, config_hash: str) -> dict:
    """Row ``i`` of an append checked and converted: every column (missing ones None), the key
    columns finite, the status one of :data:`STATUSES`, the ``config_hash`` the store's
    (``config_hash``; filled in when missing), the versions filled in when missing; ``extra``:
    ``"error"`` (keys that are no columns are a ValueError) or ``"ignore"``."""
    if not isinstance(row, dict):
        raise ValueError(f"row {i}: must be a dict, got {type(row).__name__}")
    unknown = set(row) - set(COLUMN_NAMES) - set(WARM_NAMES)
    if unknown and extra == "error":
        raise ValueError(f"row {i}: unknown column(s) {sorted(unknown)}")
    clean = {}
    for name, coerce, as_is in _COERCE:
        v = row.get(name)
        if v is None or v is pd.NA:
            clean[name] = None
        elif type(v) is as_is:  # the common case (a float, int, str or bool): as it is
            clean[name] = v
        else:
            try:
                clean[name] = coerce(v)
            except (ValueError, TypeError) as exc:
                raise ValueError(f"row {i}: column {name}: {exc}") from None
    for name in WARM_NAMES:
        try:
            clean[name] = _coerce_list(row.get(name))
        except (ValueError, TypeError) as exc:
            raise ValueError(f"row {i}: column {name}: {exc}") from None
    for name in KEY_COLUMNS:
        v = clean[name]
        if v is None or not math.isfinite(v):
            raise ValueError(f"row {i}: column {name} must be a finite number, got {v!r}")
    if clean["status"] not in STATUSES:
        raise ValueError(f"row {i}: status must be one of {STATUSES}, got {clean['status']!r}")
    if clean["config_hash"] is None:
        clean["config_hash"] = config_hash
    elif clean["config_hash"] != config_hash:
        raise ValueError(f"row {i}: config_hash {clean['config_hash']!r} is not this "
                         f"store's {config_hash!r}")
    if clean["clio_reach_version"] is None:
        clean["clio_reach_version"] = __version__
    if clean["casadi_version"] is None:
        clean["casadi_version"] = _casadi_version()
    return clean


def _coerce_list(v):
    """A flat float64 array (pyarrow stores it as a list column without a Python list: 0.06 ms
    for 40 plans of 600 numbers, against 14 ms from lists), or None."""
    if type(v) is np.ndarray and v.dtype == np.float64 and v.ndim == 1:  # a plan's, as it is
        return v
    if v is None or v is pd.NA:
        return None
    if isinstance(v, (str, bytes)):
        raise ValueError(f"must be a list of numbers, got {v!r}")
    a = np.asarray(v, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"must be a flat list of numbers, got shape {a.shape}")
    return a


def _coerce_nested(v):
    """One list of numbers per rope (rows of equal length), or None."""
    if v is None or v is pd.NA:
        return None
    if isinstance(v, (str, bytes)):
        raise ValueError(f"must be a list of lists of numbers, got {v!r}")
    rows = [np.asarray(r, dtype=float) for r in v]
    if any(r.ndim != 1 for r in rows) or len({r.size for r in rows}) > 1:
        raise ValueError("must be a list of equally long lists of numbers (one per rope)")
    return rows


def _is_nan(v) -> bool:
    return isinstance(v, (float, np.floating)) and math.isnan(v)


def _to_float(v):
    if isinstance(v, (str, bytes)):
        raise ValueError(f"must be a number, got {v!r}")
    return float(v)


def _to_int(v):
    if _is_nan(v):
        return None
    if isinstance(v, (bool, np.bool_, numbers.Integral)):
        return int(v)
    if isinstance(v, (float, np.floating)) and float(v).is_integer():
        return int(v)
    raise ValueError(f"must be an integer, got {v!r}")


def _to_str(v):
    if _is_nan(v):
        return None
    if isinstance(v, str):
        return v
    raise ValueError(f"must be a string, got {v!r}")


def _to_bool(v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, numbers.Integral) and v in (0, 1):
        return bool(v)
    raise ValueError(f"must be a bool, got {v!r}")


_BY_TYPE = {_F: _to_float, _I: _to_int, _S: _to_str, _B: _to_bool, _L: _coerce_list, _LL: _coerce_nested}
# the Python type a value of each kind is stored as it is (what its coercion returns for it)
_AS_IS = {_to_float: float, _to_int: int, _to_str: str, _to_bool: bool}
_COERCE = [(name, _BY_TYPE[typ], _AS_IS.get(_BY_TYPE[typ]))  # every column has a kind
           for name, typ in COLUMNS]


def _casadi_version() -> str | None:
    global _CASADI_VERSION
    if _CASADI_VERSION is _UNSET:
        try:
            from importlib.metadata import PackageNotFoundError, version
            try:
                _CASADI_VERSION = version("casadi")
            except PackageNotFoundError:
                _CASADI_VERSION = None
        except Exception:  # pragma: no cover - importlib.metadata always present on 3.10+
            _CASADI_VERSION = None
    return _CASADI_VERSION


_UNSET = object()
_CASADI_VERSION = _UNSET
