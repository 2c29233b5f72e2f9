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
from .plot_draw import _cmap, _norm, legend_ncols
from ..sweeps.frontier import frontier_polylines, is_surface, map_grid, split_refined
from ..sweeps.grid_edges import touched_faces
from ..keys import KEY_DECIMALS, key_round
from .plot_outlines import reachable_outline
from .plot_style import _WALL_COLOR, COLUMN_WIDTH_IN, _figure, _styled

REACHED = "reachable"
#: the rock's relief in greys, the misses in reds, the reachable targets in viridis: three hues
ROCK_CMAP = mpl.colors.LinearSegmentedColormap.from_list(
    "rock", mpl.colormaps["Greys"](np.linspace(0.45, 0.08, 256)))   # light greys: dark markers stay legible
MISS_CMAP = mpl.colormaps["Reds"]
CUT_COLOR = "tab:orange"   # the outline where the grid cuts the region off (as the top-view maps)


def _wall_image(ax, wall, y_lim, z_lim):
    """Draw the wall under the targets in greys (a hue of its own: the targets' colours stay
    readable on it); returns the depth's mappable (or None for a plane)."""
    if getattr(wall, "kind", "") != "heightmap":
        ax.axhspan(z_lim[0], z_lim[1], color=_WALL_COLOR, zorder=0, lw=0)
        return None
    y, z, x = wall.y_m, wall.z_m, wall.x_m
    ls = LightSource(azdeg=315, altdeg=40)
    dy, dz = float(np.mean(np.diff(y))), float(np.mean(np.diff(z)))
    cmap = ROCK_CMAP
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


def _wall_rows(df: pd.DataFrame, mu, color: str):
    """(rows of one mu, refined rows, mu, note): the grid rows a front view shows.  A box grid of
    several X layers is not a map of targets on the wall: its layer nearest the wall is shown,
    and ``note`` says so."""
    need = ("mu", "y_m", "z_m", "status")
    missing = [c for c in need if c not in df.columns]
    if missing or len(df) == 0:
        raise InputError("results", f"{len(df)} rows", "sweep rows with the columns " + ", ".join(need))
    if color not in df.columns or color not in COLOR_LABELS:
        raise InputError("--color", color, ", ".join(c for c in COLOR_LABELS if c in df.columns))
    mus = sorted({key_round(m) for m in df["mu"]})
    if mu is None:
        mu = mus[0]
    if key_round(mu) not in mus:
        raise InputError("--mu", mu, "one of " + ", ".join(f"{m:g}" for m in mus))
    rows = df[np.isclose(df["mu"].to_numpy(float), float(mu), atol=1e-6)]
    rows, refined = split_refined(rows)  # the markers are the grid's; the refined rows move the outline
    note = ""
    if "x_m" in rows.columns and not is_surface(rows):
        xs = np.unique(np.round(rows["x_m"].to_numpy(float), KEY_DECIMALS))
        rows = rows[np.isclose(rows["x_m"].to_numpy(float), xs[0], atol=1e-6)]
        refined = refined.iloc[0:0]
        note = f"X = {xs[0]:g} m only: the layer nearest the wall, of {len(xs)}"
    return rows, refined, float(mu), note


def _cut_faces(rows: pd.DataFrame, ys, zs) -> list:
    """The (Y, Z) outline segments [m] on the faces of the grid that reachable targets touch and
    beyond which the grid could grow (:func:`clio_reach.sweeps.grid_edges.touched_faces`): the
    region goes on there."""
    faces = [f for fs in touched_faces(rows).values() for f in fs if f.extendable and f.name[0] in "yz"]
    segs = []
    dy = float(np.diff(ys).min()) / 2 if ys.size > 1 else 0.25
    dz = float(np.diff(zs).min()) / 2 if zs.size > 1 else 0.25
    reach = rows[rows["status"].astype(str) == REACHED]
    for f in faces:
        on = reach[np.isclose(reach[f.name[0] + "_m"].to_numpy(float), f.at_m, atol=1e-6)]
        off = dy if f.name[0] == "y" else dz
        at = f.at_m + (off if f.name.endswith("max") else -off)
        for _, r in on.iterrows():
            if f.name[0] == "y":
                segs.append(np.array([[at, r["z_m"] - dz], [at, r["z_m"] + dz]]))
            else:
                segs.append(np.array([[r["y_m"] - dy, at], [r["y_m"] + dy, at]]))
    return segs


def _draw_targets(ax, rows: pd.DataFrame, color: str, misses: bool, size: float) -> tuple:
    """The markers of the targets: excluded dots, misses (grey crosses or reds by their miss
    distance), rings on those without a confirmed plan, reachable ones (or patches) coloured by
    ``color``.  Returns (reachable rows, their mappable or None, the misses' mappable or None)."""
    status = rows["status"].astype(str)
    reach = rows[status == REACHED]
    excluded = rows[status == "excluded"]
    missed = rows[(status != REACHED) & (status != "excluded")]
    if len(excluded):
        ax.scatter(excluded["y_m"], excluded["z_m"], s=size * 0.4, c="0.8", marker=".", zorder=2,
                   label="excluded").set_gid("excluded")
    miss_sc = None
    if len(missed):
        miss_v = missed["miss_distance_m"].to_numpy(float) if "miss_distance_m" in missed else np.full(len(missed), np.nan)
        if misses and np.isfinite(miss_v).any():
            miss_sc = ax.scatter(missed["y_m"], missed["z_m"], c=miss_v, cmap=MISS_CMAP, norm=_norm(miss_v, False),
                                 s=size, marker="s", zorder=3, linewidths=0.3, edgecolors="0.3",
                                 label="not reached: miss distance")
            miss_sc.set_gid("missed")
        else:
            ax.scatter(missed["y_m"], missed["z_m"], s=size * 0.7, c="0.3", marker="x", linewidths=0.6,
                       zorder=3, label="not reached").set_gid("missed")
    unverified = rows[status.isin(["solver_failed", "unverified"])]
    if len(unverified):  # no confirmed plan (e.g. one that lands but whose replay breaks a constraint)
        ax.scatter(unverified["y_m"], unverified["z_m"], s=size * 1.6, marker="D", facecolors="none",
                   edgecolors="black", linewidths=0.7, zorder=3.5,
                   label="solver failed (no confirmed plan)").set_gid("unverified")
    sc = None
    if len(reach):
        vals = reach[color].to_numpy(float)
        norm = _norm(vals, False)
        side = reach["patch_m"].to_numpy(float) if "patch_m" in reach else np.zeros(len(reach))
        side = np.where(np.isfinite(side), side, 0.0)
        if np.any(side > 0):
            sc = _patches(ax, reach, side, vals, _cmap(), norm)
        else:
            sc = ax.scatter(reach["y_m"], reach["z_m"], c=vals, cmap=_cmap(), norm=norm, s=size, marker="o", zorder=4,
                            linewidths=0.3, edgecolors="0.15", label="reachable", plotnonfinite=True)
            sc.set_gid("reachable")
    return reach, sc, miss_sc


def _draw_outline(ax, rows, reach, refined, ys, zs) -> None:
    """The reachable region's outline (black on white), and in orange where the grid cuts it off."""
    segs = (_outline(reach, ys, zs) if not len(refined) else
            frontier_polylines(map_grid(rows, surface=True), refined))  # (Y, Z): the map's (u, v)
    for k, s in enumerate(segs):
        ax.plot(s[:, 0], s[:, 1], color="white", lw=2.2, zorder=5, solid_capstyle="round")
        line, = ax.plot(s[:, 0], s[:, 1], color="black", lw=1.0, zorder=5.1,
                        label="reachable region" if k == 0 else None)
        line.set_gid("outline" if not len(refined) else "refined_outline")
    for k, s in enumerate(_cut_faces(rows, ys, zs)):
        line, = ax.plot(s[:, 0], s[:, 1], color=CUT_COLOR, lw=2.0, zorder=5.2, solid_capstyle="butt",
                        label="cut off by the grid (goes on)" if k == 0 else None)
        line.set_gid("grid_cut")


@_styled
def plot_wall(df: pd.DataFrame, scene, mu=None, color: str = "winch_energy_J", misses: bool = False,
              anchors=((0.0, 0.0, 0.0),), p0=None):
    """The front-view map of targets on a surface (module docstring); returns a Figure
    (``clio_reach.plot_wall``; ``clio-reach plot wall`` draws the same)."""
    rows, refined, mu, note = _wall_rows(df, mu, color)
    if p0 is None and "p0_m" in rows.columns:
        p0 = next((np.asarray(v, float) for v in rows["p0_m"] if v is not None), None)
    ys = np.unique(np.round(rows["y_m"].to_numpy(float), KEY_DECIMALS))
    zs = np.unique(np.round(rows["z_m"].to_numpy(float), KEY_DECIMALS))
    pad_y = float(np.diff(ys).min()) if ys.size > 1 else 0.5
    pad_z = float(np.diff(zs).min()) if zs.size > 1 else 0.5
    a = np.asarray(anchors, float).reshape(-1, 3)
    y_lim = (float(min(ys.min(), a[:, 1].min())) - pad_y, float(max(ys.max(), a[:, 1].max())) + pad_y)
    z_lim = (float(zs.min()) - pad_z, float(max(zs.max(), a[:, 2].max())) + pad_z)
    h_in = min(5.0, max(2.4, (COLUMN_WIDTH_IN - 0.6) * (z_lim[1] - z_lim[0]) / max(y_lim[1] - y_lim[0], 1e-9)))
    wall = scene.wall if scene is not None else None
    n_bars = 1 + (getattr(wall, "kind", "") == "heightmap") + bool(misses)
    fig = _figure(COLUMN_WIDTH_IN, h_in + 0.9 + 0.45 * n_bars)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_gid("wall_front")
    depth = _wall_image(ax, wall, y_lim, z_lim) if wall is not None else None
    size = max(6.0, min(40.0, 900.0 / max(len(ys), len(zs)) ** 1.3))
    reach, sc, miss_sc = _draw_targets(ax, rows, color, misses, size)
    if len(reach):
        _draw_outline(ax, rows, reach, refined, ys, zs)
    (anc,) = ax.plot(a[:, 1], a[:, 2], marker="*", ms=8, color="black", zorder=6, ls="none", clip_on=False,
                     label="anchor" if len(a) == 1 else f"{len(a)} anchors")
    anc.set_gid("anchor")
    if p0 is not None:  # an open ring: the target under it stays visible
        ax.plot(p0[1], p0[2], marker="o", ms=9, mfc="none", mec="darkgreen", mew=1.4, zorder=6, ls="none",
                label="lift-off point p0")[0].set_gid("p0")
    # the colour bars under the map, one above the other, all as wide (the last added is nearest
    # the map: the targets' colours first, the rock's last)
    for mappable, label in ((depth, "rock relief X = h(Y, Z) [m]"), (miss_sc, "miss distance of the best plan [m]"),
                            (sc, COLOR_LABELS[color])):
        if mappable is not None:
            cb = fig.colorbar(mappable, ax=ax, location="bottom", shrink=0.9, aspect=40, pad=0.01, label=label)
            cb.ax.tick_params(length=2, labelsize=6)
            cb.ax.set_gid("colorbar")
    ax.set_xlim(*y_lim)
    ax.set_ylim(*z_lim)
    ax.set_aspect("equal")
    ax.set_xlabel("Y [m] (along the wall)")
    ax.set_ylabel("Z [m] (up)")
    n_r, n_all = len(reach), int((rows["status"].astype(str) != "excluded").sum())
    sides = rows["patch_m"].to_numpy(float) if "patch_m" in rows else np.zeros(0)
    kind = f"landing patches of side {np.nanmax(sides):g} m" if np.any(sides > 0) else "targets"
    ax.set_title(f"{kind} on the wall, seen facing it\nμ = {mu:g}: {n_r} of {n_all} reachable"
                 + (f"\n{note}" if note else ""), fontsize=7)
    hs, ls = ax.get_legend_handles_labels()
    fig.legend(hs, ls, loc="outside lower center", ncols=legend_ncols(ls, COLUMN_WIDTH_IN), fontsize=6,
               frameon=False)
    return fig


@_styled
def plot_wall_3d(scene, replay_x, p0, target, anchors=((0.0, 0.0, 0.0),), title: str = ""):
    """3-D view of the wall (surface) with one replayed jump (``replay_x`` (n, >=3) positions [m]):
    the rock in greys, the path, p0, the target and every anchor with its rope at lift-off; the
    legend under the axes, plain ticks (:func:`clio_reach.report.plot_jump.frame_3d`)."""
    from .plot_jump import frame_3d

    fig = _figure(COLUMN_WIDTH_IN, 4.4)
    ax = fig.add_subplot(1, 1, 1, projection="3d", computed_zorder=False)
    ax.set_gid("wall_3d")
    path = np.asarray(replay_x, float)[:, 0:3]
    a = np.asarray(anchors, float).reshape(-1, 3)
    pts = np.vstack([path, np.asarray(target, float)[None], np.asarray(p0, float)[None], a])
    lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    wall = scene.wall
    if getattr(wall, "kind", "") == "heightmap":
        iy = (wall.y_m >= lo[1]) & (wall.y_m <= hi[1])
        iz = (wall.z_m >= lo[2]) & (wall.z_m <= hi[2])
        Y, Z = np.meshgrid(wall.y_m[iy], wall.z_m[iz], indexing="ij")
        X = wall.x_m[np.ix_(iy, iz)]
    else:
        Y, Z = np.meshgrid(np.linspace(lo[1], hi[1], 30), np.linspace(lo[2], hi[2], 30), indexing="ij")
        from ..physics.targets import surface_front_x

        X = np.vectorize(lambda y, z: surface_front_x(wall, y, z))(Y, Z)
    lo[0], hi[0] = min(lo[0], float(X.min())), max(hi[0], float(X.max()))
    ls = LightSource(azdeg=315, altdeg=40)
    rgb = ls.shade(X, cmap=ROCK_CMAP, blend_mode="soft")
    surf = ax.plot_surface(X, Y, Z, facecolors=rgb, rstride=1, cstride=1, linewidth=0, antialiased=False,
                           shade=False, alpha=0.85, zorder=1)
    surf.set_gid("wall:surface")
    handles = [ax.plot(path[:, 0], path[:, 1], path[:, 2], color="tab:blue", lw=1.4, label="replayed jump",
                       zorder=3)[0]]
    handles[0].set_gid("path")
    handles.append(ax.plot([p0[0]], [p0[1]], [p0[2]], marker="o", ms=6, mfc="limegreen", mec="darkgreen", ls="none",
                           label="lift-off point p0", zorder=4)[0])
    handles.append(ax.plot([target[0]], [target[1]], [target[2]], marker="o", ms=5, mfc="red", mec="darkred",
                           ls="none", label="target", zorder=4)[0])
    (anc,) = ax.plot(a[:, 0], a[:, 1], a[:, 2], marker="*", ms=8, color="black", ls="none", zorder=4,
                     label="anchor" if len(a) == 1 else f"{len(a)} anchors")
    anc.set_gid("anchor")
    handles.append(anc)
    for k, ak in enumerate(a):
        (rope,) = ax.plot([ak[0], p0[0]], [ak[1], p0[1]], [ak[2], p0[2]], color="0.3", lw=0.6, ls="--", zorder=2,
                          label="rope at lift-off" if len(a) == 1 else "ropes at lift-off")
    handles.append(rope)
    frame_3d(ax, lo, hi, elev=12.0, azim=25.0)  # from free space (+X), Y to the right as in the front view
    ax.set_title(title or "one planned jump on the wall (replay)", fontsize=7)
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=6, frameon=False)
    return fig


def pick_row(df: pd.DataFrame, mu=None, target=None) -> pd.Series:
    """A reachable row to draw in 3-D: the one nearest the point ``target`` (X, Y, Z) [m], else
    the reachable target of median winch energy."""
    rows = df[df["status"].astype(str) == REACHED]
    if mu is not None:
        rows = rows[np.isclose(rows["mu"].to_numpy(float), float(mu), atol=1e-6)]
    if len(rows) == 0:
        raise InputError("results", "no reachable row", "a sweep with at least one reachable target")
    if target is not None:
        t = np.asarray(target, float)
        d = np.linalg.norm(rows[["x_m", "y_m", "z_m"]].to_numpy(float) - t, axis=1)
        return rows.iloc[int(np.argmin(d))]
    e = rows["winch_energy_J"].to_numpy(float)
    return rows.iloc[int(np.argsort(e)[len(e) // 2])]
