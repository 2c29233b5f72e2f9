"""The reachable volume of one mu in 3-D: one voxel per reachable target (its grid cell,
:func:`clio_reach.report.plot_data.grid_widths`), coloured by the winch energy on a log scale, with the
wall, the anchor and p0.  Voxels on the tried grid's outer faces have orange edges: the region
goes on there (:mod:`clio_reach.sweeps.grid_edges`)."""

from __future__ import annotations

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from ..errors import InputError
from .plot_data import COLOR_LABELS, KEY_DECIMALS, _cell_edges, lift_off, select_mu
from .plot_draw import colorbar, log_colorbar_ticks
from .plot_jump import anchor_p0_3d, frame_3d
from .plot_style import COLUMN_WIDTH_IN, _figure, _styled

EDGE_RGBA = (1.0, 0.55, 0.1, 0.9)


def _edges(values):
    ce = _cell_edges(values)
    keys = sorted(ce)
    return keys, np.array([ce[k][0] for k in keys] + [ce[keys[-1]][1]])


def _explode(filled: np.ndarray, *edges, gap: float = 0.3):
    """(filled, X, Y, Z) for ``Axes3D.voxels`` with each voxel shrunk by ``gap`` of its cell
    (edges [m] of the cells along X, Y, Z): every other voxel of a twice finer array, the ones
    between empty."""
    big = np.zeros(tuple(2 * k - 1 for k in filled.shape), bool)
    big[::2, ::2, ::2] = filled
    coords = []
    for e in edges:
        e = np.asarray(e, float)
        g = 0.5 * gap * np.diff(e)
        c = np.empty(2 * (len(e) - 1))
        c[0::2], c[1::2] = e[:-1] + g, e[1:] - g
        coords.append(c)
    return (big, *np.meshgrid(*coords, indexing="ij"))


def _spread(values: np.ndarray, shape) -> np.ndarray:
    """Per-voxel ``values`` (nx, ny, nz, ...) on the exploded array of :func:`_explode`."""
    out = np.zeros(tuple(shape) + values.shape[3:], values.dtype)
    out[::2, ::2, ::2] = values
    return out


@_styled
def plot_volume(df: pd.DataFrame, mu=None, color: str = "winch_energy_J", anchors=((0.0, 0.0, 0.0),)) -> Figure:
    """Voxels of the reachable targets of one mu (see the module docstring), drawn apart (each
    shrunk in its cell, :func:`_explode`) so that the inner ones show between the outer ones;
    ``anchors``: every rope's anchor [m]."""
    rows, mus = select_mu(df, mu)
    if len(mus) != 1:
        raise InputError("--mu", ", ".join(f"{m:g}" for m in mus), "one friction coefficient for the volume")
    if color not in rows.columns:
        raise InputError("--color", color, "a column of the dataset")
    p0, _, _ = lift_off(rows)
    xk, xe = _edges(rows["x_m"].astype(float))
    yk, ye = _edges(rows["y_m"].astype(float))
    zk, ze = _edges(rows["z_m"].astype(float))
    ix, iy, iz = ({v: i for i, v in enumerate(k)} for k in (xk, yk, zk))
    filled = np.zeros((len(xk), len(yk), len(zk)), bool)
    value = np.full(filled.shape, np.nan)
    reach = rows[rows["status"].astype(str) == "reachable"]
    for x, y, z, v in zip(np.round(reach["x_m"].astype(float), KEY_DECIMALS),
                          np.round(reach["y_m"].astype(float), KEY_DECIMALS),
                          np.round(reach["z_m"].astype(float), KEY_DECIMALS),
                          pd.to_numeric(reach[color], errors="coerce")):
        i, j, k = ix[float(x)], iy[float(y)], iz[float(z)]
        filled[i, j, k] = True
        value[i, j, k] = v
    finite = value[np.isfinite(value)]
    log = finite.size > 0 and bool(np.all(finite > 0))
    norm = (LogNorm if log else Normalize)(*(float(finite.min()), float(finite.max())) if finite.size else (1, 10))
    cmap = mpl.colormaps["viridis"]
    colors = np.zeros(filled.shape + (4,))
    ok = filled & np.isfinite(value)
    colors[ok] = cmap(norm(value[ok]))
    colors[filled & ~np.isfinite(value)] = (0.5, 0.5, 0.5, 1.0)
    colors[..., 3] = np.where(filled, 0.85, 0.0)
    # voxels on an outer face where the grid could grow (not the wall side X min): orange
    on_edge = np.zeros_like(filled)
    on_edge[-1] = True
    if not (len(yk) and yk[0] == 0.0 and abs(p0[1]) < 1e-9):
        on_edge[:, 0] = True
    on_edge[:, -1] = True
    on_edge[:, :, 0] = True
    on_edge[:, :, -1] = True
    edge = filled & on_edge
    edgecolors = np.zeros(filled.shape + (4,))
    edgecolors[...] = (0.2, 0.2, 0.2, 0.15)
    edgecolors[edge] = EDGE_RGBA
    yr = ye[[j for j in range(len(yk)) if filled[:, j].any()] or [0]]
    y0, y1 = (float(yr.min()) - 0.5, float(yr.max()) + 0.75) if filled.any() else (ye[0], ye[-1])
    big, X, Y, Z = _explode(filled, xe, ye, ze)
    fig = _figure(COLUMN_WIDTH_IN, 4.6)
    ax = fig.add_subplot(projection="3d")
    ax.set_gid("volume")
    vox = ax.voxels(X, Y, Z, big, facecolors=_spread(colors, big.shape), edgecolors=_spread(edgecolors, big.shape),
                    linewidth=0.3)
    for p in vox.values():
        p.set_gid("voxel")
    yy, zz = np.meshgrid([y0, y1], [ze[0], max(ze[-1], 0.0)])
    wall = ax.plot_surface(np.zeros_like(yy), yy, zz, color="tab:blue", alpha=0.12, linewidth=0, shade=False)
    wall.set_gid("wall")
    anc, lo = anchor_p0_3d(ax, p0, ms=4.5, anchors_m=anchors)
    frame_3d(ax, np.array([min(xe[0], 0.0), y0, ze[0]]), np.array([xe[-1], y1, max(ze[-1], 0.0)]),
             elev=22.0, azim=-125.0, z_box_max=1.0)
    ax.set_title(f"μ = {mus[0]:g}: reachable volume, {int(filled.sum())} voxels (grid cells)\n"
                 f"orange edges: on the tried grid's edge ({int(edge.sum())}), the region goes on", fontsize=7)
    cb = colorbar(fig, mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax,
                  COLOR_LABELS.get(color, color) + (", log scale" if log else ""))
    if log:  # plain labels, as on the maps
        log_colorbar_ticks(cb, norm)
    fig.legend(handles=[anc, lo], loc="outside lower center", fontsize=6, frameon=False, ncols=2)
    return fig
