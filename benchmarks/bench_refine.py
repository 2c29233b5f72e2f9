"""Frontier refinement benchmark (issue 16): ``sweep --refine K`` against a full grid 2^K times
finer, in one run.

The slice: configs/paper.toml at one Z level (default Z = -12 m) and Y = 0 ... Y_MAX (default
3 m; the frontier at this level, the friction cone's edge, lies between Y = 1 and 2.4 m), X as
in the paper (0.377 ... 2.262 m step 0.377), mirrored about Y = 0 as the paper's sweep is.
With ``--wall``: configs/rock-wall.toml's surface grid (targets on the rough wall) at Y = -3 ... 3 m
step 1 m, Z = -15 ... -5 m step 2 m, and its wall area (Y-Z, :func:`clio_reach.sweeps.study.wall_area_m2`).
Three runs:

* the grid: that slice as is;
* the grid with ``--refine K``: the same dataset, its frontier bisected K times
  (:mod:`clio_reach.sweeps.refine`);
* the fine grid: every grid cell split into 2^K x 2^K cells (their centres, so that the fine
  grid's cells tile exactly the grid's: the same domain, the same area definition).

The table gives per run the targets planned (rows solved: the solve count), the NLP solves
(IPOPT calls, ``attempts`` of the stored rows; a refinement midpoint re-planned from its
neighbour's plan without success keeps its first row, and those re-plans, at most 2 solves each,
are counted below the table) and iterations, the wall time and the reachable area of
``clio-reach summary`` (the refined run's: :func:`clio_reach.sweeps.frontier.refined_area`),
with the refined run's area and solve count relative to the fine grid's.  Goal (issue 16): at
K = 2, |area - fine area| <= 2 % of the fine area at <= 25 % of its solve count.
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

import numpy as np

from clio_reach.config import load_config_text
from clio_reach.sweeps.frontier import grid_rows
from clio_reach.sweeps.refine import run_refine
from clio_reach.sweeps.runner import run_sweep
from clio_reach.sweeps.store import load_results
from clio_reach.sweeps.summary import summarise

ROOT = Path(__file__).resolve().parents[1]
X_LINES = [0.377 * k for k in range(1, 7)]


def _grid_text(name: str, xs, ys, z: float) -> str:
    text = (ROOT / "configs" / "paper.toml").read_text()
    grid = (f"[sweep.grid]\nx_m = [{', '.join(f'{v:.6f}' for v in xs)}]\n"
            f"y_m = [{', '.join(f'{v:.6f}' for v in ys)}]\nz_m = [{z:g}]\n")
    text = re.sub(r"\[sweep\.grid\].*\Z", grid, text, flags=re.S)
    return text.replace('name = "paper"', f'name = "{name}"')


def _wall_text(name: str, ys, zs) -> str:
    text = (ROOT / "configs" / "rock-wall.toml").read_text()
    grid = (f"[sweep.surface_grid]\ny_m = [{', '.join(f'{v:.6f}' for v in ys)}]\n"
            f"z_m = [{', '.join(f'{v:.6f}' for v in zs)}]\nstandoff_m = 0.24\n")
    text = re.sub(r"\[sweep\.surface_grid\].*\Z", grid, text, flags=re.S)
    return text.replace('name = "rock-wall"', f'name = "{name}"')


def _fine(lines, k: int) -> list:
    """The centres of every cell of ``lines`` split into 2^k (uniform ``lines``)."""
    h = float(np.diff(lines).min())
    n = 2 ** k
    return [float(v) + (i + 0.5) * h / n - h / 2 for v in lines for i in range(n)]


def _work(out) -> tuple:
    """(targets planned, NLP solves, IPOPT iterations) of the stored rows, by refine level (0, >0)."""
    df = load_results(out, columns=["status", "attempts", "iterations", "mirrored", "refine_level"])
    df = df[~df["mirrored"].astype(bool) & (df["status"] != "excluded")]
    lv = df["refine_level"].fillna(0).to_numpy(int)
    out = {}
    for name, sel in (("grid", lv == 0), ("refined", lv > 0)):
        d = df[sel]
        out[name] = (len(d), int(d["attempts"].fillna(0).sum()), int(d["iterations"].fillna(0).sum()))
    return out


def _area(df, wall: bool = False) -> float:
    """``summary``'s reachable area (X-Y), or on the wall the study's wall area (Y-Z)."""
    if wall:
        from clio_reach.sweeps.study import wall_area_m2

        return wall_area_m2(df)
    return float(summarise(df)["reachable_area_m2"].iloc[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--k", type=int, default=2, help="bisection levels (the fine grid is 2^K times finer)")
    ap.add_argument("--z", type=float, default=-12.0, help="the Z level [m]")
    ap.add_argument("--y-max", type=float, default=3.0, help="the last Y line [m]")
    ap.add_argument("--wall", action="store_true",
                    help="instead: configs/rock-wall.toml's surface grid at Y = -3 ... 3 m step 1, Z = -15 ... -5 m "
                         "step 2 (p0 at Z = -8 m is no grid node), its wall area (Y-Z)")
    a = ap.parse_args(argv)
    if a.wall:
        ys, zs = [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0], [-15.0, -13.0, -11.0, -9.0, -7.0, -5.0]
        coarse = load_config_text(_wall_text("bench-refine-wall", ys, zs), "bench-refine-wall")
        fine = load_config_text(_wall_text("bench-refine-wall-fine", _fine(ys, a.k), _fine(zs, a.k)),
                                "bench-refine-wall-fine")
        where = "configs/rock-wall.toml's surface grid, Y = -3 ... 3 m, Z = -15 ... -5 m (wall area)"
    else:
        ys = [0.25 * k for k in range(int(round(a.y_max / 0.25)) + 1)]
        coarse = load_config_text(_grid_text("bench-refine-grid", X_LINES, ys, a.z), "bench-refine-grid")
        fine = load_config_text(_grid_text("bench-refine-fine", _fine(X_LINES, a.k),
                                           [y for y in _fine(ys, a.k) if y > 0], a.z), "bench-refine-fine")
        where = f"paper slice Z = {a.z:g} m, Y = 0 ... {a.y_max:g} m (mirrored)"
    with tempfile.TemporaryDirectory() as d:
        c_out, f_out = Path(d) / "grid", Path(d) / "fine"
        t = time.perf_counter()
        run_sweep(coarse, c_out, jobs=a.jobs, progress=False)
        t_grid = time.perf_counter() - t
        area_grid = _area(grid_rows(load_results(c_out)), a.wall)
        t = time.perf_counter()
        (rr,) = run_refine(coarse, c_out, a.k, jobs=a.jobs, progress=False)
        t_ref = time.perf_counter() - t
        area_ref = _area(load_results(c_out), a.wall)
        w = _work(c_out)
        t = time.perf_counter()
        run_sweep(fine, f_out, jobs=a.jobs, progress=False)
        t_fine = time.perf_counter() - t
        area_fine = _area(load_results(f_out), a.wall)
        wf = _work(f_out)["grid"]
    g, r = w["grid"], w["refined"]
    both = tuple(x + y for x, y in zip(g, r))
    runs = [("grid", g, t_grid, area_grid), (f"grid + --refine {a.k}", both, t_grid + t_ref, area_ref),
            (f"fine grid ({2 ** a.k}x)", wf, t_fine, area_fine)]
    print(f"\n## Frontier refinement: {where}, {a.jobs} job(s)\n")
    print("| run | targets planned | % of fine | NLP solves | IPOPT iterations | wall [s] | area [m²] | area vs fine |")
    print("|---|---|---|---|---|---|---|---|")
    for name, (n, att, its), wall, area in runs:
        print(f"| {name} | {n} | {100 * n / wf[0]:.1f} % | {att} | {its} | {wall:.1f} | {area:.4f} | "
              f"{100 * (area - area_fine) / area_fine:+.2f} % |")
    print(f"\nrefinement alone: {r[0]} targets ({r[1]} NLP solves, {r[2]} iterations) in {t_ref:.1f} s, "
          f"plus {rr.replanned_now} re-planned from the reachable end's plan ({rr.replanned_reached} reached; "
          "not in the NLP solves above: at most 2 each)")
    ok_area = abs(area_ref - area_fine) <= 0.02 * area_fine
    ok_cost = both[0] <= 0.25 * wf[0]
    print(f"goal area within 2 % of the fine grid's: {'met' if ok_area else 'NOT met'} "
          f"({100 * (area_ref - area_fine) / area_fine:+.2f} %; the grid alone: "
          f"{100 * (area_grid - area_fine) / area_fine:+.2f} %)")
    print(f"goal <= 25 % of the fine grid's solve count: {'met' if ok_cost else 'NOT met'} "
          f"({100 * both[0] / wf[0]:.1f} % of targets, {100 * both[1] / wf[1]:.1f} % of NLP solves)")


if __name__ == "__main__":
    main()
