"""The trajectory figure of one jump: the 3-D path with wall, every anchor, obstacles and
friction wedge, every rope's Fr_k(t) and length, and the error between the planned path and its
replay."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

from ..errors import InputError
from ..physics.model import RobotParams
from ..jump.plan_check import check_ropes, plan_controls_s
from ..jump.planner import dense_path_m, hermite_path
from .plot_style import COLUMN_WIDTH_IN, _PILLAR_COLOR, _figure, _num, _styled, _unit
from ..physics.scene import HalfCone, Scene


ROPE_COLORS = ["tab:blue", "tab:green", "tab:olive", "tab:cyan"]  # Fr_k of rope k
PLAN_KEYS = ("p0_m", "target_m", "normal", "tangent", "fun_N", "fut_N", "fr_N", "tf_s", "mu", "path_t_s", "path_m")


def _check_plan(plan) -> None:
    if not isinstance(plan, dict):
        raise InputError("plan", type(plan).__name__, "a plan dict (solve --json)")
    missing = [k for k in PLAN_KEYS if k not in plan]
    if missing:
        raise InputError("plan", "keys " + ", ".join(sorted(plan)), "a plan of solve --json with " + ", ".join(PLAN_KEYS),
                         hint="missing " + ", ".join(missing))
    if not (isinstance(plan["tf_s"], (int, float)) and math.isfinite(plan["tf_s"]) and plan["tf_s"] > 0):
        raise InputError("plan.tf_s", plan["tf_s"], "a positive jump duration [s]")
    if len(plan["fr_N"]) == 0 or len(plan["path_t_s"]) < 2:
        raise InputError("plan", f"{len(plan['fr_N'])} controls, {len(plan['path_t_s'])} path nodes",
                         "a plan with its controls fr_N and planned path")


def replay_for_plot(plan: dict, scene: Scene | None = None, params: RobotParams | None = None):
    """Replay of a plan (:func:`clio_reach.jump.simulate.replay_plan`) with the plan's own mass and
    thrust duration; the scene must be the plan's (one threshold per surface)."""
    from ..jump.simulate import replay_plan

    _check_plan(plan)
    params = params or RobotParams()
    params = replace(params, mass_kg=float(plan.get("mass_kg", params.mass_kg)),
                     tth_s=float(plan.get("tth_s", params.tth_s)))
    check_ropes(plan, params)
    thr = plan.get("thresholds_m")
    if scene is None:
        scene_r, thr = Scene(), None
    else:
        scene_r = scene
        if thr is not None and len(thr) != len(scene.surfaces):
            raise InputError("--config", f"a scene with {len(scene.surfaces)} surfaces",
                             f"the scene the plan was made in ({len(thr)} surfaces, one threshold each)")
    return replay_plan(plan, scene_r, params, thr), params


def validation_error(plan: dict, replay) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], e (n, 3) [m]): planned minus replayed position at the plan's node times up to
    the end of the replay.  The replay is interpolated with cubic Hermite splines on its own
    positions and velocities (dense RK45 samples), so the interpolation error is far below the
    error being shown."""
    from scipy.interpolate import CubicHermiteSpline

    t_plan = np.asarray(plan["path_t_s"], float)
    p_plan = np.asarray(plan["path_m"], float).reshape(-1, 3)
    t_rep = np.asarray(replay.t_s, float)
    x_rep = np.asarray(replay.x, float)
    keep = np.concatenate([[True], np.diff(t_rep) > 1e-12])
    t_rep, x_rep = t_rep[keep], x_rep[keep]
    spline = CubicHermiteSpline(t_rep, x_rep[:, 0:3], x_rep[:, 3:6], axis=0)
    inside = (t_plan >= t_rep[0]) & (t_plan <= t_rep[-1] + 1e-12)
    t = t_plan[inside]
    return t, p_plan[inside] - spline(np.minimum(t, t_rep[-1]))


Z_BOX_MAX = 1.5  # the 3-D box is at most this many times taller than wide (X and Y keep one scale)


def _set_box_3d(ax, lo, hi, z_box_max: float = Z_BOX_MAX) -> float:
    """Limits lo..hi; X and Y on one scale, Z on the same scale unless the box would be more
    than :data:`Z_BOX_MAX` times taller than wide (then Z is compressed).  Returns the factor
    by which Z is compressed (1: not at all)."""
    span = np.maximum(np.asarray(hi) - np.asarray(lo), 1e-3)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    z_box = min(span[2], z_box_max * max(span[0], span[1]))
    ax.set_box_aspect((span[0], span[1], z_box), zoom=0.9)  # room for the axis labels inside the axes
    return float(span[2] / z_box)


def z_label(squeeze: float) -> str:
    """The Z axis label of a 3-D box, saying when Z is compressed."""
    return "Z [m]" + (f", compressed ×{squeeze:.1f}" if squeeze > 1.05 else "")


def frame_3d(ax, lo, hi, elev: float, azim: float, z_box_max: float = Z_BOX_MAX) -> float:
    """Limits, box (:func:`_set_box_3d`), view, ticks (:func:`ticks_3d`) and axis labels with
    units of a 3-D axes; returns the factor by which Z is compressed."""
    squeeze = _set_box_3d(ax, lo, hi, z_box_max)
    ax.view_init(elev=elev, azim=azim)
    ticks_3d(ax)
    ax.set_xlabel("X [m]", labelpad=-6)
    ax.set_ylabel("Y [m]", labelpad=-6)
    ax.zaxis.set_rotate_label(False)  # read upwards from any azimuth, never upside down
    ax.set_zlabel(z_label(squeeze), labelpad=-3, rotation=90)
    return squeeze


def anchor_p0_3d(ax, p0, ms: float = 6.0, anchors_m=((0.0, 0.0, 0.0),)) -> tuple:
    """The anchors (black stars; default one at the origin) and the lift-off point p0 (green)
    in 3-D."""
    a = np.asarray(anchors_m, float).reshape(-1, 3)
    (la,) = ax.plot(a[:, 0], a[:, 1], a[:, 2], ls="none", marker="*", ms=1.5 * ms, color="black",
                    label="anchor" if len(a) == 1 else f"{len(a)} anchors", zorder=7)
    la.set_gid("anchor")
    (l0,) = ax.plot([p0[0]], [p0[1]], [p0[2]], ls="none", marker="o", ms=ms, mfc="limegreen", mec="darkgreen",
                    label="lift-off point p0", zorder=7)
    l0.set_gid("p0")
    return la, l0


def ticks_3d(ax, corner_gap: float = 0.12) -> None:
    """Few, plain tick labels on a 3-D axes (call after the limits are set).  Seen from -Y
    (azimuth < 0), X's upper end meets Y's lower end at the bottom corner, where their labels
    would collide (e.g. "3.0" next to "−2"): no X tick within ``corner_gap`` of the span below
    X's upper limit, and no Y tick that close above Y's lower limit."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, MaxNLocator

    for axis, n, lim, end in ((ax.xaxis, 3, ax.get_xlim(), "upper"), (ax.yaxis, 3, ax.get_ylim(), "lower"),
                              (ax.zaxis, 4, ax.get_zlim(), None)):
        lo, hi = sorted(lim)
        gap = corner_gap * (hi - lo)
        ticks = [v for v in MaxNLocator(n).tick_values(lo, hi) if lo <= v <= hi]
        if end == "upper":
            ticks = [v for v in ticks if v < hi - gap]
        elif end == "lower":
            ticks = [v for v in ticks if v > lo + gap]
        axis.set_major_locator(FixedLocator(ticks))
        axis.set_major_formatter(FuncFormatter(lambda v, _: _num(v)))
    ax.tick_params(labelsize=6, pad=-2)


def pillar_outline_3d(ax, ob: HalfCone, lo, hi, color=_PILLAR_COLOR, n_rings: int = 6) -> list:
    """A half cone as its outline along Z: horizontal sections at ``n_rings`` heights and four
    generatrices, thin lines clipped to the box lo..hi sample by sample (clean ends, no facets
    to cover the path).  Returns the lines."""
    ax0, ay0, az0 = (float(c) for c in ob.apex_m)
    k = float(ob.radius_per_depth)
    z_bot = max(float(lo[2]), az0 - 1e3)
    z_top = min(float(hi[2]), az0)
    lines = []

    def clipped(x, y, z):
        inside = (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) & (z >= lo[2]) & (z <= hi[2])
        return np.where(inside, x, np.nan), np.where(inside, y, np.nan), np.where(inside, z, np.nan)

    if z_top <= z_bot:
        return lines
    a = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 181)
    for z in np.linspace(z_bot, z_top, n_rings):
        r = k * (az0 - z)
        x, y, zz = clipped(ax0 + r * np.cos(a), ay0 + r * np.sin(a), np.full_like(a, z))
        (ln,) = ax.plot(x, y, zz, color=color, lw=0.7, zorder=1)
        ln.set_gid(f"obstacle:{ob.name}")
        lines.append(ln)
    zs = np.linspace(z_bot, z_top, 200)
    for ang in (-0.5 * math.pi, -0.25 * math.pi, 0.0, 0.25 * math.pi, 0.5 * math.pi):
        r = k * (az0 - zs)
        x, y, zz = clipped(ax0 + r * math.cos(ang), ay0 + r * math.sin(ang), zs)
        (ln,) = ax.plot(x, y, zz, color=color, lw=0.5, zorder=1)
        ln.set_gid(f"obstacle:{ob.name}")
        lines.append(ln)
    return lines


def rope_length(plan: dict, replay=None, anchor_m=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t [s], l [m], l_dot [m/s]): the rope length |p - a| (anchor a [m], default the origin)
    and its rate (p - a).v / |p - a| along the planned path (its Hermite interpolant), or along
    the replay for a plan without node velocities."""
    f = hermite_path(plan)
    if f is not None:
        t = np.linspace(0.0, float(plan["tf_s"]), 400)
        t = np.clip(t, float(np.min(plan["path_t_s"])), float(np.max(plan["path_t_s"])))
        p, v = f(t), f.derivative()(t)
    elif replay is not None:
        t = np.asarray(replay.t_s, float)
        x = np.asarray(replay.x, float)
        p, v = x[:, 0:3], x[:, 3:6]
    else:
        raise InputError("plan", "no node velocities and no replay", "a plan with path_v_mps, or its replay")
    p = p - np.asarray(anchor_m, float)
    ln = np.linalg.norm(p, axis=1)
    return t, ln, np.sum(p * v, axis=1) / np.maximum(ln, 1e-12)


@_styled
def wall_surface_mesh(wall, lo, hi, n: int = 40):
    """The wall's surface over the Y-Z box ``[lo, hi]`` [m] as ``(X, Y, Z, label)`` arrays for
    ``plot_surface``: the plane X = 0 (no wall given, or the paper's wall), a general plane
    solved for X (drawn as X = 0 when it is parallel to X), or a height map's relief X = h(Y, Z)
    sampled on an ``n`` x ``n`` grid."""
    if wall is not None and getattr(wall, "kind", None) == "heightmap":
        yy, zz = np.meshgrid(np.linspace(lo[1], hi[1], n), np.linspace(lo[2], hi[2], n))
        return np.asarray(wall.height(yy, zz), float), yy, zz, "rock wall (height map)"
    yy, zz = np.meshgrid([lo[1], hi[1]], [lo[2], hi[2]])
    nrm = np.asarray(getattr(wall, "normal", (1.0, 0.0, 0.0)), float)
    q = np.asarray(getattr(wall, "point_m", (0.0, 0.0, 0.0)), float)
    if abs(nrm[0]) > 1e-9 and (abs(nrm[1]) > 1e-12 or abs(nrm[2]) > 1e-12 or abs(q[0]) > 1e-12):
        xx = q[0] - (nrm[1] * (yy - q[1]) + nrm[2] * (zz - q[2])) / nrm[0]
        return xx, yy, zz, "wall (plane)"
    return np.zeros_like(yy), yy, zz, "wall (X = 0)"


@_styled
def plot_jump(plan: dict, scene: Scene | None = None, params: RobotParams | None = None, replay=None) -> Figure:
    """The trajectory figure of one plan: (top) the 3-D path from p0 to pf (planned and
    replayed) with the wall, the anchor, the obstacle surfaces of ``scene`` and the friction
    wedge n +- mu t at lift-off; (middle) Fr(t), piecewise constant on N equal intervals of
    [0, tf]; the rope length l(t) and its rate l_dot(t) (:func:`rope_length`); (bottom) the
    validation error |planned - replayed| over time at the plan's nodes
    (:func:`validation_error`), always in mm on a log axis so that figures compare.  Obstacles
    are outlines along Z (:func:`pillar_outline_3d`), drawn below the path.  ``replay``
    defaults to :func:`replay_for_plot`."""
    _check_plan(plan)
    if replay is None:
        replay, params = replay_for_plot(plan, scene, params)
    params = params or RobotParams()
    anchors = np.array([a.position_m for a in params.ropes], float).reshape(-1, 3)
    # every rope's Fr profile [N]: fr_ropes_N when the plan has it (fr_N is the first rope's)
    frs = [np.asarray(plan["fr_N"], float)] + [np.asarray(r, float) for r in (plan.get("fr_ropes_N") or [])[1:]]
    fr_max = max(a.fr_max_N for a in params.ropes[:len(frs)])

    fig = _figure(COLUMN_WIDTH_IN, 7.6)
    gs = fig.add_gridspec(5, 1, height_ratios=[3.0, 0.4, 1.0, 1.0, 1.1])
    ax3 = fig.add_subplot(gs[0], projection="3d")
    handles = _draw_trajectory(ax3, plan, scene, replay, anchors)
    axl = fig.add_subplot(gs[1])
    axl.set_axis_off()
    axl.legend(handles=handles, loc="center", ncols=3, fontsize=6, frameon=False, handlelength=1.4,
               columnspacing=0.8, borderaxespad=0.0)
    axf = fig.add_subplot(gs[2])
    _draw_winch_force(axf, plan, frs, fr_max)
    _draw_rope_lengths(fig.add_subplot(gs[3], sharex=axf), plan, replay, anchors[:len(frs)])
    _draw_validation(fig.add_subplot(gs[4], sharex=axf), plan, replay)
    return fig


def _draw_trajectory(ax3, plan: dict, scene: Scene | None, replay, anchors) -> list:
    """The 3-D panel: wall, obstacles, friction wedge, planned and replayed paths, the anchors,
    p0 and pf, and a title with the plan's numbers; returns the legend handles."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    p0 = np.asarray(plan["p0_m"], float)
    pf = np.asarray(plan["target_m"], float)
    n = np.asarray(plan["normal"], float)
    tan = np.asarray(plan["tangent"], float)
    mu = float(plan["mu"])
    path = dense_path_m(plan)
    rep_p = np.asarray(replay.x, float)[:, 0:3]
    ax3.set_gid("trajectory")
    ax3.computed_zorder = False   # the path is drawn over the obstacles, whatever the depth sort says
    reach = 0.25 * float(np.linalg.norm(pf - p0))  # length of the friction wedge's sides [m]
    tips = [p0 + reach * _unit(n + s * mu * tan) for s in (1.0, -1.0)]
    every = np.vstack([path, rep_p, anchors, p0[None], pf[None], tips])
    lo, hi = every.min(axis=0), every.max(axis=0)
    margin = np.maximum(0.05 * (hi - lo), 0.2)
    lo, hi = lo - margin, hi + margin
    lo[0] = min(lo[0], 0.0)
    hi[2] = max(hi[2], 0.0)

    # the wall (rock face): the plane X = 0, a general plane, or the height map's relief X = h(Y, Z)
    xx, yy, zz, wall_label = wall_surface_mesh(scene.wall if scene is not None else None, lo, hi)
    lo[0], hi[0] = min(lo[0], float(np.nanmin(xx))), max(hi[0], float(np.nanmax(xx)))
    wall = ax3.plot_surface(xx, yy, zz, color="tab:blue", alpha=0.12 if xx.size == 4 else 0.25,
                            linewidth=0, shade=xx.size > 4)
    wall.set_gid("wall")
    handles = [Polygon([[0, 0]], facecolor="tab:blue", alpha=0.25, label=wall_label)]
    # obstacles: half cones as outlines along Z, clipped to the box
    for ob in (scene.obstacles if scene is not None else ()):
        if not isinstance(ob, HalfCone):
            continue
        drawn = pillar_outline_3d(ax3, ob, lo, hi)
        if drawn:
            handles.append(Line2D([], [], color=_PILLAR_COLOR, lw=0.8, label=f"{ob.name} (sections along Z)"))
    # friction wedge at lift-off: the push directions n +- mu t
    wedge = Poly3DCollection([[p0, tips[0], tips[1]]], facecolors=[(1.0, 0.0, 0.0, 0.25)], edgecolors=["red"],
                             linewidths=0.8)
    wedge.set_gid("friction_wedge")
    wedge.set_zorder(2)
    ax3.add_collection3d(wedge)
    handles.append(Polygon([[0, 0]], facecolor="red", alpha=0.3, edgecolor="red",
                           label=f"friction wedge n ± μt (μ = {mu:g})"))
    (lp,) = ax3.plot(path[:, 0], path[:, 1], path[:, 2], color="black", lw=1.2, label="planned path", zorder=5)
    lp.set_gid("planned_path")
    (lr,) = ax3.plot(rep_p[:, 0], rep_p[:, 1], rep_p[:, 2], color="tab:orange", lw=1.0, ls="--",
                     label="replay (RK45)", zorder=6)
    lr.set_gid("replay_path")
    la, l0 = anchor_p0_3d(ax3, p0, anchors_m=anchors)
    (lf,) = ax3.plot([pf[0]], [pf[1]], [pf[2]], ls="none", marker="o", ms=6, mfc="red", mec="darkred",
                     label="target pf")
    lf.set_gid("pf")
    handles += [lp, lr, la, l0, lf]
    frame_3d(ax3, lo, hi, elev=16.0, azim=-40.0)
    status = plan.get("status", "?")
    comps = [plan["fun_N"], plan["fut_N"]] + ([plan["fub_N"]] if plan.get("fub_N") else [])
    fu = ("(" + ", ".join(f"{c:.0f}" for c in comps) + ")").replace("-", "\u2212")
    ax3.set_title(f"p0 = ({', '.join(_num(c) for c in p0)}) m → pf = ({', '.join(_num(c) for c in pf)}) m\n"
                  f"μ = {mu:g}, tf = {plan['tf_s']:.3g} s, Fu = {fu} N, {status}"
                  + ("" if scene is not None else "\nobstacles not drawn: no scene given"), fontsize=7)
    return handles


def _draw_winch_force(axf, plan: dict, frs, fr_max: float) -> None:
    """Every rope's winch force Fr_k(t) [N], piecewise constant on the plan's intervals."""
    axf.set_gid("winch_force")
    edges = plan_controls_s(plan)   # the plan's control intervals (the push [0, Tth] its own for a box pulse)
    for k, (fr, col) in enumerate(zip(frs, ROPE_COLORS * len(frs))):
        st = axf.stairs(fr, edges, color=col, lw=1.2, baseline=None, label=f"Fr{k + 1}" if len(frs) > 1 else "Fr")
        st.set_gid("fr" if k == 0 else f"fr:{k}")
    if len(frs) > 1:
        axf.legend(loc="upper right", fontsize=6, frameon=False, ncols=len(frs), handlelength=1.2)
    bound = axf.axhline(-fr_max, color="0.5", ls=":", lw=0.8)
    bound.set_gid("fr_bound")
    axf.text(0.99, -fr_max, "−Fr,max", transform=axf.get_yaxis_transform(), ha="right", va="bottom",
             fontsize=6, color="0.4")
    axf.axhline(0.0, color="0.3", lw=0.5)
    axf.set_ylabel("winch force\nFr [N]")
    axf.set_xlim(0.0, float(plan["tf_s"]))
    axf.set_ylim(-1.1 * fr_max, 0.1 * fr_max)
    axf.set_title(("Fr(t)" if len(frs) == 1 else f"Fr_k(t) of {len(frs)} ropes")
                  + f": {len(frs[0])} piecewise-constant steps on [0, tf]", fontsize=7)
    axf.tick_params(direction="out", length=2.5, labelbottom=False)


def _draw_rope_lengths(axr, plan: dict, replay, anchors) -> None:
    """Each rope's length l_k [m] and its rate [m/s] (twin axis) along the planned path."""
    axr.set_gid("rope_length")
    axd = axr.twinx()
    axd.set_gid("rope_rate")
    for k, a in enumerate(anchors):
        tr, lr_m, ldot = rope_length(plan, replay, a)
        sfx = "" if k == 0 else f":{k}"
        (l_l,) = axr.plot(tr, lr_m, color="tab:purple", lw=1.2, ls=("-", "-.", ":")[k % 3], label="l")
        l_l.set_gid("rope_l" + sfx)
        (l_d,) = axd.plot(tr, ldot, color="tab:brown", lw=1.0, ls=("--", "-.", ":")[k % 3], label="l̇")
        l_d.set_gid("rope_l_dot" + sfx)
    axr.set_ylabel("rope length\nl [m]", color="tab:purple")
    axr.tick_params(direction="out", length=2.5, labelbottom=False)
    axd.axhline(0.0, color="0.6", lw=0.4)
    axd.set_ylabel("l̇ [m/s]", color="tab:brown")
    axd.tick_params(direction="out", length=2.5)
    axr.set_title("rope length l = |p| and its rate l̇ (planned path)" if len(anchors) == 1 else
                  "rope lengths l_k = |p − a_k|, rates l̇_k (rope 2 dash-dot)", fontsize=7)


def _draw_validation(axe, plan: dict, replay) -> None:
    """|planned - replayed| [mm] at the plan's nodes on a log axis."""
    axe.set_gid("validation_error")
    t, e = validation_error(plan, replay)
    norm_e = np.linalg.norm(e, axis=1)
    fe = float(getattr(replay, "final_error_m", math.nan))
    scale, unit = 1e3, "mm"   # one unit in every jump figure
    floor = 1e-9   # [mm]: a log axis cannot show an exact zero (the first node)
    for i, (name, col) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"))):
        (lc,) = axe.plot(t, np.maximum(scale * np.abs(e[:, i]), floor), color=col, lw=0.6, alpha=0.8,
                         label=f"|e{name}|")
        lc.set_gid(f"error_{name}")
    (ln,) = axe.plot(t, np.maximum(scale * norm_e, floor), color="black", lw=1.0, marker="o", ms=1.4, label="‖e‖")
    ln.set_gid("error_norm")
    if getattr(replay, "wall_contact_s", None) is not None:
        axe.axvline(replay.wall_contact_s, color="red", ls="--", lw=0.8, label="replay hits the wall")
    axe.set_ylabel(f"planned − replayed\n[{unit}]")
    axe.set_xlabel("t [s]")
    axe.set_yscale("log")
    positive = scale * norm_e[norm_e > 0]
    if positive.size:
        axe.set_ylim(max(float(positive.min()) * 0.3, float(positive.max()) * 1e-4), float(positive.max()) * 5.0)
    axe.legend(loc="lower right", fontsize=6, frameon=False, ncols=4, handlelength=1.2, columnspacing=0.8)
    axe.tick_params(direction="out", length=2.5)
    axe.set_title(f"validation at the plan's nodes; replay landing error {1e3 * fe:.3g} mm", fontsize=7)


def plot_plan(plan, config=None) -> Figure:
    """The trajectory figure (:func:`plot_jump`) of a :class:`~clio_reach.jump.planner.Plan` (as
    :func:`clio_reach.plan_jump` returns it) or of its dict (``solve --json``); ``config``: the
    :class:`~clio_reach.config.Config` it was planned with (its scene and robot: obstacles drawn,
    every rope's anchor, the replay with its parameters).  For notebooks::

        plan = clio_reach.plan_jump(cfg, (1.5, 0.5, -14.0))
        fig = clio_reach.plot_plan(plan, cfg)     # a matplotlib Figure; fig.savefig("jump.png")
    """
    d = plan.as_dict() if hasattr(plan, "as_dict") else plan
    if config is None:
        return plot_jump(d)
    return plot_jump(d, scene=config.scene, params=config.robot)
