"""A jump graph's mirrored lift-off nodes: on a wall and a robot unchanged by Y -> -Y, the node at
(-Y, Z) is the mirror image of the node at (Y, Z), and so is every jump from it.

Notation: M = diag(1, -1, 1) [-], the mirror about the plane Y = 0.  A jump p0 -> pf [m] with the
plan w (states, push, winch forces, tf) is mirrored into M p0 -> M pf with the plan of
:meth:`~clio_reach.jump.ocp.Transcription.mirror_negated` (Y, V_Y, Fut and the patch's first
offset negated): the same forces, energies, tf, clearances and landing error, by the symmetry
of the equations of motion and of every constraint.  So where the scene's surfaces and the
robot's anchors are symmetric about Y = 0 (the sweep's rule,
:func:`clio_reach.sweeps.grid_chains.sweep_axes`) and the lattice's Y values are too, a graph
builds only the nodes at Y >= 0 and the nodes at Y < 0 whose mirror image is a lift-off node
(:func:`mirror_pairs`) are written from them (:func:`write_mirrored`): their rows marked
``mirrored``, each with the mirrored plan (no multipliers) as its warm start.  ``[sweep] mirror
= "no"`` plans every node.  The sweep mirrors a grid's targets about a lift-off point on Y = 0
the same way (:func:`clio_reach.sweeps.grid_chains.mirrored_row`).
"""

from __future__ import annotations

import time

import numpy as np


def mirror_pairs(cfg, gcfg, lifts) -> dict:
    """{(iy, iz) of a node at Y < 0: (iy', iz), the node at -Y it mirrors} over the lift-off nodes
    ``lifts`` (both ends among them), where ``cfg``'s graph may mirror (``sweep.mirror`` not
    "no", the scene and the anchors symmetric about Y = 0, the lattice's Y values too); else {}.
    ``gcfg``: the edges' config (:func:`clio_reach.sweeps.graph.graph_config`)."""
    if cfg.sweep.mirror == "no":
        return {}
    if not (gcfg.scene.is_symmetric_about_y0() and gcfg.robot.is_symmetric_about_y0()):
        return {}
    ys = [round(float(y), 9) + 0.0 for y in gcfg.sweep.grid.y_m]
    index = {y: i for i, y in enumerate(ys)}
    if any(-y + 0.0 not in index for y in ys):
        return {}
    lift = set(lifts)
    return {(iy, iz): (index[-ys[iy] + 0.0], iz) for iy, iz in lifts
            if ys[iy] < 0.0 and (index[-ys[iy] + 0.0], iz) in lift}


def mirrored_plan(w, negated) -> np.ndarray | None:
    """The plan vector ``w`` of a jump mirrored about Y = 0 (``negated``: the transcription's
    :meth:`~clio_reach.jump.ocp.Transcription.mirror_negated`), or None without one."""
    if w is None or len(w) == 0:
        return None
    out = np.array(w, float)
    out[negated] = -out[negated]
    return out + 0.0


def write_mirrored(gcfg, out, canonical, derived, points, mu: float, negated):
    """Write the rows of node ``derived`` at ``mu`` as the mirror images of node ``canonical``'s
    (every row, the excluded ones too; each reachable row with its mirrored plan as its warm
    start), replacing the mirrored rows stored before and every row a resume plans again; a
    row this node planned itself (a graph built with ``mirror = "no"``) stays.  Returns the
    node's :class:`~clio_reach.sweeps.graph.NodeReport` (``mirrored_from`` the canonical node;
    nothing planned, nothing solved)."""
    from ..status import RETRIED_ON_RESUME
    from .dataset import load_warm_starts, point_key
    from .graph import NodeReport, _node_store
    from .grid_chains import mirrored_row

    t0 = time.perf_counter()
    _, src = _node_store(gcfg, out, canonical, points)
    with src.lock():
        rows = src.results(mu=mu)
    plans = load_warm_starts(src.root, mu, src.config_hash)
    lat = gcfg.sweep.grid
    ncfg, store = _node_store(gcfg, out, derived, points)
    rep = NodeReport(y_m=lat.y_m[derived[0]], z_m=lat.z_m[derived[1]], mu=mu,
                     mirrored_from=(lat.y_m[canonical[0]], lat.z_m[canonical[1]]))
    with store.lock():
        mine = store.results(columns=["status", "mirrored"], mu=mu)
        keep = {point_key(r.x_m, r.y_m, r.z_m) for r in mine.itertuples()
                if not _true(r.mirrored) and str(r.status) not in RETRIED_ON_RESUME}
        new = []
        for r in rows.to_dict("records"):
            plan = plans.get(point_key(r["x_m"], r["y_m"], r["z_m"]))
            m = mirrored_row(r, lift_off=True)
            if point_key(m["x_m"], m["y_m"], m["z_m"]) in keep:
                continue
            for k in ("config_hash", "clio_reach_version", "casadi_version"):
                m.pop(k, None)   # this node's hash, the installed versions
            m["sol_w"] = mirrored_plan(plan[0], negated) if plan is not None else None
            new.append(m)
        if new:
            store.append(new, on_existing="replace")
        store.mark_fill_done(mu)
        store.compact(mu)
        final = store.results(columns=["status"], mu=mu)
        status = {point_key(r.x_m, r.y_m, r.z_m): str(r.status) for r in final.itertuples()}
    rep.reached = frozenset(k for k, s in status.items() if s == "reachable")
    rep.known = frozenset(status)
    rep.reachable = len(rep.reached)
    rep.wall_time_s = time.perf_counter() - t0
    return rep


def _true(v) -> bool:
    """A nullable boolean's value as a bool (null: False)."""
    return isinstance(v, (bool, np.bool_)) and bool(v)
