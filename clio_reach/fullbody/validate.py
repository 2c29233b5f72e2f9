"""Full-body validation of plans: landing errors, the paper's validation figure, dataset rows.

For a plan (the dict of ``solve --json``) :func:`validate_plan` runs it open loop on the 9-DoF
model (:func:`~clio_reach.fullbody.controller.run_plan`) and on the simplified model
(:func:`clio_reach.jump.simulate.replay_plan`) and measures, at t = tf:

* ``landing_error_m`` -- the distance [m] of CoM_full(tf) from the target: |CoM_full(tf) - target|,
  or for a plan of a landing patch the distance of its foot point from the patch
  (:func:`clio_reach.physics.targets.landing_distance`, the rule the sweep's replay verified);
* ``error_vs_simplified_m`` -- |CoM_full(tf) - p_simplified(tf)| [m];
* ``simplified_error_m`` -- the same distance of p_simplified(tf) from the target [m] (the point
  error |p - target| is ``*_point_error_m``, the same number for a point target);
* ``jump_length_m`` -- the lift-off-to-landing distance |pf - p0| (:func:`clio_reach.jump.planner.jump_length_m`);
* ``error_pct`` -- 100 landing_error / jump_length.

The error over time (the paper's Fig. "Validation of the optimization results") is the distance
of each simulated CoM path to the planned path (``path_t_s``/``path_m``/``path_v_mps`` of the
plan: the cubic Hermite interpolant of its nodes); for plans without a planned path (e.g. dataset rows) the
simplified replay is the reference and only the full-body curve is drawn.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..physics.model import RobotParams
from ..jump.planner import hermite_path, jump_length_m
from ..physics.scene import HalfCone, Scene
from ..jump.plan_check import check_foot_offset, check_ropes
from ..physics.targets import Patch, SurfaceGrid, com_point, find_surface, foot_point, landing_distance
from .controller import ANCHOR_M, ControllerSettings, FullBodyRun, check_plan, run_plan
from .mjcf import FullBodyParams


def paper_scene() -> Scene:
    """The paper's scene: the wall and the rock pillar (half-cone, apex (0, 1.5, 0))."""
    return Scene(obstacles=(HalfCone(),))


@dataclass
class Validation:
    """Result of one plan's full-body check (see the module docstring for the figures)."""

    name: str
    p0_m: np.ndarray
    target_m: np.ndarray
    tf_s: float
    impulse_model: str
    landing_error_m: float
    error_vs_simplified_m: float
    simplified_error_m: float
    check: "SimplifiedCheck"        # the simplified replay's verdict (the sweep's rule)
    jump_length_m: float
    error_pct: float
    t_s: np.ndarray                 # full-body samples, 0..tf [s]
    error_t_m: np.ndarray           # |CoM_full(t) - reference(t)| [m]
    simplified_t_s: np.ndarray
    simplified_error_t_m: np.ndarray  # |p_simplified(t) - reference(t)| [m] (empty without a path)
    reference: str                  # "planned path" or "simplified replay"
    run: FullBodyRun
    com_final_m: np.ndarray
    simplified_final_m: np.ndarray
    settings: ControllerSettings = field(default_factory=ControllerSettings)
    mu: float = math.nan

    def as_dict(self) -> dict:
        r = self.run
        pl = r.placement
        imp, imp0 = r.impulse_Ns, r.planned_impulse_Ns
        n0 = float(np.linalg.norm(imp0))
        return {
            "name": self.name,
            "p0_m": [float(c) for c in self.p0_m],
            "target_m": [float(c) for c in self.target_m],
            "tf_s": float(self.tf_s),
            "impulse_model": self.impulse_model,
            "landing_error_m": float(self.landing_error_m),
            "jump_length_m": float(self.jump_length_m),
            "error_pct": float(self.error_pct),
            "error_vs_simplified_m": float(self.error_vs_simplified_m),
            "simplified_error_m": float(self.simplified_error_m),
            **self.check.as_dict(),
            "landing_point_error_m": float(np.linalg.norm(self.com_final_m - self.target_m)),
            "full_body_final_m": [float(c) for c in self.com_final_m],
            "simplified_final_m": [float(c) for c in self.simplified_final_m],
            "max_error_m": float(np.max(self.error_t_m)) if self.error_t_m.size else math.nan,
            "reference": self.reference,
            "mu": float(self.mu),
            "alignment": self.settings.alignment,
            "thrust_profile": r_profile(self),
            "flight_contacts": bool(self.settings.flight_contacts),
            "hip_roll_deg": math.degrees(pl.hip_roll_rad),
            "hip_pitch_deg": math.degrees(pl.hip_pitch_rad),
            "leg_push_angle_deg": float(pl.leg_push_angle_deg),
            "leg_length_at_thrust_m": float(pl.leg_m),
            "lift_off_surface": pl.surface_name,
            "foothold": pl.foothold is not None,
            "impulse_Ns": [float(c) for c in imp],
            "planned_impulse_Ns": [float(c) for c in imp0],
            "impulse_error_pct": (100.0 * float(np.linalg.norm(imp - imp0)) / n0) if n0 > 0 else 0.0,
            "liftoff_s": float(r.liftoff_s),
            "max_foot_slip_mps": float(r.max_slip_mps),
            "start_offset_m": float(r.start_offset_m),
            "start_speed_mps": float(r.start_speed_mps),
            "body_contact_s": r.body_contact_s,
            "body_contact_geom": r.body_contact_geom,
            "max_base_rate_radps": float(r.max_base_rate_radps),
            "mass_kg": float(r.params.total_mass_kg),
        }


def r_profile(v: Validation) -> str:
    """The thrust's profile the leg delivered: "constant", "gaussian" or "gaussian_fraction"."""
    return v.run.thrust.profile_name


def _collocation_groups(t: np.ndarray):
    """Size g of the node groups (interval start + collocation points) when the nodes are those of
    a collocation transcription -- every interval holds g nodes at the same relative positions,
    the last node ends the last interval -- else None."""
    n = t.size
    for g in (4, 3, 5, 2, 6):
        if (n - 1) % g or (n - 1) // g < 1:
            continue
        starts = t[0:n - 1:g]
        ends = np.append(starts[1:], t[-1])
        h = ends - starts
        if np.any(h <= 0):
            continue
        rel = (t[:n - 1].reshape(-1, g) - starts[:, None]) / h[:, None]
        if np.all(np.abs(rel - rel[0]) < 1e-7) and np.all(np.diff(rel[0]) > 0):
            return g
    return None


class _PiecewiseLagrange:
    """Evaluates, on each interval, the polynomial through its g nodes and the next interval's
    start (the collocation polynomial of the transcription)."""

    def __init__(self, t, p, g):
        self.t, self.p, self.g = t, p, g
        self.starts = t[0:t.size - 1:g]

    def __call__(self, tq):
        tq = np.atleast_1d(np.asarray(tq, float))
        k = np.clip(np.searchsorted(self.starts, tq, side="right") - 1, 0, self.starts.size - 1)
        out = np.empty((tq.size, 3))
        for kk in np.unique(k):
            idx = np.arange(kk * self.g, kk * self.g + self.g + 1)
            tn, pn = self.t[idx], self.p[idx]
            m = k == kk
            x = tq[m]
            w = np.ones((x.size, idx.size))
            for i in range(idx.size):
                for j in range(idx.size):
                    if i != j:
                        w[:, i] *= (x - tn[j]) / (tn[i] - tn[j])
            out[m] = w @ pn
        return out


def planned_path(plan: dict):
    """A callable t -> planned position [m], or None when the plan carries no path: the cubic
    Hermite interpolant of the nodes' positions and velocities (``path_v_mps``) when the plan has
    them, else the transcription's collocation polynomials when the nodes are recognised as
    such, else a cubic spline through the nodes."""
    t = np.asarray(plan.get("path_t_s", []) or [], float).reshape(-1)
    p = np.asarray(plan.get("path_m", []) or [], float)
    if t.size < 4 or p.shape != (t.size, 3) or not np.all(np.isfinite(p)) or np.any(np.diff(t) < 0):
        return None
    hermite = hermite_path(plan)  # the nodes' positions and velocities: keeps the velocity
    if hermite is not None:       # kinks where Fr switches (a C2 spline through the positions
        return hermite            # alone overshoots there by centimetres on a shooting plan)
    g = _collocation_groups(t)
    if g is not None:
        return _PiecewiseLagrange(t, p, g)
    from scipy.interpolate import CubicSpline

    ut, inv = np.unique(t, return_inverse=True)
    if ut.size < 4:
        return None
    up = np.zeros((ut.size, 3))
    np.add.at(up, inv, p)
    up /= np.bincount(inv)[:, None]
    return CubicSpline(ut, up, axis=0, extrapolate=True)


def plan_patch(p: dict, scene: Scene, cfg=None) -> Patch | None:
    """The landing patch plan ``p`` (checked) is judged against, None for a point target: the
    plan's own ``patch`` (``solve --json``), else for ``patch_m`` > 0 the config's
    ``[sweep.surface_grid]`` patch of that side (a dataset row: the sweep's)."""
    side = float(p.get("patch_m") or 0.0)
    spec = p.get("patch")
    if spec is not None:
        patch = Patch(**spec)
    elif side == 0.0:
        return None
    else:
        grid = cfg.sweep.grid if cfg is not None else None
        if not (isinstance(grid, SurfaceGrid) and grid.patch_m == side):
            raise InputError("plan.patch_m", side, "a plan with its 'patch' (solve --json), or --config with "
                             f"[sweep.surface_grid] patch_m = {side:g} (the config the plan was made with)")
        patch = grid.patch()
    if find_surface(scene, patch.surface) is None:
        raise InputError("plan.patch.surface", patch.surface, "a surface of the scene: "
                         + ", ".join(repr(s_.name) for s_ in scene.surfaces))
    return patch if patch.side_m > 0.0 else None


@dataclass
class SimplifiedCheck:
    """The simplified model's replay of a plan judged as the sweep judged it
    (:func:`clio_reach.jump.planner.replay_and_verify`): the landing within ``checks.verify_tol_m``
    of the target -- the point, or the landing patch (its foot point in the patch, the foot within
    foot_tol_m of the surface) -- and no path constraint violated."""

    status: str                  # verified or unverified
    reason: str
    error_m: float               # distance [m] of p(tf) from the target (the point or the patch)
    point_error_m: float         # |p(tf) - target_m| [m]
    final_m: np.ndarray          # p(tf) [m], the centre of mass
    patch_m: float               # side of the patch [m] (0: a point target)
    foot_final_m: np.ndarray     # the foot point of p(tf) [m] (p(tf) itself without a foot offset)
    stored_landing_error_m: float = math.nan  # |foot(p(tf)) - the row's land_*_m| [m] (rows only)
    replay: object = None

    @property
    def verified(self) -> bool:
        return self.status == "verified"

    def as_dict(self) -> dict:
        return {"simplified_status": self.status, "simplified_reason": self.reason,
                "simplified_point_error_m": float(self.point_error_m), "patch_m": float(self.patch_m),
                "simplified_foot_final_m": [float(c) for c in self.foot_final_m],
                "stored_landing_error_m": float(self.stored_landing_error_m)
                if math.isfinite(self.stored_landing_error_m) else None}


def simplified_check(p: dict, scene: Scene, params: RobotParams, cfg=None) -> SimplifiedCheck:
    """Replay the checked plan ``p`` on the simplified model and judge it (:class:`SimplifiedCheck`)
    with the config's checks and path thresholds (defaults without ``cfg``; the plan's own
    ``thresholds_m`` when it has them)."""
    from ..jump.ocp import OCPSettings
    from ..jump.planner import CheckSettings, replay_and_verify
    from ..physics.scene import path_thresholds

    checks = cfg.checks if cfg is not None else CheckSettings()
    ocp = cfg.ocp if cfg is not None else OCPSettings()
    check_foot_offset(p, params)
    patch = plan_patch(p, scene, cfg)
    thr = p.get("thresholds_m")
    if thr is None or len(thr) != len(scene.surfaces):
        thr = path_thresholds(scene, p["p0_m"], [checks.wall_clearance_m]
                              + [checks.obstacle_clearance_m] * len(scene.obstacles))
    rp = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in p.items()}
    rep, status, reason = replay_and_verify(rp, scene, params, checks, ocp, thr, patch)
    if rep is None:
        raise InputError("plan", "a replay that fails", "a plan the simplified model replays", reason)
    end = rep.x[-1, 0:3]
    foot = foot_point(params, end)
    stored = p.get("stored_land_foot_m")
    return SimplifiedCheck(
        status=status, reason=reason, error_m=rep.final_error_m,
        point_error_m=float(np.linalg.norm(end - p["target_m"])), final_m=end,
        patch_m=0.0 if patch is None else patch.side_m, foot_final_m=foot,
        stored_landing_error_m=math.nan if stored is None else float(np.linalg.norm(foot - np.asarray(stored, float))),
        replay=rep)


def validate_plan(plan: dict, scene: Scene | None = None, fb: FullBodyParams | None = None,
                  mu: float | None = None, settings: ControllerSettings = ControllerSettings(),
                  params: RobotParams | None = None, name: str = "plan", cfg=None) -> Validation:
    """Run ``plan`` on both models and measure the landing errors (module docstring).

    scene: the scene the plan was made in (default: the paper's wall + pillar); mu: the wall's
    friction coefficient in the simulation (default: the plan's); params: the simplified
    model's parameters (default: RobotParams with the plan's mass and Tth); cfg: the config
    whose checks (and, for a dataset row, landing patch) judge the plan.
    """
    scene = scene if scene is not None else paper_scene()
    p = check_plan(plan)
    params = params or RobotParams()
    from dataclasses import replace

    params = replace(params, mass_kg=p["mass_kg"], tth_s=p["tth_s"])
    check_ropes(p, params)
    if len(params.ropes) > 1:
        raise InputError("--full-body", f"a robot with {len(params.ropes)} ropes",
                         "a one-rope robot (the 9-DoF model has one rope; the two-rope robot is checked "
                         "on the simplified model: validate without --full-body)")
    anchor = [float(c) for c in params.ropes[0].position_m]
    if anchor != list(ANCHOR_M):
        raise InputError("--full-body", f"a rope anchored at {anchor} m",
                         f"a rope anchored at {list(ANCHOR_M)} m (the 9-DoF model hangs from the origin; "
                         "check this robot on the simplified model: validate without --full-body)")
    check = simplified_check(p, scene, params, cfg)
    mu_sim = float(p.get("mu", 0.7) if mu is None else mu)
    run = run_plan(p, scene, fb, mu_sim, settings)

    rep = check.replay
    target = p["target_m"]
    to_target = landing_distance(scene, params, plan_patch(p, scene, cfg), target)
    tf = p["tf_s"]
    # simplified position at tf (the replay stops early only when it hits the wall)
    ts, xs = rep.t_s, rep.x[:, 0:3]
    simp_tf = np.array([np.interp(min(tf, ts[-1]), ts, xs[:, i]) for i in range(3)])
    flight = run.t_s >= -1e-12
    t_full, com = run.t_s[flight], run.com_m[flight]
    com_tf = com[-1]
    path = planned_path(plan)
    if path is not None:
        ref_full = path(t_full)
        err_t = np.linalg.norm(com - ref_full, axis=1)
        serr_t = np.linalg.norm(xs - path(ts), axis=1)
        reference = "planned path"
    else:
        ref_full = np.stack([np.interp(t_full, ts, xs[:, i]) for i in range(3)], axis=1)
        err_t = np.linalg.norm(com - ref_full, axis=1)
        serr_t = np.zeros(0)
        reference = "simplified replay"
    jl = jump_length_m(p["p0_m"], target)
    land = float(to_target(com_tf))
    return Validation(
        name=name, p0_m=p["p0_m"], target_m=target, tf_s=tf, impulse_model=p["impulse_model"],
        landing_error_m=land, error_vs_simplified_m=float(np.linalg.norm(com_tf - simp_tf)),
        simplified_error_m=float(to_target(simp_tf)), check=check, jump_length_m=jl,
        error_pct=100.0 * land / jl, t_s=t_full, error_t_m=err_t,
        simplified_t_s=ts if serr_t.size else np.zeros(0), simplified_error_t_m=serr_t,
        reference=reference, run=run, com_final_m=com_tf, simplified_final_m=simp_tf,
        settings=settings, mu=mu_sim)


# --- the figure -------------------------------------------------------------------------------------


def validation_figure(vals, title: str | None = None, max_error_pct: float | None = 5.0):
    """The paper's validation figure: |error(t)| of the simplified model (upper) and of the full
    body (lower) against the planned CoM path, one line per plan; the landing error in the
    legend; in the lower panel a dotted line per plan at ``max_error_pct`` % of its jump length
    (the paper's 5 %).  The house style of :mod:`clio_reach.report.plot_style`: one column (3.5 in),
    saved at 300 dpi by :func:`clio_reach.report.plot_style.save_figure`."""
    import matplotlib as mpl

    from ..report.plot_style import COLUMN_WIDTH_IN, STYLE, new_figure

    vals = list(vals)
    with mpl.rc_context(STYLE):
        return _validation_figure(vals, title, max_error_pct, new_figure(COLUMN_WIDTH_IN, 4.2))


def _validation_figure(vals, title, max_error_pct, fig):
    import matplotlib as mpl

    axes = fig.subplots(2, 1, sharex=True)
    colors = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, v in enumerate(vals):
        c = colors[i % len(colors)]
        if v.simplified_error_t_m.size:
            axes[0].plot(v.simplified_t_s, v.simplified_error_t_m * 1e3, color=c,
                         label=f"{v.name}: {v.simplified_error_m * 1e3:.2g} mm at tf")
        axes[1].plot(v.t_s, v.error_t_m * 1e2, color=c,
                     label=f"{v.name}: {v.landing_error_m * 1e2:.3g} cm = {v.error_pct:.2g} % of {v.jump_length_m:.1f} m")
        if max_error_pct is not None:
            lim = axes[1].axhline(max_error_pct / 100.0 * v.jump_length_m * 1e2, color=c, ls=":", lw=1.0,
                                  label=f"{max_error_pct:g} % of {v.jump_length_m:.1f} m (the paper's bound)")
            lim.set_gid("error_bound")
            axes[1].set_ylim(0.0, 1.35 * max(axes[1].get_ylim()[1], max_error_pct / 100.0 * v.jump_length_m * 1e2))
    axes[0].set_ylabel("simplified model\n|error| [mm]")
    axes[1].set_ylabel("full body (MuJoCo)\n|error| [cm]")
    axes[1].set_xlabel("t [s]")
    refs = {v.reference for v in vals}
    axes[0].set_title(title or ("CoM error against the " + " / ".join(sorted(refs))), fontsize=8)
    if not any(v.simplified_error_t_m.size for v in vals):
        axes[0].text(0.5, 0.5, "no planned path in the input: the simplified replay is the reference",
                     ha="center", va="center", transform=axes[0].transAxes, fontsize=7, wrap=True)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=6, loc="upper left", frameon=False)
    return fig


# --- inputs: plan files and dataset rows --------------------------------------------------------------


def _listish(v):
    if v is None:
        return None
    if isinstance(v, str):
        try:
            return json.loads(v)
        except json.JSONDecodeError:
            return None
    if hasattr(v, "tolist"):
        v = v.tolist()
    if isinstance(v, (list, tuple)):  # nested lists (fr_ropes_N) read as arrays of arrays
        return [_listish(x) if hasattr(x, "tolist") or isinstance(x, (list, tuple)) else x for x in v]
    return v


def plan_from_row(row, defaults: dict | None = None) -> dict:
    """A plan dict from one row of a sweep dataset (``clio_reach.sweeps.store.load_results``): the plan
    columns (fun_N, fut_N, tf_s, fr_N, p0_m, normal, tangent, ...) with the target from
    ``target_m`` or ``x_m, y_m, z_m``; missing tth_s / mass_kg / impulse_model / mu come from
    ``defaults`` (else RobotParams() and 'dirac')."""
    get = row.get if hasattr(row, "get") else (lambda k, d=None: getattr(row, k, d))
    d = dict(defaults or {})
    rp = RobotParams()
    plan = {}
    tgt = _listish(get("target_m", None))
    if tgt is None or (isinstance(tgt, float) and math.isnan(tgt)):
        try:
            tgt = [float(get("x_m")), float(get("y_m")), float(get("z_m"))]
        except (TypeError, ValueError):
            raise InputError("row", "no target", "a row with target_m or x_m, y_m, z_m") from None
    plan["target_m"] = tgt
    for k in ("p0_m", "normal", "tangent", "fr_N", "fr_ropes_N", "t_controls_s", "path_t_s", "path_m", "path_v_mps"):
        v = _listish(get(k, None))
        if v is None and k in d:
            v = d[k]
        if v is not None:
            plan[k] = v
    for k, dflt in (("fun_N", None), ("fut_N", None), ("fub_N", None), ("tf_s", None), ("tth_s", rp.tth_s),
                    ("mass_kg", rp.mass_kg), ("mu", None)):
        v = get(k, None)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            v = d.get(k, dflt)
        if v is not None:
            plan[k] = float(v)
    side = get("patch_m", None)
    if side is not None and math.isfinite(float(side)):
        plan["patch_m"] = float(side)
    land = [get(k, None) for k in ("land_x_m", "land_y_m", "land_z_m")]
    if all(v is not None and math.isfinite(float(v)) for v in land):
        plan["stored_land_foot_m"] = [float(v) for v in land]  # the replay's landing, a foot point
    pf = get("push_frame", None)
    if isinstance(pf, str) and pf:
        plan["push_frame"] = pf
    im = get("impulse_model", None)
    plan["impulse_model"] = im if isinstance(im, str) and im else d.get("impulse_model", "dirac")
    if "status" in (row.index if hasattr(row, "index") else ()):
        plan["status"] = get("status")
    return plan


def select_rows(df, mu: float | None, sample: int | None, seed: int = 0):
    """Reachable rows of a dataset, optionally those with friction ``mu``, sampled (seeded)."""
    if "status" in df.columns:
        df = df[df["status"] == "reachable"]
    if mu is not None:
        if "mu" not in df.columns:
            raise InputError("--mu", mu, "a dataset with a mu column")
        df = df[np.isclose(df["mu"].astype(float), float(mu))]
    if len(df) == 0:
        raise InputError("RESULTS", "no reachable rows" + (f" with mu = {mu:g}" if mu is not None else ""),
                         "a dataset with reachable targets")
    if sample is not None and sample < len(df):
        df = df.sample(n=int(sample), random_state=seed).sort_index()
    return df


def dataset_config(path):
    """The config a sweep dataset was made with (from its metadata), or None."""
    from ..config import load_config_text
    from ..sweeps.store import dataset_metadata

    try:
        meta = dataset_metadata(path)
        return load_config_text(meta["config_toml"], meta.get("config_name", "dataset"))
    except (InputError, KeyError, TypeError):
        return None


def row_plan_com(plan: dict, params: RobotParams) -> dict:
    """A row's plan (:func:`plan_from_row`) in the points the OCP planned: a row is keyed by foot
    points (with a foot offset, ``params.foot_offset_m``, they are not the CoM), its p0 and
    target mapped to the centre of mass (:func:`clio_reach.physics.targets.com_point`, the
    identity without an offset); a landing patch's landing rule is centred on the CoM of the
    stored landing (the sweep centred it on the planned landing, within verify_tol_m of it)."""
    out = dict(plan)
    for k in ("p0_m", "target_m"):
        out[k] = [float(c) for c in com_point(params, np.asarray(plan[k], float))]
    if float(plan.get("patch_m") or 0.0) > 0.0 and plan.get("stored_land_foot_m") is not None:
        out["landing_m"] = [float(c) for c in com_point(params, np.asarray(plan["stored_land_foot_m"], float))]
    out["foot_offset_m"] = float(params.foot_offset_m)
    return out


def load_plans(path, mu: float | None = None, sample: int | None = None, seed: int = 0,
               params: RobotParams | None = None):
    """[(name, plan dict)] from a plan JSON file (one object, a list of objects, or JSON lines) or
    a sweep dataset directory (its rows in the CoM points with the robot ``params``:
    :func:`row_plan_com`; None: rows taken as they are, as without a foot offset)."""
    path = Path(path)
    if not path.exists():
        raise InputError("PLAN", str(path), "an existing plan JSON file or results directory")
    if path.is_dir():
        from ..sweeps.store import load_results   # written alongside; imported only for datasets

        df = select_rows(load_results(path, mu=mu), mu, sample, seed)
        out = []
        for idx, row in df.iterrows():
            plan = plan_from_row(row)
            t = plan["target_m"]   # the row's key
            out.append((f"row {idx} ({t[0]:.2f}, {t[1]:.2f}, {t[2]:.2f})",
                        plan if params is None else row_plan_com(plan, params)))
        return out
    from ..jump.plan_check import read_plan_json

    obj = read_plan_json(path, "PLAN")
    objs = obj if isinstance(obj, list) else [obj]
    if not objs:
        raise InputError("PLAN", str(path), "at least one plan")
    out = []
    for i, o in enumerate(objs):
        if not isinstance(o, dict):
            raise InputError("PLAN", str(path), "JSON objects with the keys of 'solve --json'")
        nm = o.get("name") or (path.stem if len(objs) == 1 else f"{path.stem}[{i}]")
        out.append((str(nm), o))
    return out
