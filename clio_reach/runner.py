"""The sweep's client: schedules chains and hole-filling rounds on workers, writes the store.

Only this process writes results (one atomic Parquet file per finished chain and per
hole-filling round), so a killed sweep leaves complete files only and ``--resume`` skips what
is stored.  Workers are joblib/loky processes (or Dask workers through joblib's Dask backend).
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field

import numpy as np

from .config import Config
from .store import SweepStore, load_results, target_key
from .sweep import (default_jobs, fill_holes, grid_neighbours, make_chains, mirrored_row,
                    run_chain, sweep_axes)


@dataclass
class MuReport:
    mu: float
    targets: int = 0
    solved_now: int = 0
    reachable: int = 0
    failed: int = 0
    holes_closed: int = 0
    warm_started: int = 0
    median_solve_time_s: float = math.nan
    wall_time_s: float = 0.0
    rounds: int = 0


@dataclass
class SweepReport:
    out: str
    per_mu: list = field(default_factory=list)
    wall_time_s: float = 0.0
    jobs: int = 1


def _steps(values):
    v = np.unique(np.round(values, 6))
    d = np.diff(v)
    return float(d.min()) if d.size else 1.0


@contextmanager
def _backend(backend: str, scheduler: str):
    if backend != "dask":
        yield "loky"
        return
    import joblib
    from dask.distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler)
        cluster = None
    else:
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=None, host="127.0.0.1")
        client = Client(cluster)
    try:
        with joblib.parallel_config(backend="dask"):
            yield "dask"
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_sweep(cfg: Config, out, jobs: int = 0, fresh: bool = False, progress: bool = True,
              backend: str | None = None, scheduler: str | None = None, echo=print) -> SweepReport:
    """Run (or resume) the sweep a config describes into the dataset folder ``out``."""
    from joblib import Parallel, delayed

    jobs = default_jobs(jobs or cfg.sweep.jobs)
    backend = backend or cfg.sweep.backend
    scheduler = cfg.sweep.scheduler if scheduler is None else scheduler
    store = SweepStore(out, cfg.result_hash(), cfg.source_text, cfg.name, fresh=fresh)
    report = SweepReport(out=str(out), jobs=jobs)
    t_sweep = time.perf_counter()
    xs, ys, zs, mirror = sweep_axes(cfg)
    chains, excluded = make_chains(cfg, xs, ys, zs)
    steps = (_steps(xs), _steps(ys), _steps(zs))
    text, name = cfg.source_text, cfg.name
    with store.lock(), _backend(backend, scheduler) as be:
        n_jobs = jobs if be == "loky" else -1
        parallel = Parallel(n_jobs=n_jobs, backend=be if be == "loky" else None,
                            return_as="generator_unordered", batch_size=1)
        done = store.done_keys()
        solutions: dict = {}  # mu -> {key3: (w, lam_x, lam_g)} of reachable, non-mirrored rows
        for mu in cfg.sweep.mu:
            t_mu = time.perf_counter()
            rep = MuReport(mu=mu)
            # excluded targets: one row each, never solved
            ex_rows = []
            for p, why in excluded:
                for q in ([p] + ([np.array([p[0], -p[1], p[2]])] if mirror and p[1] > 0 else [])):
                    if target_key(mu, *q) not in done:
                        ex_rows.append(_excluded_row(cfg, q, mu, why, mirrored=q is not p))
            if ex_rows:
                store.append(ex_rows, on_existing="skip")
            # seeds from the nearest mu already done
            solutions[mu] = _stored_solutions(out, mu)
            seed_mu = _nearest_done(mu, [m for m in solutions if m != mu and solutions[m]])
            seeds = solutions.get(seed_mu, {}) if seed_mu is not None else {}
            pending = [c for c in chains if any(target_key(mu, *p) not in done for p in c)]
            rep.targets = sum(len(c) for c in chains) * (2 if mirror else 1)
            tasks = [delayed(run_chain)(text, name, mu, c, [seeds.get(_k3(p)) for p in c]) for c in pending]
            bar = _bar(progress, sum(len(c) for c in pending), f"mu={mu:g}")
            times = []
            try:
                for result in parallel(tasks):
                    rows = []
                    for row, sol in result:
                        rows.append(row)
                        times.append(row.get("solve_time_s") or 0.0)
                        rep.solved_now += 1
                        if (row.get("warm_start") or "").startswith(("chain", "mu_seed")):
                            rep.warm_started += 1
                        if sol is not None:
                            solutions[mu][_k3(row)] = sol
                        if mirror and row["y_m"] > 0:
                            rows.append(mirrored_row(row))
                    store.append(rows, on_existing="skip")
                    if bar:
                        bar.update(len(result))
                        bar.set_postfix(reachable=len(solutions[mu]))
            finally:
                if bar:
                    bar.close()
            # hole filling, Jacobi rounds
            rep.holes_closed, rep.rounds = _fill_holes(cfg, store, out, mu, parallel, solutions[mu],
                                                       steps, mirror, jobs, text, name, progress)
            df = load_results(out, mu=mu)
            rep.reachable = int((df["status"] == "reachable").sum())
            rep.failed = int(df["status"].isin(["failed", "unverified", "error"]).sum())
            rep.targets = len(df)
            if times:
                rep.median_solve_time_s = float(np.median(times))
            rep.wall_time_s = time.perf_counter() - t_mu
            report.per_mu.append(rep)
    report.wall_time_s = time.perf_counter() - t_sweep
    return report


def _fill_holes(cfg, store, out, mu, parallel, sols, steps, mirror, jobs, text, name, progress):
    from joblib import delayed

    df = load_results(out, mu=mu)
    df = df[~df["mirrored"].fillna(False).astype(bool)]
    status = {(_r(r.x_m), _r(r.y_m), _r(r.z_m)): r.status for r in df.itertuples()}
    tried: set = set()
    closed, rounds = 0, 0
    while True:
        holes = []
        for key in sorted(status):
            if status[key] in ("reachable", "excluded"):
                continue
            nbrs = [(f"fill:{n[0]:g},{n[1]:g},{n[2]:g}", sols[n]) for n in grid_neighbours(key, steps)
                    if n in sols and status.get(n) == "reachable" and (key, n) not in tried]
            for n in grid_neighbours(key, steps):
                if n in sols:
                    tried.add((key, n))
            if nbrs:
                holes.append((np.array(key), nbrs))
        if not holes:
            return closed, rounds
        rounds += 1
        chunks = [holes[i::max(1, jobs * 2)] for i in range(max(1, jobs * 2))]
        tasks = [delayed(fill_holes)(text, name, mu, ch) for ch in chunks if ch]
        rows, new = [], {}
        bar = _bar(progress, len(holes), f"mu={mu:g} fill {rounds}")
        for result in parallel(tasks):
            for row, sol in result:
                if row is not None:
                    rows.append(row)
                    new[_k3(row)] = sol
                    if mirror and row["y_m"] > 0:
                        rows.append(mirrored_row(row))
            if bar:
                bar.update(len(result))
        if bar:
            bar.close()
        if not rows:
            return closed, rounds
        store.append(rows, on_existing="replace")  # one atomic file per round
        for k, sol in new.items():
            sols[k] = sol
            status[k] = "reachable"
        closed += len(new)


def _excluded_row(cfg: Config, p, mu, why, mirrored=False):
    from .sweep import _base_row

    row = _base_row(cfg, cfg.p0_m, p, mu)
    row.update(status="excluded", reason=why, mirrored=bool(mirrored), attempts=0, iterations=0,
               solve_time_s=0.0)
    return row


def _r(v):
    return round(float(v), 6) + 0.0


def _k3(p):
    if isinstance(p, dict):
        return (_r(p["x_m"]), _r(p["y_m"]), _r(p["z_m"]))
    return (_r(p[0]), _r(p[1]), _r(p[2]))


def _stored_solutions(out, mu) -> dict:
    try:
        df = load_results(out, mu=mu)
    except Exception:  # noqa: BLE001 - an empty or new dataset has no solutions yet
        return {}
    sols = {}
    for r in df.itertuples():
        if r.status == "reachable" and not bool(r.mirrored) and r.sol_w is not None and len(r.sol_w):
            sols[(_r(r.x_m), _r(r.y_m), _r(r.z_m))] = (np.asarray(r.sol_w), np.asarray(r.sol_lam_x),
                                                       np.asarray(r.sol_lam_g))
    return sols


def _nearest_done(mu, done_mus):
    if not done_mus:
        return None
    return min(done_mus, key=lambda m: (abs(m - mu), m))


def _bar(progress, total, desc):
    if not progress or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="target", leave=True, dynamic_ncols=True)


def format_report(report: SweepReport) -> str:
    lines = [f"{'mu':>5} {'targets':>8} {'reachable':>10} {'failed':>7} {'solved now':>10} "
             f"{'warm %':>7} {'holes closed':>12} {'median solve [s]':>16} {'wall [s]':>9}"]
    for r in report.per_mu:
        warm = 100.0 * r.warm_started / r.solved_now if r.solved_now else math.nan
        lines.append(f"{r.mu:>5g} {r.targets:>8d} {r.reachable:>10d} {r.failed:>7d} {r.solved_now:>10d} "
                     f"{warm:>7.1f} {r.holes_closed:>12d} {r.median_solve_time_s:>16.4f} {r.wall_time_s:>9.1f}")
    lines.append(f"total wall time {report.wall_time_s:.1f} s with {report.jobs} job(s); results in {report.out}")
    return "\n".join(lines)
