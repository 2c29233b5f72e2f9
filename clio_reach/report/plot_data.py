"""Sweep rows prepared for a view: input checks, mu selection, the combination of the targets
that project onto one point (:func:`combine_points`), the lift-off frame and the grid's cells.
No drawing here (see :mod:`clio_reach.report.plots` for the conventions)."""

from __future__ import annotations


import numpy as np
import pandas as pd

from .. import status as _status
from ..errors import InputError
from .plot_style import _num
from ..physics.scene import Scene, lift_off_frame
from ..sweeps.frontier import grid_rows, split_refined
from ..keys import KEY_DECIMALS  # noqa: F401 - grid coordinates are matched after rounding to 1 um (the plots import it here)
from ..sweeps.summary import cell_edges as _cell_edges, grid_widths  # noqa: F401 - the grid's cells, shared with the summary


#: Statuses of a sweep row, best first (the order used to combine points in a view).
STATUSES = _status.STATUSES


NOT_REACHED = _status.NOT_REACHED


#: Columns a map can be coloured by, with their axis label (unit in brackets).
COLOR_LABELS = {
    "winch_energy_J": "winch energy [J]",
    "winch_motor_J": "winch motor energy [J]",
    "winch_brake_J": "winch brake energy [J]",
    "winch_effort": "winch effort ∫(Fr·l̇)² dt [W²·s]",
    "kf_J": "landing kinetic energy K(tf) [J]",
    "tf_s": "jump duration tf [s]",
    "fun_N": "normal push Fu,n [N]",
    "fut_N": "tangential push Fu,t [N]",
    "miss_distance_m": "miss distance [m]",
    "final_error_m": "replay landing error [m]",
    "min_clearance_m": "smallest clearance [m]",
    "solve_time_s": "solve time [s]",
    "iterations": "IPOPT iterations [-]",
    "attempts": "solve attempts [-]",
}


#: Aggregates over a projected axis: name -> (words for the title, function).
COMBINE = {
    "min": ("lowest", "min"),
    "max": ("highest", "max"),
    "median": ("median", "median"),
    "mean": ("mean", "mean"),
}


def _check_frame(df: pd.DataFrame, need=("mu", "x_m", "y_m", "z_m", "status")) -> None:
    if not isinstance(df, pd.DataFrame):
        raise InputError("results", type(df).__name__, "a pandas DataFrame of sweep rows")
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise InputError("results", f"columns {sorted(df.columns)}", "sweep rows with the columns " + ", ".join(need),
                         hint="missing " + ", ".join(missing))
    if len(df) == 0:
        raise InputError("results", "0 rows", "a dataset with at least one row")
    bad = sorted(set(df["status"].astype(str)) - set(STATUSES))
    if bad:
        raise InputError("status", bad[0], ", ".join(STATUSES))


def _check_color(df: pd.DataFrame, color: str) -> None:
    allowed = [c for c in COLOR_LABELS if c in df.columns]
    if color not in allowed:
        raise InputError("--color", color, ", ".join(allowed))


def _check_combine(combine: str) -> None:
    if combine not in COMBINE:
        raise InputError("--combine", combine, ", ".join(COMBINE))


def data_mus(df: pd.DataFrame) -> list:
    """The distinct friction coefficients of a dataset, ascending."""
    return sorted(float(m) for m in pd.unique(df["mu"].astype(float)))


def select_mu(df: pd.DataFrame, mu=None) -> tuple[pd.DataFrame, list]:
    """Rows of the requested mu (a number, a sequence, or None for all); returns (rows, mus).
    A mu is matched within 1e-9; one that is not in the data raises InputError.  The frontier's
    refined rows (``sweep --refine``, :mod:`clio_reach.sweeps.frontier`) are left out: the views
    show the grid's targets (the maps draw the refined frontier from :func:`refined_rows`)."""
    _check_frame(df)
    df = grid_rows(df)
    have = data_mus(df)
    if mu is None:
        return df, have
    wanted = [mu] if np.isscalar(mu) else list(mu)
    if not wanted:
        return df, have
    chosen = []
    for m in wanted:
        try:
            m = float(m)
        except (TypeError, ValueError):
            raise InputError("--mu", m, "numbers, one of " + ", ".join(f"{h:g}" for h in have)) from None
        hit = [h for h in have if abs(h - m) <= 1e-9]
        if not hit:
            raise InputError("--mu", m, "a friction coefficient of the dataset: " + ", ".join(f"{h:g}" for h in have))
        if hit[0] not in chosen:
            chosen.append(hit[0])
    chosen.sort()
    mask = np.zeros(len(df), bool)
    mu_col = df["mu"].astype(float).to_numpy()
    for m in chosen:
        mask |= np.abs(mu_col - m) <= 1e-9
    return df[mask], chosen


def refined_rows(df: pd.DataFrame, mu: float) -> pd.DataFrame:
    """The refined rows (``refine_level`` >= 1) of ``df`` at ``mu`` (within 1e-9)."""
    ref = split_refined(df)[1]
    return ref[np.abs(ref["mu"].astype(float).to_numpy() - float(mu)) <= 1e-9]


def combine_points(df: pd.DataFrame, keys=("x_m", "y_m"), color: str = "winch_energy_J",
                   combine: str = "min") -> pd.DataFrame:
    """Collapse the rows of a dataset onto the points of a view (see the module docstring).

    Returns one row per (mu, *keys) with the key coordinates (rounded to 1 um), ``status``
    (reachable if any row is, else the best status of the rows), ``n_rows``, ``n_reachable``
    and ``value``: the ``combine`` aggregate of ``color`` over the reachable rows (for
    ``miss_distance_m``: over the rows of the points not reached, :data:`NOT_REACHED`),
    NaN where there is none.
    """
    _check_frame(df, ("mu", *keys, "status"))
    _check_color(df, color)
    _check_combine(combine)
    rank = {s: i for i, s in enumerate(STATUSES)}
    d = pd.DataFrame({k: np.round(df[k].astype(float).to_numpy(), KEY_DECIMALS) for k in keys})
    d.insert(0, "mu", df["mu"].astype(float).to_numpy())
    status = df["status"].astype(str).to_numpy()
    d["_rank"] = [rank[s] for s in status]
    d["_reach"] = status == "reachable"
    valued = np.isin(status, NOT_REACHED) if color == "miss_distance_m" else status == "reachable"
    d["_value"] = np.where(valued, pd.to_numeric(df[color], errors="coerce").to_numpy(float), np.nan)
    g = d.groupby(["mu", *keys], sort=True)
    out = g.agg(_rank=("_rank", "min"), n_rows=("_rank", "size"), n_reachable=("_reach", "sum"),
                value=("_value", COMBINE[combine][1])).reset_index()
    out.insert(len(keys) + 1, "status", [STATUSES[i] for i in out.pop("_rank")])
    out["n_reachable"] = out["n_reachable"].astype(int)
    if color == "miss_distance_m":  # a reachable point is not coloured by the misses of its other targets
        out.loc[out["status"] == "reachable", "value"] = np.nan
    return out


def _as_vec(v):
    if v is None:
        return None
    try:
        a = np.asarray(v, float).reshape(-1)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (3,) and np.all(np.isfinite(a)) else None


def lift_off(df: pd.DataFrame, scene: Scene | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p0, n, t) of a dataset: p0 from ``p0_m`` (one lift-off point per dataset), n and t
    from the first row that stores them (a sweep mirrored about Y = 0 stores the same frame),
    else from the scene's lift-off frame at p0."""
    if "p0_m" not in df.columns:
        raise InputError("results", "no p0_m column", "sweep rows with the lift-off point p0_m")
    p0s = [v for v in (_as_vec(x) for x in df["p0_m"]) if v is not None]
    if not p0s:
        raise InputError("p0_m", "no value", "the lift-off point [X, Y, Z] in m")
    p0 = p0s[0]
    for p in p0s[1:]:
        if np.max(np.abs(p - p0)) > 1e-9:
            raise InputError("p0_m", [float(c) for c in p], f"one lift-off point per dataset (first row: {list(map(float, p0))})")
    n = t = None
    if "normal" in df.columns and "tangent" in df.columns:
        for nv, tv in zip(df["normal"], df["tangent"]):
            n, t = _as_vec(nv), _as_vec(tv)
            if n is not None and t is not None:
                break
            n = t = None
    if n is None:
        fr = lift_off_frame(scene or Scene(), p0)
        n, t = np.asarray(fr.normal, float), np.asarray(fr.tangent, float)
    return p0, n, t


def _range_text(values, unit="m") -> str:
    v = np.unique(np.round(np.asarray(values, float), KEY_DECIMALS))
    if len(v) == 1:
        return f"{_num(v[0])} {unit}"
    return f"{_num(v.min())}…{_num(v.max())} {unit}, {len(v)} levels"


def z_bands(z_values, bands: int | None = None) -> list:
    """Split the distinct Z levels into ``bands`` groups of consecutive levels (as equal in
    size as possible; default min(levels, 6)), highest first; returns lists of levels."""
    levels = np.unique(np.round(np.asarray(z_values, float), KEY_DECIMALS))[::-1]
    if bands is None:
        bands = min(len(levels), 6)
    if not isinstance(bands, (int, np.integer)) or bands < 1:
        raise InputError("--bands", bands, f"a whole number from 1 to {len(levels)}")
    bands = min(int(bands), len(levels))
    return [list(map(float, g)) for g in np.array_split(levels, bands)]
