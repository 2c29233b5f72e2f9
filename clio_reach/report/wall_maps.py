"""Maps of targets on the wall: the front view (Y right, Z up, seen facing the wall) and a 3-D
view of the wall with one planned jump.

Front view (:func:`plot_wall`): underneath, the wall -- a height map as hillshade with its depth
h(Y, Z) [m] in colour, a plane as a flat shade; on it, one marker per (Y, Z) target of one mu:
reachable targets coloured by a column (winch energy by default), the others grey (or coloured
by their miss distance with ``misses=True``), those without a plan the replay confirms
("solver_failed", e.g. a plan that lands but breaks a clearance on the replay) also ringed,
excluded ones as dots; the reachable region's
outline (the boundary of the union of the grid cells of the reachable targets; with refined rows
of ``sweep --refine``, the refined frontier of :func:`clio_reach.sweeps.frontier.frontier_polylines`
instead, the refined targets themselves not drawn); the anchor(s) and p0.  Landing patches (rows
with ``patch_m`` > 0, :class:`~clio_reach.physics.targets.Patch`): a reachable patch is drawn as its
square (side ``patch_m``, in (Y, Z): the tangent plane's square seen facing the wall), coloured as
the markers are, with the replayed landing point in it (``land_y_m``, ``land_z_m``) as a black
dot.  Statuses other than "reachable" and "excluded" are drawn alike as "not reached", so the
map reads any status vocabulary of the store.
"""

from __future__ import annotations

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.colors import LightSource, Normalize

from ..errors import InputError
from .plot_data import COLOR_LABELS
from .plot_draw import _cmap, _norm
from ..sweeps.frontier import frontier_polylines, map_grid, split_refined
from .plot_outlines import reachable_outline
from .plot_style import _WALL_COLOR, COLUMN_WIDTH_IN, _figure, _styled

REACHED = "reachable"


def _wall_image(ax, wall, y_lim, z_lim):
    """Draw the wall under the targets; returns the depth image (or None for a plane)."""
    if getattr(wall, "kind", "") != "heightmap":
        ax.axhspan(z_lim[0], z_lim[1], color=_WALL_COLOR, zorder=0, lw=0)
        return None
    y, z, x = wall.y_m, wall.z_m, wall.x_m
    ls = LightSource(azdeg=315, altdeg=40)
    dy, dz = float(np.mean(np.diff(y))), float(np.mean(np.diff(z)))
    cmap = mpl.colormaps["copper"]
    norm = Normalize(float(x.min()), float(x.max()) if x.max() > x.min() else float(x.min()) + 1e-6)
    rgb = ls.shade(x.T, cmap=cmap, norm=norm, vert_exag=1.0, dx=dy, dy=dz, blend_mode="soft")
    im = ax.imshow(rgb, origin="lower", extent=(y[0] - dy / 2, y[-1] + dy / 2, z[0] - dz / 2, z[-1] + dz / 2),
                   aspect="equal", zorder=0, interpolation="bilinear")
    im.set_gid("wall:hillshade")
    sm = mpl.cm.ScalarMappable(norm=norm, cmap=cmap)
    return sm


def _outline(reach: pd.DataFrame, ys, zs) -> np.ndarray:
    """Boundary segments (k, 2, 2) [m] in (Y, Z) of the union of the reachable targets' cells."""
    pts = pd.DataFrame({"x_m": reach["z_m"].to_numpy(float), "y_m": reach["y_m"].to_numpy(float),
                        "status": REACHED})
    return reachable_outline(pts, zs, ys)


def _patches(ax, reach: pd.DataFrame, side: np.ndarray, vals: np.ndarray, cmap, norm):
    """The reachable landing patches as squares of side ``side`` [m] centred on their targets,
    coloured by ``vals``, and the replayed landing points in them; returns the squares' collection."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    y, z = reach["y_m"].to_numpy(float), reach["z_m"].to_numpy(float)
    squares = [Rectangle((yi - s / 2, zi - s / 2), s, s) for yi, zi, s in zip(y, z, side)]
    pc = PatchCollection(squares, cmap=cmap, norm=norm, edgecolors="0.15", linewidths=0.4, zorder=4,
                         label="reachable patch")
    pc.set_array(vals)
    pc.set_gid("reachable")
    ax.add_collection(pc)
    if {"land_y_m", "land_z_m"} <= set(reach.columns):
        ax.scatter(reach["land_y_m"], reach["land_z_m"], s=5.0, c="black", marker="o", zorder=4.5,
                   linewidths=0, label="replayed landing point").set_gid("landing")
    return pc


@_styled
def plot_wall(df: pd.DataFrame, scene, mu=None, color: str = "winch_energy_J", misses: bool = False,
              anchors=((0.0, 0.0, 0.0),), p0=None):
    """The front-view map of targets on a surface (module docstring)."""
    need = ("mu", "y_m", "z_m", "status")
    missing = [c for c in need if c not in df.columns]
    if missing or len(df) == 0:
        raise InputError("results", f"{len(df)} rows", "sweep rows with the columns " + ", ".join(need))
    if color not in df.columns or color not in COLOR_LABELS:
        raise InputError("--color", color, ", ".join(c for c in COLOR_LABELS if c in df.columns))
    mus = sorted({round(float(m), 6) for m in df["mu"]})
    if mu is None:
        mu = mus[0]
    if round(float(mu), 6) not in mus:
        raise InputError("--mu", mu, "one of " + ", ".join(f"{m:g}" for m in mus))
    rows = df[np.isclose(df["mu"].to_numpy(float), float(mu), atol=1e-6)]
    rows, refined = split_refined(rows)  # the markers are the grid's; the refined rows move the outline
    if p0 is None and "p0_m" in rows.columns:
        p0 = next((np.asarray(v, float) for v in rows["p0_m"] if v is not None), None)
    ys = np.unique(np.round(rows["y_m"].to_numpy(float), 6))
    zs = np.unique(np.round(rows["z_m"].to_numpy(float), 6))
    pad_y = float(np.diff(ys).min()) if ys.size > 1 else 0.5
    pad_z = float(np.diff(zs).min()) if zs.size > 1 else 0.5
    y_lim = (float(min(ys.min(), 0.0)) - pad_y, float(max(ys.max(), 0.0)) + pad_y)
    z_lim = (float(zs.min()) - pad_z, float(max(zs.max(), 0.0)) + pad_z)
    h_in = min(7.0, max(3.0, 2.6 * (z_lim[1] - z_lim[0]) / max(y_lim[1] - y_lim[0], 1e-9)))
    n_bars = 1 + (scene is not None and getattr(scene.wall, "kind", "") == "heightmap") + bool(misses)
    fig = _figure(COLUMN_WIDTH_IN + 0.8 * n_bars, h_in + 0.6)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_gid("wall_front")
    wall = scene.wall if scene is not None else None
    depth = _wall_image(ax, wall, y_lim, z_lim) if wall is not None else None
    status = rows["status"].astype(str)
    reach = rows[status == REACHED]
    excluded = rows[status == "excluded"]
    missed = rows[(status != REACHED) & (status != "excluded")]
    size = max(6.0, min(40.0, 900.0 / max(len(ys), len(zs)) ** 1.3))
    if len(excluded):
        ax.scatter(excluded["y_m"], excluded["z_m"], s=size * 0.4, c="0.8", marker=".", zorder=2,
                   label="excluded").set_gid("excluded")
    cmap = _cmap()
    if len(missed):
        miss_v = missed["miss_distance_m"].to_numpy(float) if "miss_distance_m" in missed else np.full(len(missed), np.nan)
        if misses and np.isfinite(miss_v).any():
            mn = _norm(miss_v, False)
            sc = ax.scatter(missed["y_m"], missed["z_m"], c=miss_v, cmap=mpl.colormaps["Reds"], norm=mn,
                            s=size, marker="s", zorder=3, linewidths=0.3, edgecolors="0.3",
                            label="not reached: miss distance")
            sc.set_gid("missed")
            fig.colorbar(sc, ax=ax, shrink=0.7, pad=0.01, label="miss distance [m]")
        else:
            ax.scatter(missed["y_m"], missed["z_m"], s=size * 0.7, c="0.45", marker="x", linewidths=0.6,
                       zorder=3, label="not reached").set_gid("missed")
    unverified = rows[status.isin(["solver_failed", "unverified"])]
    if len(unverified):  # no confirmed plan (e.g. one that lands but whose replay breaks a constraint)
        ax.scatter(unverified["y_m"], unverified["z_m"], s=size * 1.6, marker="D", facecolors="none",
                   edgecolors="black", linewidths=0.7, zorder=3.5,
                   label="solver failed: no plan the replay confirms").set_gid("unverified")
    if len(reach):
        vals = reach[color].to_numpy(float)
        norm = _norm(vals, False)
        side = reach["patch_m"].to_numpy(float) if "patch_m" in reach else np.zeros(len(reach))
        side = np.where(np.isfinite(side), side, 0.0)
        if np.any(side > 0):
            sc = _patches(ax, reach, side, vals, cmap, norm)
        else:
            sc = ax.scatter(reach["y_m"], reach["z_m"], c=vals, cmap=cmap, norm=norm, s=size, marker="o", zorder=4,
                            linewidths=0.3, edgecolors="0.15", label="reachable", plotnonfinite=True)
            sc.set_gid("reachable")
        fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.01, label=COLOR_LABELS[color])
        segs = (_outline(reach, ys, zs) if not len(refined) else
                frontier_polylines(map_grid(rows, surface=True), refined))  # (Y, Z): the map's (u, v)
        for k, s in enumerate(segs):
            ax.plot(s[:, 0], s[:, 1], color="white", lw=2.2, zorder=5, solid_capstyle="round")
            line, = ax.plot(s[:, 0], s[:, 1], color="black", lw=1.0, zorder=5.1,
                            label="reachable region" if k == 0 else None)
            line.set_gid("outline" if not len(refined) else "refined_outline")
    for i, a in enumerate(anchors):
        ax.plot(a[1], a[2], marker="^", ms=7, color="tab:red", mec="black", mew=0.6, zorder=6, ls="none",
                label="anchor" if i == 0 else None)[0].set_gid(f"anchor:{i}")
    if p0 is not None:
        ax.plot(p0[1], p0[2], marker="*", ms=10, color="gold", mec="black", mew=0.6, zorder=6, ls="none",
                label="lift-off p0")[0].set_gid("p0")
    if depth is not None:
        fig.colorbar(depth, ax=ax, shrink=0.6, pad=0.01, label="rock X = h(Y, Z) [m]")
    ax.set_xlim(*y_lim)
    ax.set_ylim(*z_lim)
    ax.set_aspect("equal")
    ax.set_xlabel("Y [m] (along the wall)")
    ax.set_ylabel("Z [m] (up)")
    n_r, n_all = len(reach), len(rows) - len(excluded)
    sides = rows["patch_m"].to_numpy(float) if "patch_m" in rows else np.zeros(0)
    kind = f"landing patches of side {np.nanmax(sides):g} m" if np.any(sides > 0) else "targets"
    ax.set_title(f"{kind} on the wall, seen facing it\nmu = {float(mu):g}: {n_r} of {n_all} reachable")
    fig.legend(loc="outside lower center", ncols=3, fontsize=6, frameon=False)
    return fig


@_styled
def plot_wall_3d(scene, replay_x, p0, target, anchors=((0.0, 0.0, 0.0),), title: str = ""):
    """3-D view of the wall (surface) with one replayed jump (``replay_x`` (n, >=3) positions [m])."""
    fig = _figure(COLUMN_WIDTH_IN + 1.0, 4.2)
    ax = fig.add_subplot(1, 1, 1, projection="3d", computed_zorder=False)
    ax.set_gid("wall_3d")
    path = np.asarray(replay_x, float)[:, 0:3]
    lo = np.minimum(path.min(axis=0), np.asarray(target)) - 1.0
    hi = np.maximum(path.max(axis=0), np.asarray(target)) + 1.0
    wall = scene.wall
    if getattr(wall, "kind", "") == "heightmap":
        iy = (wall.y_m >= lo[1] - 1) & (wall.y_m <= hi[1] + 1)
        iz = (wall.z_m >= lo[2] - 1) & (wall.z_m <= hi[2] + 1)
        Y, Z = np.meshgrid(wall.y_m[iy], wall.z_m[iz], indexing="ij")
        X = wall.x_m[np.ix_(iy, iz)]
    else:
        Y, Z = np.meshgrid(np.linspace(lo[1] - 1, hi[1] + 1, 30), np.linspace(lo[2] - 1, hi[2] + 1, 30), indexing="ij")
        from ..physics.targets import surface_front_x

        X = np.vectorize(lambda y, z: surface_front_x(wall, y, z))(Y, Z)
    ls = LightSource(azdeg=315, altdeg=40)
    rgb = ls.shade(X, cmap=mpl.colormaps["copper"], blend_mode="soft")
    surf = ax.plot_surface(X, Y, Z, facecolors=rgb, rstride=1, cstride=1, linewidth=0, antialiased=False,
                           shade=False, alpha=0.85, zorder=1)
    surf.set_gid("wall:surface")
    ax.plot(path[:, 0], path[:, 1], path[:, 2], color="tab:blue", lw=1.4, label="replayed jump",
            zorder=3)[0].set_gid("path")
    ax.plot([p0[0]], [p0[1]], [p0[2]], marker="*", ms=9, color="gold", mec="black", ls="none", label="p0", zorder=4)
    ax.plot([target[0]], [target[1]], [target[2]], marker="o", ms=6, color="tab:green", mec="black", ls="none",
            label="target", zorder=4)
    for i, a in enumerate(anchors):
        ax.plot([a[0]], [a[1]], [a[2]], marker="^", ms=7, color="tab:red", mec="black", ls="none", zorder=4,
                label="anchor" if i == 0 else None)
        ax.plot([a[0], p0[0]], [a[1], p0[1]], [a[2], p0[2]], color="0.4", lw=0.6, ls="--", zorder=2)
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_zlabel("Z [m]")
    ax.view_init(elev=12, azim=25)  # from free space (+X), Y to the right as in the front view
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(3))
    ax.set_box_aspect((max(hi[0] - lo[0], 1.0), hi[1] - lo[1] + 2, hi[2] - lo[2] + 2))
    ax.set_title(title or "one planned jump on the wall (replay)")
    ax.legend(loc="upper left", fontsize=6)
    return fig


def pick_row(df: pd.DataFrame, mu=None, target_yz=None) -> pd.Series:
    """A reachable row to draw in 3-D: the one nearest ``target_yz`` (Y, Z) [m], else the
    reachable target of median winch energy."""
    rows = df[df["status"].astype(str) == REACHED]
    if mu is not None:
        rows = rows[np.isclose(rows["mu"].to_numpy(float), float(mu), atol=1e-6)]
    if len(rows) == 0:
        raise InputError("results", "no reachable row", "a sweep with at least one reachable target")
    if target_yz is not None:
        d = np.hypot(rows["y_m"] - target_yz[0], rows["z_m"] - target_yz[1])
        return rows.iloc[int(np.argmin(d.to_numpy()))]
    e = rows["winch_energy_J"].to_numpy(float)
    return rows.iloc[int(np.argsort(e)[len(e) // 2])]
