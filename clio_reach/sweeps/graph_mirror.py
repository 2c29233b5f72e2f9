"""A jump graph's mirrored lift-off nodes: on a wall and a robot unchanged by Y -> -Y, the node at
(-Y, Z) is the mirror image of the node at (Y, Z), and so is every jump from it.

Notation: M = diag(1, -1, 1) [-], the mirror about the plane Y = 0.  A jump p0 -> pf [m] with the
plan w (states, push, winch forces, tf) is mirrored into M p0 -> M pf with the plan of
:meth:`~clio_reach.jump.ocp.Transcription.mirror_negated` (Y, V_Y, Fut and the patch's first
offset negated): the same forces, energies, tf, clearances and landing error, by the symmetry
of the equations of motion and of every constraint.  So where the scene's surfaces and the
robot's anchors are symmetric about Y = 0 (the sweep's rule,
:func:`clio_reach.sweeps.grid_chains.mirror_allowed`) and the lattice's Y values are too, a graph
builds only the nodes at Y >= 0, and the nodes at Y < 0 whose mirror image is a lift-off node
(:func:`mirror_pairs`) are written from them (:func:`write_mirrored`); a node on Y = 0, its own
mirror image, plans its targets at Y >= 0 and the others are written from them
(:func:`mirror_half`).  Every such row is marked ``mirrored``, each reachable one with the
mirrored plan (no multipliers) as its warm start.  ``[sweep] mirror = "no"`` plans every node.
The sweep mirrors a grid's targets about a lift-off point on Y = 0
the same way (:func:`clio_reach.sweeps.grid_chains.mirrored_row`).
"""

from __future__ import annotations

import numpy as np

from ..config import grid_y_m


def mirrors(cfg) -> bool:
    """Whether ``cfg``'s graph mirrors: its jumps may be mirrored
    (:func:`~clio_reach.sweeps.grid_chains.mirror_allowed`) and its lattice's Y values are
    symmetric about 0."""
    from .grid_chains import mirror_allowed

    ys = {grid_y_m(y) for y in cfg.graph.y_m}
    return mirror_allowed(cfg) and all(-y + 0.0 in ys for y in ys)


def mirror_pairs(cfg, lifts) -> dict:
    """{(iy, iz) of a node at Y < 0: (iy', iz), the node at -Y it mirrors} over the lift-off nodes
    ``lifts`` (both ends among them) where ``cfg``'s graph mirrors (:func:`mirrors`); else {}."""
    if not mirrors(cfg):
        return {}
    ys = [grid_y_m(y) for y in cfg.graph.y_m]
    index = {y: i for i, y in enumerate(ys)}
    lift = set(lifts)
    return {(iy, iz): (index[-ys[iy] + 0.0], iz) for iy, iz in lifts
            if ys[iy] < 0.0 and (index[-ys[iy] + 0.0], iz) in lift}


def plane_nodes(cfg, lifts) -> set:
    """The lift-off nodes (iy, iz) of ``lifts`` on the plane Y = 0, each its own mirror image,
    where ``cfg``'s graph mirrors (:func:`mirrors`; :func:`mirror_half`); else none."""
    if not mirrors(cfg):
        return set()
    return {(iy, iz) for iy, iz in lifts if grid_y_m(cfg.graph.y_m[iy]) == 0.0}


def mirrored_plan(w, negated) -> np.ndarray | None:
    """The plan vector ``w`` of a jump mirrored about Y = 0 (``negated``: the transcription's
    :meth:`~clio_reach.jump.ocp.Transcription.mirror_negated`), or None without one."""
    if w is None or len(w) == 0:
        return None
    out = np.array(w, float)
    out[negated] = -out[negated]
    return out + 0.0


def write_mirrored(src, store, mu: float, negated) -> dict:
    """Write the rows of the node of ``store`` at ``mu`` as the mirror images of the rows of the
    node of ``src`` (two :class:`~clio_reach.sweeps.store.SweepStore`: :func:`write_images`),
    then compact it.  Returns its {point key: status}."""
    from .dataset import load_warm_starts

    with src.lock():
        rows = src.results(mu=mu)
    plans = load_warm_starts(src.root, mu, src.config_hash)
    with store.lock():
        write_images(store, rows, plans, mu, negated)
        store.mark_fill_done(mu)
        store.compact(mu)
        return statuses(store, mu)


def mirror_half(store, mu: float, negated) -> None:
    """On a node on the plane Y = 0 (its own mirror image), which plans only the targets at
    Y >= 0: the rows of its targets at Y < 0 written as the mirror images of those at Y > 0
    (:func:`write_images`; the store's lock held)."""
    from .dataset import load_warm_starts

    rows = store.results(mu=mu)
    rows = rows[(rows["y_m"] > 0.0) & ~rows["mirrored"].fillna(False).astype(bool)]
    write_images(store, rows, load_warm_starts(store.root, mu, store.config_hash), mu, negated)


def write_images(store, rows, plans, mu: float, negated) -> None:
    """Append to ``store`` (its lock held) the mirror images of ``rows`` (a DataFrame of a node's
    rows at ``mu``, the excluded ones too; ``plans``: their warm starts by point key), each
    reachable one with its mirrored plan as its warm start, replacing the mirrored rows stored
    before and every row a resume plans again; a row the store's node planned itself (a graph
    built with ``mirror = "no"``) stays."""
    from ..status import RETRIED_ON_RESUME
    from .dataset import point_key
    from .grid_chains import mirrored_row

    mine = store.results(columns=["status", "mirrored"], mu=mu)
    mine = mine[~mine["mirrored"].fillna(False).astype(bool) & ~mine["status"].isin(RETRIED_ON_RESUME)]
    keep = {point_key(r.x_m, r.y_m, r.z_m) for r in mine.itertuples()}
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


def statuses(store, mu) -> dict:
    """{point key: status} of the rows stored at ``mu`` (the store's lock held)."""
    from .dataset import point_key

    df = store.results(columns=["status"], mu=mu)
    return {point_key(r.x_m, r.y_m, r.z_m): str(r.status) for r in df.itertuples()}
