"""The NLP of every shipped config, row for row: golden fingerprints in tests/data/nlp_golden.json.

For every config in configs/ (and each value of its ``[sweep.study]``), every NLP the planner and a
sweep build from it -- the fine transcription (``ocp.n_intervals``) and the screening one
(``sweep.screen_intervals``), each in its full and its *far* variant, with the grid's landing
patch when it has one, and fatrop's stage-wise layout when ``solver = "fatrop"`` -- is built and
fingerprinted: the SHA-256 of CasADi's serialisation of (x, p) -> (f, g), of its bounds (lbx,
ubx, lbg, ubg, with the hard-terminal and the miss-distance bounds), of its index maps (tf, the
push, the winch forces, the states at the nodes, the far rows, the stages), of the cost terms
and the parameter vector of one solve, the cold starts x0 of one target (pendulum, wind-in: by
three seeded projections); and, robust to a CasADi upgrade that changes the
serialisation format, f and g at three seeded points (f itself, g by three seeded projections
and its row count). A handful of variants that no shipped config uses (collocation, the
Gaussian pulse, RK4 substeps, the mid-jump clearance, the 3-D push) are fingerprinted too.

The golden data were generated from the code before build_transcription was split (3212294);
``python -m tests.test_nlp_identity --write`` regenerates them (only when an NLP is meant to
change: say which and why in the commit).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "data" / "nlp_golden.json"
CONFIGS = sorted((ROOT / "configs").glob("*.toml"))
N_POINTS = 3
N_PROJECTIONS = 3


def _sha(*parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, str):
            h.update(p.encode())
        else:
            h.update(np.ascontiguousarray(np.asarray(p, dtype=float)).tobytes())
        h.update(b"\0")
    return h.hexdigest()[:20]


def _evaluations(nlp: dict, seed: int) -> dict:
    """f and the projections of g at N_POINTS seeded points (x, p) in [0.2, 1.2]."""
    fn = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    rng = np.random.default_rng(seed)
    n_x, n_p = int(nlp["x"].numel()), int(nlp["p"].numel())
    f_vals, g_proj = [], []
    for _ in range(N_POINTS):
        x, p = rng.uniform(0.2, 1.2, n_x), rng.uniform(0.2, 1.2, n_p)
        f, g = fn(x, p)
        g = np.asarray(g, float).ravel()
        f_vals.append(float(f))
        r = rng.uniform(-1.0, 1.0, (N_PROJECTIONS, g.size))
        g_proj.append([float(v) for v in r @ np.nan_to_num(g, nan=7.0, posinf=1e300, neginf=-1e300)])
    return {"f": f_vals, "g_projections": g_proj}


def _nlp_fingerprint(nlp: dict, seed: int) -> dict:
    oracle = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    return {"n_x": int(nlp["x"].numel()), "n_g": int(nlp["g"].numel()), "n_p": int(nlp["p"].numel()),
            "serialised": _sha(oracle.serialize()), **_evaluations(nlp, seed)}


def _ints(*arrays) -> str:
    return _sha(*[np.asarray(-1 if a is None else a, dtype=float).ravel() for a in arrays])


def transcription_fingerprint(js, tr, seed: int) -> dict:
    """The fingerprint of one transcription ``tr`` of the JumpSolver ``js``."""
    lb_hard, ub_hard = js.bounds_g("hard")
    lb_miss, ub_miss = js.bounds_g("miss")
    costs = ca.Function("costs", [tr.nlp["x"], tr.nlp["p"]], [ca.vertcat(*[ca.SX(c) for c in tr.cost_terms])])
    return {
        **_nlp_fingerprint(tr.nlp, seed),
        "bounds": _sha(tr.lbw, tr.ubw, tr.lbg_base, tr.ubg_base),
        "mode_bounds": _sha(lb_hard, ub_hard, lb_miss, ub_miss),
        "layout": _ints(tr.idx_tf, tr.idx_fun, tr.idx_fut, tr.idx_fub, tr.idx_fr, tr.idx_states,
                        tr.interval_of_node, tr.idx_patch, tr.far_rows, tr.boundary_nodes, tr.gap_rows,
                        [tr.g_terminal.start, tr.g_terminal.stop], tr.force_scale_fr, tr.force_scale_fu,
                        tr.n_surfaces),
        "node_time": _sha(np.asarray(tr.node_time(1.0)).ravel(), np.asarray(tr.node_time(2.5)).ravel()),
        "cost_terms": _sha(costs.serialize()),
    }


def stage_fingerprint(L, seed: int) -> dict:
    return {**_nlp_fingerprint(L.nlp, seed),
            "layout": _ints(L.N, L.nx, L.nu, L.ng, L.z_src, L.w_pos, L.row_pos, L.row_sign),
            "bounds": _sha(L.lbz, L.ubz)}


def planner_fingerprints(cfg, n_intervals: int, seed: int) -> dict:
    """The fingerprints of the NLPs of the planner of ``cfg`` on ``n_intervals`` intervals."""
    from clio_reach.config import make_planner

    c = dataclasses.replace(cfg, ocp=dataclasses.replace(cfg.ocp, n_intervals=n_intervals))
    planner = make_planner(c)
    js = planner.solver
    out = {"full": transcription_fingerprint(js, js.tr, seed),
           "far": transcription_fingerprint(js, js.far_transcription(), seed + 1)}
    # the parameter vector of one solve (its layout): the config's lift-off point, a target
    q = _target(cfg)
    p0 = planner.centre_of_mass(cfg.p0_m)
    pf = planner.centre_of_mass(q)
    frame = planner.frame(p0)
    thr = planner.thresholds(p0, pf)
    out["parameters"] = _sha(js.parameters(p0, pf, 0.7, frame.normal, frame.tangent, thr, "hard"),
                             js.parameters(p0, pf, 0.7, frame.normal, frame.tangent, thr, "miss"))
    out["guesses"] = guess_fingerprint(planner, cfg.p0_m, q, seed)
    if cfg.ocp.solver == "fatrop":
        for far in (False, True):
            L = js.layout(far)
            out["stages_far" if far else "stages_full"] = None if L is None else stage_fingerprint(L, seed + 2)
    return out


def _target(cfg):
    """A target of the config: its box grid's middle one, or its first experiment's."""
    from clio_reach.physics.targets import SurfaceGrid

    grid = cfg.sweep.grid
    if grid is not None and not isinstance(grid, SurfaceGrid):
        return grid.targets()[len(grid) // 2]
    return np.asarray(cfg.experiments[0].target_m if cfg.experiments else [0.5, 1.0, -10.0], float)


def guess_fingerprint(planner, p0_m, q, seed: int) -> dict:
    """The cold starts (the decision vectors x0 the planner starts from) of one target, each by
    its size and three seeded projections."""
    from clio_reach.jump.guess import pendulum_guess, wind_in_guess

    js = planner.solver
    p0, pf = planner.centre_of_mass(p0_m), planner.centre_of_mass(q)
    frame = planner.frame(p0)
    rng = np.random.default_rng(seed)
    out = {}
    for name, make in (("pendulum", pendulum_guess), ("wind_in", wind_in_guess)):
        w0 = np.asarray(make(js, p0, pf, frame.normal, frame.tangent, 0.7), float)
        r = rng.uniform(-1.0, 1.0, (N_PROJECTIONS, w0.size))
        out[name] = {"n": int(w0.size), "w0_projections": [float(v) for v in r @ w0]}
    return out


def config_variants(path: Path) -> list:
    """[(name, Config)]: the config, or each value's of its study."""
    from clio_reach.config import load_config

    cfg = load_config(path)
    if cfg.study is None:
        return [(path.stem, cfg)]
    try:
        from clio_reach.sweeps.study import variant_configs
    except ImportError:  # pragma: no cover - the study moved into config/
        from clio_reach.config import variant_configs
    return [(f"{path.stem}[{v!r}]", c) for v, c in variant_configs(cfg)]


def config_fingerprints(path: Path) -> dict:
    out = {}
    for name, cfg in config_variants(path):
        seed = int(hashlib.sha256(name.encode()).hexdigest()[:6], 16)
        for n in dict.fromkeys((cfg.ocp.n_intervals, cfg.sweep.screen_intervals)):
            out[f"{name} N={n}"] = planner_fingerprints(cfg, n, seed + n)
    return out


# variants no shipped config uses: (name, config file, [ocp] changes, [robot.leg] changes)
EXTRA = {
    "collocation-d3": ("paper.toml", {"transcription": "collocation", "degree": 3, "n_intervals": 12}, {}),
    "collocation-d2-gaussian": ("paper.toml", {"transcription": "collocation", "degree": 2, "n_intervals": 12,
                                               "impulse_model": "gaussian", "tf_min_s": 0.6}, {}),
    "shooting-gaussian-substeps": ("paper.toml", {"n_intervals": 12, "impulse_model": "gaussian", "substeps": 2,
                                                  "tf_min_s": 0.6}, {}),
    "shooting-mid-clearance": ("paper.toml", {"n_intervals": 11, "mid_jump_clearance_m": 0.3}, {}),
    "collocation-box-two-ropes": ("two-ropes.toml", {"transcription": "collocation", "degree": 2,
                                                     "n_intervals": 10, "tf_min_s": 0.5}, {}),
    "collocation-fraction": ("paper-authors.toml", {"transcription": "collocation", "degree": 2,
                                                    "n_intervals": 10}, {}),
    "shooting-3d-push": ("paper.toml", {"n_intervals": 10}, {"push": "3d"}),
}


def extra_fingerprints(name: str) -> dict:
    import tomllib

    from clio_reach.config import parse_config

    file, ocp, robot = EXTRA[name]
    data = tomllib.loads((ROOT / "configs" / file).read_text())
    ocp = dict(ocp)
    leg = data.setdefault("robot", {}).setdefault("leg", {})  # the robot's one syntax: the pulse is the leg's
    if "impulse_model" in ocp:
        leg["pulse"] = ocp.pop("impulse_model")
    data.setdefault("ocp", {}).update(ocp)
    leg.update(robot)
    data.get("sweep", {}).pop("study", None)
    cfg = parse_config(data, name)
    seed = int(hashlib.sha256(name.encode()).hexdigest()[:6], 16)
    return {f"{name} N={cfg.ocp.n_intervals}": planner_fingerprints(cfg, cfg.ocp.n_intervals, seed)}


def all_fingerprints() -> dict:
    out = {}
    for path in CONFIGS:
        out[path.name] = config_fingerprints(path)
    for name in EXTRA:
        out[f"extra:{name}"] = extra_fingerprints(name)
    return out


def _golden() -> dict:
    return json.loads(GOLDEN.read_text())


def compare(got: dict, want: dict, same_casadi: bool, where: str = "") -> list:
    """The differences between two fingerprints (nested dicts) as lines."""
    diffs = []
    for key in sorted(set(got) | set(want)):
        w = f"{where}/{key}"
        if key not in got or key not in want:
            diffs.append(f"{w}: only in {'the golden data' if key in want else 'this build'}")
        elif isinstance(want[key], dict):
            diffs += compare(got[key], want[key], same_casadi, w)
        elif key in ("f", "g_projections", "w0_projections"):
            a, b = np.asarray(got[key], float), np.asarray(want[key], float)
            if a.shape != b.shape or not np.allclose(a, b, rtol=1e-9, atol=1e-12, equal_nan=True):
                diffs.append(f"{w}: {got[key]} != {want[key]}")
        elif key == "serialised" and not same_casadi:
            continue  # another CasADi may serialise differently: the evaluations decide
        elif got[key] != want[key]:
            diffs.append(f"{w}: {got[key]!r} != {want[key]!r}")
    return diffs


def _check(name: str, got: dict):
    golden = _golden()
    same = golden["casadi"] == ca.__version__
    diffs = compare(got, golden["fingerprints"][name], same, name)
    assert not diffs, "the NLP changed:\n" + "\n".join(diffs[:40])


@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_shipped_config_nlps_unchanged(path):
    _check(path.name, config_fingerprints(path))


@pytest.mark.parametrize("name", sorted(EXTRA))
def test_other_variants_unchanged(name):
    _check(f"extra:{name}", extra_fingerprints(name))


def test_golden_covers_every_shipped_config():
    assert set(_golden()["fingerprints"]) == {p.name for p in CONFIGS} | {f"extra:{n}" for n in EXTRA}


def test_one_changed_row_is_caught():
    """The fingerprint sees a change of one row's bound by 1e-9 and of one row's expression."""
    from clio_reach.config import load_config, make_planner

    cfg = load_config(ROOT / "configs" / "small.toml")
    js = make_planner(cfg).solver
    tr = js.tr
    base = transcription_fingerprint(js, tr, 5)
    ub = tr.ubg_base.copy()
    ub[np.flatnonzero(np.isfinite(ub))[-1]] += 1e-9
    moved = dataclasses.replace(tr, ubg_base=ub)
    assert compare(transcription_fingerprint(js, moved, 5), base, True)
    g = tr.nlp["g"]
    row = tr.n_g // 2
    changed = ca.vertcat(g[:row], g[row] * (1 + 1e-7), g[row + 1:])
    tr2 = dataclasses.replace(tr, nlp={**tr.nlp, "g": changed})
    diffs = compare(transcription_fingerprint(js, tr2, 5), base, False)  # the evaluations alone
    assert any("g_projections" in d for d in diffs)


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python -m tests.test_nlp_identity --write")
    GOLDEN.write_text(json.dumps({"casadi": ca.__version__, "fingerprints": all_fingerprints()}, indent=1,
                                 sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
