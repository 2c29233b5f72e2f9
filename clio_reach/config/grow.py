"""``[sweep.grow]``: growing the grid after the sweep until the reachable region closes, parsed
and checked here (:class:`GrowSettings`, :func:`parse_grow`); the growing itself is
:mod:`clio_reach.sweeps.grow`'s.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError
from .values import MAX_COORD_M, _check_keys, _coord

GROW_KEYS = ("enabled", "x_m", "y_m", "z_m", "max_layers")
DEFAULT_MAX_LAYERS = 10
MAX_LAYERS = 1000


@dataclass(frozen=True)
class GrowSettings:
    """``[sweep.grow]``: grow the grid after the sweep (``enabled``); the largest extent [m] of
    each axis, ``(lowest, highest)`` (None: unbounded but for the wall and the anchor); at most
    ``max_layers`` grid lines added to each face."""

    enabled: bool = True
    x_m: tuple | None = None
    y_m: tuple | None = None
    z_m: tuple | None = None
    max_layers: int = DEFAULT_MAX_LAYERS


def parse_grow(value) -> GrowSettings | None:
    """``sweep.grow``: true / false, or a table of :data:`GROW_KEYS` (growing unless
    ``enabled = false``); None when absent."""
    if value is None:
        return None
    if isinstance(value, bool):
        return GrowSettings(enabled=value)
    if not isinstance(value, dict):
        raise InputError("sweep.grow", value, "true, false or a table [sweep.grow] with " + ", ".join(GROW_KEYS))
    _check_keys("sweep.grow.", value, GROW_KEYS)
    enabled = value.get("enabled", True)
    if not isinstance(enabled, bool):
        raise InputError("sweep.grow.enabled", enabled, "true or false")
    bounds = {}
    for k in ("x_m", "y_m", "z_m"):
        b = value.get(k)
        if b is None:
            bounds[k] = None
            continue
        if not isinstance(b, list) or len(b) != 2:
            raise InputError(f"sweep.grow.{k}", b, f"[lowest, highest], two coordinates within +-{MAX_COORD_M:g} [m]")
        lo, hi = (_coord(f"sweep.grow.{k}[{i}]", v) for i, v in enumerate(b))
        if lo > hi:
            raise InputError(f"sweep.grow.{k}", b, "[lowest, highest] with lowest <= highest [m]")
        bounds[k] = (lo, hi)
    layers = value.get("max_layers", DEFAULT_MAX_LAYERS)
    if isinstance(layers, bool) or not isinstance(layers, int) or not 1 <= layers <= MAX_LAYERS:
        raise InputError("sweep.grow.max_layers", layers, f"an integer from 1 to {MAX_LAYERS}")
    return GrowSettings(enabled=enabled, max_layers=layers, **bounds)
