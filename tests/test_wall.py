"""Rough rock walls (height maps), surfaces as data, targets on a surface and the landing rule."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from clio_reach.config import load_config_text, make_planner
from clio_reach.errors import InputError
from clio_reach.physics.heightmap import HeightMap, ReliefSpec, generate_relief
from clio_reach.sweeps.runner import run_sweep
from clio_reach.physics.scene import Plane, Scene, Wall, lift_off_frame
from clio_reach.jump.simulate import _dense_positions, replay_plan
from clio_reach.sweeps.store import load_results
from clio_reach.sweeps.grid_chains import make_chains, sweep_axes

from .conftest import ROOT

BASE = """
name = "{name}"
[ocp]
n_intervals = 12
transcription = "shooting"
[checks]
wall_clearance_m = {clearance}
landing_radius_m = 0.3
{wall}
[jump]
{jump}
[sweep]
mu = [0.7]
{grid}
"""

ROUGH = """
[scene.wall]
kind = "heightmap"
[scene.wall.generate]      # the wall of configs/rock-wall.toml
y_range_m = [-6.0, 6.0]
z_range_m = [-24.0, -2.0]
spacing_m = 0.25
depth_m = 0.6
roughness_m = 0.05
ridges = 2
bulges = 6
seed = 12
"""

SURFACE_GRID = """
[sweep.surface_grid]
y_m = [-2.0, -1.0, 0.0]
z_m = [-12.0, -10.0]
standoff_m = 0.24
"""


def _cfg(wall="", jump="p0_on_wall = { y_m = 0.0, z_m = -8.0, standoff_m = 0.24 }", grid=SURFACE_GRID,
         clearance=0.0, name="wall-test"):
    return load_config_text(BASE.format(name=name, wall=wall, jump=jump, grid=grid, clearance=clearance))


def _wall_file(tmp_path, name, **arrays):
    path = tmp_path / name
    np.savez(path, **arrays)
    return path


def _good_arrays(ny=6, nz=7):
    y, z = np.linspace(-2, 2, ny), np.linspace(-12, -2, nz)
    return dict(y_m=y, z_m=z, x_m=np.zeros((ny, nz)))


# --- the generator and the interpolant --------------------------------------------------------


def test_the_same_seed_gives_the_same_wall_on_every_machine():
    spec = ReliefSpec(y_range_m=(-2.0, 2.0), z_range_m=(-6.0, -2.0), spacing_m=0.5, seed=3)
    y, z, x = generate_relief(spec)
    w = HeightMap(y, z, x)
    # the checksum of the heights rounded to 1 nm: fixed by numpy's PCG64 stream and the code
    assert w.checksum() == HeightMap(*generate_relief(spec)).checksum() == "8e1c6f483c5e2e09"
    assert HeightMap(*generate_relief(ReliefSpec(**{**spec.__dict__, "seed": 4}))).checksum() != w.checksum()
    assert x.max() == 0.0 and x.min() < -0.3  # relief behind the plane X = 0, ridges and bulges ~depth_m


def test_a_generated_wall_its_lift_off_point_and_hash_are_the_same_bits_on_every_cpu():
    """numpy's exp and sums take other code paths on an AVX-512 CPU than on one without: the
    heights are rounded to 1 nm, so that the wall, p0 on it and the result hash are the same
    bits everywhere (here: this CPU's best SIMD paths against numpy's baseline ones)."""
    prog = ("import hashlib; from clio_reach.config import load_config; "
            "c = load_config('configs/rock-wall-two-ropes.toml'); "
            "print(hashlib.sha256(c.scene.wall.x_m.tobytes()).hexdigest(), repr(c.p0_m), c.result_hash())")
    outs = set()
    for disabled in ("", "AVX512_ICL AVX512_SPR X86_V4 X86_V3"):
        env = {**__import__("os").environ, "NPY_DISABLE_CPU_FEATURES": disabled}
        run = subprocess.run([sys.executable, "-W", "ignore", "-c", prog], cwd=ROOT, env=env,
                             capture_output=True, text=True, check=True)
        outs.add(run.stdout.strip().splitlines()[-1])
    assert len(outs) == 1, outs
    x = generate_relief(ReliefSpec(seed=5))[2]
    assert np.array_equal(x, np.round(x, 9))


def test_a_dataset_stored_before_the_heights_were_rounded_resumes_under_its_hash(tmp_path):
    from clio_reach.config import load_config
    from clio_reach.sweeps.store import SweepStore, resolve_config_hash

    cfg = load_config(ROOT / "configs" / "rock-wall.toml")
    unrounded = cfg._unrounded_wall_hashes()
    assert len(unrounded) == 2 and set(unrounded) <= set(cfg.earlier_result_hashes())
    assert cfg.result_hash() not in cfg.earlier_result_hashes()
    paper = load_config(ROOT / "configs" / "paper.toml")
    assert paper._unrounded_wall_hashes() == ()   # a plane wall
    old = tmp_path / "old"
    with SweepStore(old, unrounded[0], cfg.source_text, cfg.name).lock():   # writes its metadata
        pass
    assert resolve_config_hash(old, cfg) == unrounded[0]


def test_the_spline_passes_through_the_data_and_stays_within_its_stated_bound():
    y, z, x = generate_relief(ReliefSpec(y_range_m=(-3.0, 3.0), z_range_m=(-10.0, -4.0), spacing_m=0.25,
                                         depth_m=0.8, roughness_m=0.1, seed=5))
    w = HeightMap(y, z, x)
    Y, Z = np.meshgrid(y, z, indexing="ij")
    assert np.max(np.abs(w.height(Y, Z) - x)) < 1e-9
    rng = np.random.Generator(np.random.PCG64(0))
    py, pz = rng.uniform(y[0], y[-1], 4000), rng.uniform(z[0], z[-1], 4000)
    from scipy.interpolate import RegularGridInterpolator

    bilinear = RegularGridInterpolator((y, z), x)(np.c_[py, pz])
    dev = np.max(np.abs(w.height(py, pz) - bilinear))
    assert 0 < dev <= w.spline_bound_m()
    # CasADi evaluates the same surface symbolically (what the OCP constrains)
    import casadi as ca

    p = ca.SX.sym("p", 3)
    f = ca.Function("d", [p], [w.signed_distance(p, sqrt=ca.sqrt)])
    q = np.array([0.3, py[0], pz[0]])
    assert float(f(q)) == pytest.approx(float(w.signed_distance(q)), abs=1e-12)


def test_csv_and_npz_files_give_the_same_wall(tmp_path):
    y, z, x = generate_relief(ReliefSpec(y_range_m=(-2.0, 2.0), z_range_m=(-6.0, -2.0), spacing_m=0.5, seed=3))
    _wall_file(tmp_path, "w.npz", y_m=y, z_m=z, x_m=x)
    lines = ["z_m\\y_m," + ",".join(f"{v:.12g}" for v in y)]
    for j in reversed(range(z.size)):  # top row first, as the wall is seen
        lines.append(f"{z[j]:.12g}," + ",".join(f"{v:.17g}" for v in x[:, j]))
    (tmp_path / "w.csv").write_text("\n".join(lines) + "\n")
    walls = [_cfg(wall=f'[scene.wall]\nkind = "heightmap"\nfile = "{tmp_path / n}"',
                  jump="p0_on_wall = { y_m = 0.0, z_m = -4.0, standoff_m = 0.24 }", grid="").scene.wall for n in ("w.npz", "w.csv")]
    assert walls[0].checksum() == walls[1].checksum() == HeightMap(y, z, x).checksum()


@pytest.mark.parametrize("case, arrays, field, words", [
    ("NaN", lambda a: {**a, "x_m": np.where(np.eye(6, 7) > 0, np.nan, 0.0)}, "x_m", "non-finite"),
    ("wrong shape", lambda a: {**a, "x_m": np.zeros((7, 6))}, "x_m", "shape [len(y_m), len(z_m)] = [6, 7]"),
    ("non-monotone", lambda a: {**a, "y_m": np.array([-2.0, -1.0, 0.5, 0.0, 1.0, 2.0])}, "y_m", "strictly increasing"),
    ("too large", lambda a: {"y_m": np.linspace(0, 1, 501), "z_m": np.linspace(-2, -1, 501),
                             "x_m": np.zeros((501, 501))}, "x_m", "at most 250000 nodes"),
    ("missing array", lambda a: {"y_m": a["y_m"], "z_m": a["z_m"]}, "x_m", "(missing)"),
    ("huge heights", lambda a: {**a, "x_m": np.full((6, 7), 1e300)}, "x_m", "within +-1000 m"),
    ("huge axis", lambda a: {**a, "z_m": np.linspace(-1e6, -2, 7)}, "z_m", "beyond 1000 m"),
    ("complex heights", lambda a: {**a, "x_m": np.zeros((6, 7), complex)}, "x_m", "real numbers"),
])
def test_bad_wall_files_exit_2_naming_the_field(tmp_path, case, arrays, field, words):
    path = _wall_file(tmp_path, "bad.npz", **arrays(_good_arrays()))
    toml = BASE.format(name="bad", wall=f'[scene.wall]\nkind = "heightmap"\nfile = "{path}"',
                       jump="p0_m = [0.24, 0.0, -4.0]", grid="", clearance=0.0)
    with pytest.raises(InputError) as exc:
        load_config_text(toml)
    assert exc.value.field == f"scene.wall.file: {field}" and words in str(exc.value)
    if case in ("NaN", "huge heights"):  # the CLI: exit 2, one line, no traceback
        cfg_path = tmp_path / "bad.toml"
        cfg_path.write_text(toml)
        out = subprocess.run([sys.executable, "-m", "clio_reach.cli", "solve", "--config", str(cfg_path),
                              "--target", "1", "0", "-6"], capture_output=True, text=True, cwd=ROOT)
        assert out.returncode == 2 and "scene.wall.file: x_m" in out.stderr and "Traceback" not in out.stderr
        assert len(out.stderr.strip().splitlines()) == 1


def _inflating_npz(path, n):
    """An .npz whose x_m is n x n zeros (8 n^2 bytes once loaded), written in chunks: a small file."""
    import zipfile

    header = {"descr": "<f8", "fortran_order": False, "shape": (n, n)}
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        np.save(zf.open("y_m.npy", "w"), np.linspace(0, 1, n))
        np.save(zf.open("z_m.npy", "w"), np.linspace(-2, -1, n))
        with zf.open("x_m.npy", "w", force_zip64=True) as f:
            np.lib.format.write_array_header_1_0(f, header)
            row = np.zeros(n).tobytes()
            for _ in range(n):
                f.write(row)
    return path


def test_a_small_npz_that_inflates_past_the_node_limit_is_refused_before_it_is_loaded(tmp_path):
    """5000 x 5000 heights (200 MB loaded) in a file of ~0.2 MB: refused from the arrays' .npy
    headers, in a process that never holds the array (its peak memory stays below the array)."""
    path = _inflating_npz(tmp_path / "bomb.npz", 5000)
    assert path.stat().st_size < 1_000_000
    code = ("import resource, sys\n"
            "from clio_reach.physics.heightmap import load_wall_file\n"
            "from clio_reach.errors import InputError\n"
            "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
            "try:\n    load_wall_file(sys.argv[1])\n"
            "except InputError as e:\n    print(e)\n"
            "print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) // 1024)\n")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, cwd=ROOT,
                         timeout=120)
    msg, more_mb = out.stdout.strip().splitlines()
    assert msg.startswith("scene.wall.file: x_m: got 'shape [5000, 5000] (25000000 values)'")
    assert "at most 250000 nodes" in msg
    assert int(more_mb) < 50, f"the peak memory grew by {more_mb} MB: the array was loaded"


def _write_bad(tmp_path, case):
    if case == "truncated npz":
        good = _wall_file(tmp_path, "good.npz", **_good_arrays()).read_bytes()
        (tmp_path / "bad.npz").write_bytes(good[: len(good) // 2])
        return tmp_path / "bad.npz"
    if case == "npz cut in an array":
        import zipfile

        a = _good_arrays()
        with zipfile.ZipFile(tmp_path / "bad.npz", "w") as zf:
            for k in ("y_m", "z_m"):
                np.save(zf.open(f"{k}.npy", "w"), a[k])
            with zf.open("x_m.npy", "w") as f:
                np.lib.format.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False, "shape": (6, 7)})
                f.write(np.zeros(10).tobytes())  # 10 of the 42 heights
        return tmp_path / "bad.npz"
    rows = ["z_m\\y_m,0,1,2,3", "-1,0,0,0,0", "-2,0,0,0" if case == "ragged csv" else "-2,0,abc,0,0",
            "-3,0,0,0,0", "-4,0,0,0,0"]
    (tmp_path / "bad.csv").write_text("\n".join(rows) + "\n")
    return tmp_path / "bad.csv"


@pytest.mark.parametrize("case, words", [
    ("truncated npz", "a readable .npz file (numpy.savez) (BadZipFile"),
    ("npz cut in an array", "a readable .npz file (numpy.savez)"),
    ("ragged csv", "x_m: got 'line 3: a row of 4 values'; allowed: rows of 1 + len(y_m) = 5 values"),
    ("a word in a csv", "x_m: got \"line 3: 'abc'\"; allowed: numbers [m]"),
])
def test_broken_wall_files_are_one_line_and_exit_2(tmp_path, case, words):
    path = _write_bad(tmp_path, case)
    cfg_path = tmp_path / "bad.toml"
    cfg_path.write_text(BASE.format(name="bad", wall=f'[scene.wall]\nkind = "heightmap"\nfile = "{path}"',
                                    jump="p0_m = [0.24, 0.0, -4.0]", grid="", clearance=0.0))
    out = subprocess.run([sys.executable, "-m", "clio_reach.cli", "solve", "--config", str(cfg_path),
                          "--target", "1", "0", "-6"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    (line,) = out.stderr.strip().splitlines()
    assert line.startswith("clio-reach: error: scene.wall.file") and words in line, line


# --- frames and planes ------------------------------------------------------------------------


def test_the_plane_wall_frame_is_x_y_z_and_b_completes_it():
    f = lift_off_frame(Scene(), (0.24, 0.0, -8.0))
    assert np.allclose(f.normal, [1, 0, 0]) and np.allclose(f.tangent, [0, 1, 0]) and np.allclose(f.b, [0, 0, 1])


def test_a_tilted_plane_as_a_height_map_gives_the_analytic_frame_and_friction_boundary():
    """X = a Y: the normal is (1, -a, 0)/sqrt(1 + a^2), t = (a, 1, 0)/sqrt(1 + a^2); the plans
    of the plane and of its height map agree, and their push lies on the friction boundary."""
    a = 0.3
    y, z = np.linspace(-6, 6, 25), np.linspace(-22, -2, 41)
    hm = HeightMap(y, z, a * y[:, None] + 0 * z[None, :])
    plane = Plane(normal=(1.0, -a, 0.0))
    p0 = np.array([a * 0.0 + 0.24, 0.0, -8.0])
    n_exact = np.array([1.0, -a, 0.0]) / np.hypot(1.0, a)
    t_exact = np.array([a, 1.0, 0.0]) / np.hypot(1.0, a)
    for wall in (plane, hm):
        f = lift_off_frame(Scene(wall=wall), p0)
        assert np.allclose(f.normal, n_exact, atol=1e-9) and np.allclose(f.tangent, t_exact, atol=1e-9)
        assert np.allclose(f.b, np.cross(n_exact, t_exact), atol=1e-9)
    cfg = _cfg(jump="p0_m = [0.24, 0.0, -8.0]", grid="")
    import dataclasses

    plans = []
    for wall in (plane, hm):
        c = dataclasses.replace(cfg, scene=Scene(wall=wall))
        # a lateral target 0.6 m in front of the wall (along X): the push saturates the cone
        pf = np.array([a * -1.5 + 0.6, -1.5, -14.0])
        plans.append(make_planner(c).plan(p0, pf, 0.7))
    for p in plans:
        assert p.verified, p.reason
        assert abs(p.fut_N) == pytest.approx(0.7 * p.fun_N, rel=1e-6)  # on the boundary |Fut| = mu Fun
    assert plans[0].tf_s == pytest.approx(plans[1].tf_s, rel=1e-6)
    assert plans[0].fut_N == pytest.approx(plans[1].fut_N, rel=1e-5)


def test_a_flat_height_map_gives_the_reachable_set_of_the_plane_wall():
    flat = '[scene.wall]\nkind = "heightmap"\n[scene.wall.generate]\ny_range_m = [-4.0, 4.0]\n' \
           'z_range_m = [-16.0, -4.0]\nspacing_m = 0.5\ndepth_m = 0.0\nroughness_m = 0.0\nridges = 0\nbulges = 0'
    a, b = _cfg(), _cfg(wall=flat)
    # on 8 control intervals, not the file's 12: the same comparison of two NLPs, two thirds the size
    a, b = (dataclasses.replace(c, ocp=dataclasses.replace(c.ocp, n_intervals=8)) for c in (a, b))
    assert isinstance(a.scene.wall, Wall) and np.all(b.scene.wall.x_m == 0.0)
    pa, pb = make_planner(a), make_planner(b)
    chains, _ = make_chains(b, *sweep_axes(b)[:3])  # the plane mirrors its grid, the height map does not
    pts = [p for c in chains for p in c.targets]
    assert len(pts) == 10  # sweep_axes adds the mirror image of every Y when it does not mirror
    for pf in pts:
        ra, rb = pa.plan(a.p0_m, pf, 0.7), pb.plan(b.p0_m, pf, 0.7)
        assert ra.status == rb.status, (pf, ra.reason, rb.reason)
        if ra.verified:
            assert ra.tf_s == pytest.approx(rb.tf_s, rel=1e-5)
            assert ra.replay.winch_energy_J == pytest.approx(rb.replay.winch_energy_J, rel=1e-4)


# --- targets on a surface and the sweep on a rough wall ------------------------------------------


def test_surface_targets_lie_at_the_standoff_in_front_of_the_rock():
    cfg = _cfg(wall=ROUGH)
    w = cfg.scene.wall
    xs, ys, zs, mirror = sweep_axes(cfg)
    assert not mirror and len(xs) == 1
    chains, excluded = make_chains(cfg, xs, ys, zs)
    pts = np.array([p for c in chains for p in c.targets])
    assert len(pts) == 10 and not excluded
    assert np.allclose(pts[:, 0] - w.height(pts[:, 1], pts[:, 2]), 0.24, atol=1e-12)
    assert cfg.p0_m[0] == pytest.approx(float(w.height(0.0, -8.0)) + 0.24)
    # spines along Z through p0's Y, branches along Y
    assert np.allclose(chains[0].targets[:, 1], 0.0) and chains[0].targets[0, 2] == -10.0


def _replay_row(r, cfg):
    """(plan dict, replay, densified path [m]) of a stored row, replayed from what the row holds."""
    plan = {"p0_m": list(r.p0_m), "target_m": [r.x_m, r.y_m, r.z_m], "normal": list(r.normal),
            "tangent": list(r.tangent), "fun_N": r.fun_N, "fut_N": r.fut_N, "fr_N": list(r.fr_N),
            "tf_s": r.tf_s, "impulse_model": r.impulse_model}
    rep = replay_plan(plan, cfg.scene, cfg.robot)
    return plan, rep, _dense_positions(rep.t_s, rep.x)


@pytest.fixture(scope="module")
def rough_sweep(tmp_path_factory):
    d = tmp_path_factory.mktemp("rough")
    text = BASE.format(name="rough", wall=ROUGH, jump="p0_on_wall = { y_m = 0.0, z_m = -8.0, standoff_m = 0.24 }",
                       grid=SURFACE_GRID, clearance=0.05)
    cfg = load_config_text(text)
    run_sweep(cfg, d / "out", jobs=1, progress=False)
    return cfg, load_results(d / "out")


def test_on_a_rough_wall_every_reachable_replay_stays_out_of_the_rock_except_near_the_target(rough_sweep):
    cfg, df = rough_sweep
    reach = df[df["status"] == "reachable"]
    assert len(reach) >= 3, df[["y_m", "z_m", "status", "reason"]]
    for r in reach.itertuples():
        plan, rep, dense = _replay_row(r, cfg)
        d = cfg.scene.wall.signed_distance(dense.T)
        far = np.linalg.norm(dense - np.array(plan["target_m"]), axis=1) > cfg.checks.landing_radius_m
        assert d[1:][far[1:]].min() >= cfg.checks.wall_clearance_m - 1e-3
        assert rep.final_error_m <= cfg.checks.verify_tol_m


def test_the_wall_map_draws_targets_anchor_p0_outline_and_relief(rough_sweep, tmp_path):
    from clio_reach.report.wall_maps import plot_wall

    cfg, df = rough_sweep
    fig = plot_wall(df, cfg.scene, p0=np.asarray(cfg.p0_m), misses=True)
    gids = [a.get_gid() for ax in fig.axes for a in ax.get_children() if a.get_gid()]
    assert "wall:hillshade" in gids and "reachable" in gids and "p0" in gids and "anchor" in gids
    assert "outline" in gids
    ax = next(a for a in fig.axes if a.get_gid() == "wall_front")
    reach = next(c for c in ax.collections if c.get_gid() == "reachable")
    assert np.allclose(np.sort(reach.get_offsets()[:, 0]),
                       np.sort(df[df["status"] == "reachable"]["y_m"]))  # Y horizontal


# --- the landing rule on the pillar -----------------------------------------------------------


PILLAR_CFG = """
name = "pillar-landing"
[ocp]
n_intervals = 30
transcription = "shooting"
[checks]
obstacle_clearance_m = 0.0
landing_radius_m = 0.3
[[scene.obstacles]]
kind = "half_cone"
name = "pillar"
apex_m = [0.0, 1.5, 0.0]
radius_per_depth = 0.1411
[jump]
p0_m = [0.24, 0.0, -8.0]
"""


@pytest.mark.parametrize("target", [
    (0.55, -0.8, -17.76),    # Exp. 3 of Table III: 0.14 m inside the pillar
    (1.2, -0.6, -16.0),      # a small sweep around the pillar's -Y flank: on, just in front, inside
    (0.9, -0.4, -15.0),
    (1.6, -0.5, -18.0),
])
def test_landing_on_the_pillar_enters_it_only_within_the_landing_radius(target):
    cfg = load_config_text(PILLAR_CFG)
    plan = make_planner(cfg).plan(cfg.p0_m, target, 0.7)
    assert plan.verified, plan.reason
    rep = plan.replay
    dense = _dense_positions(rep.t_s, rep.x)
    d = cfg.scene.distances(dense)[1]
    far = np.linalg.norm(dense - np.asarray(target), axis=1) > 0.3
    assert d[1:][far[1:]].min() >= -1e-3


@pytest.mark.parametrize("wall, jump, field", [
    ('[scene.wall]\nkind = "mesh"', "p0_m = [0.24, 0.0, -8.0]", "scene.wall.kind"),
    ('[scene.wall]\nkind = "heightmap"', "p0_m = [0.24, 0.0, -8.0]", "scene.wall.file"),
    ('[scene.wall]\nkind = "plane"\nfile = "w.npz"', "p0_m = [0.24, 0.0, -8.0]", "scene.wall.file"),
    (ROUGH.replace("spacing_m = 0.25", "spacing_m = 0.01"), "p0_m = [0.24, 0.0, -8.0]", "scene.wall.generate.spacing_m"),
    (ROUGH.replace("seed = 12", "seed = -1"), "p0_m = [0.24, 0.0, -8.0]", "scene.wall.generate.seed"),
    # upper bounds: an infinite range, or feature counts that would generate for hours
    (ROUGH.replace("y_range_m = [-6.0, 6.0]", "y_range_m = [-1e308, 1e308]"), "p0_m = [0.24, 0.0, -8.0]",
     "scene.wall.generate.y_range_m"),
    (ROUGH.replace("ridges = 2", "ridges = 100000000"), "p0_m = [0.24, 0.0, -8.0]", "scene.wall.generate.ridges"),
    (ROUGH.replace("bulges = 6", "bulges = 10000000"), "p0_m = [0.24, 0.0, -8.0]", "scene.wall.generate.bulges"),
    (ROUGH.replace("roughness_m = 0.05", "roughness_m = 1e300"), "p0_m = [0.24, 0.0, -8.0]",
     "scene.wall.generate.roughness_m"),
    (ROUGH.replace("depth_m = 0.6", "depth_m = 1e6"), "p0_m = [0.24, 0.0, -8.0]", "scene.wall.generate.depth_m"),
    (ROUGH, "p0_on_wall = { y_m = 0.0, standoff_m = 0.24 }", "jump.p0_on_wall.z_m"),
    (ROUGH, "p0_m = [0.24, 0.0, -8.0]", "jump.p0_m"),  # 1.1 m in front of this rock: beyond the leg's reach
])
def test_bad_wall_settings_name_the_field(wall, jump, field):
    with pytest.raises(InputError) as exc:
        _cfg(wall=wall, jump=jump, grid="")
    assert exc.value.field == field


def test_the_shipped_rock_wall_config_loads_its_fixed_wall():
    from clio_reach.config import load_config

    cfg = load_config(ROOT / "configs" / "rock-wall.toml")
    assert cfg.scene.wall.kind == "heightmap" and cfg.scene.wall.checksum() == "a88fc1c9fc14efd9"
    assert len(cfg.sweep.grid) == 17 * 17 and cfg.sweep.grid.standoff_m == 0.24


def test_a_sweep_around_the_pillar_enters_it_only_within_the_landing_radius(tmp_path):
    """Issue 10.3 on a sweep: every reachable row, replayed from what the store holds, stays out
    of the pillar (and the wall) except within the landing radius of its own target; some of them
    land on the pillar's flank."""
    text = PILLAR_CFG + """
[sweep]
mu = [0.7]
[sweep.grid]
x_m = [0.754, 1.508]
y_m = [-1.0, -0.5, 0.0]
z_m = [-16.0, -13.0]
"""
    cfg = load_config_text(text)
    run_sweep(cfg, tmp_path / "out", jobs=1, progress=False)
    df = load_results(tmp_path / "out")
    reach = df[df["status"] == "reachable"]
    assert len(reach) >= 4, df[["x_m", "y_m", "z_m", "status", "reason"]]
    pillar_d = cfg.scene.distances(reach[["x_m", "y_m", "z_m"]].to_numpy(float))[1]
    assert (np.abs(pillar_d) <= cfg.checks.landing_tol_m).any(), "no target of the sweep lands on the pillar"
    for r in reach.itertuples():
        plan, rep, dense = _replay_row(r, cfg)
        far = np.linalg.norm(dense - np.array(plan["target_m"]), axis=1) > cfg.checks.landing_radius_m
        d = cfg.scene.distances(dense)
        assert d[1][1:][far[1:]].min() >= -1e-3, (plan["target_m"], d[1][far].min())
        assert d[0][1:].min() >= cfg.checks.wall_clearance_m - 1e-3
        assert rep.final_error_m <= cfg.checks.verify_tol_m


MID_CFG = """
name = "mid-clearance"
[ocp]
n_intervals = 30
transcription = "shooting"
{line}
[jump]
p0_m = [0.24, 0.0, -8.0]
"""


def test_the_optional_mid_jump_clearance_keeps_the_path_off_the_wall_at_half_time():
    """Issue 12: ``ocp.mid_jump_clearance_m`` (the authors' 1 m at mid-flight), off by default
    (and then not part of the result hash); on, the plan keeps it at t = tf/2 on its replay, and a
    plan without it fails the check."""
    from clio_reach.jump.simulate import verify

    off = load_config_text(MID_CFG.format(line=""))
    assert off.ocp.mid_jump_clearance_m == 0.0
    assert load_config_text(MID_CFG.format(line="mid_jump_clearance_m = 0.0")).result_hash() == off.result_hash()
    target = (1.5, 1.0, -14.0)
    free = make_planner(off).plan(off.p0_m, target, 0.7)
    assert free.verified and free.replay.mid_wall_distance_m < 0.98  # measured 0.915 m
    ok, why = verify(free.replay, off.checks.verify_tol_m, off.checks.violation_tol_m, 1.0)
    assert not ok and "mid-flight" in why
    on = load_config_text(MID_CFG.format(line="mid_jump_clearance_m = 1.0"))
    assert on.result_hash() != off.result_hash()
    kept = make_planner(on).plan(on.p0_m, target, 0.7)
    assert kept.verified, kept.reason
    assert kept.replay.mid_wall_distance_m >= 1.0 - on.checks.violation_tol_m
    assert kept.tf_s > free.tf_s  # the detour costs time


def test_the_jump_figure_draws_the_rock_and_not_the_plane_x_0():
    """plot jump on a height map draws the relief X = h(Y, Z) where the path runs, so a path
    that keeps off the rock is not drawn passing through a flat wall."""
    from clio_reach.report.plot_jump import wall_surface_mesh

    y = np.linspace(-3.0, 3.0, 7)
    z = np.linspace(-14.0, -6.0, 9)
    x = 0.4 * np.sin(y)[:, None] + 0.1 * z[None, :]          # a tilted, rippled rock [m]
    rock = HeightMap(y_m=tuple(y), z_m=tuple(z), x_m=tuple(map(tuple, x)))
    lo, hi = np.array([-2.0, -2.0, -12.0]), np.array([2.0, 2.0, -7.0])
    xx, yy, zz, label = wall_surface_mesh(rock, lo, hi)
    assert label == "rock wall (height map)" and xx.shape == (40, 40)
    np.testing.assert_allclose(xx, rock.height(yy, zz))
    assert xx.min() < -1.0 and np.ptp(xx) > 0.5            # not the plane X = 0
    xx, _, _, label = wall_surface_mesh(Wall(), lo, hi)
    assert label == "wall (X = 0)" and not xx.any()
    tilted = Plane(point_m=(0.5, 0.0, 0.0), normal=(1.0, 0.0, 1.0))
    xx, yy, zz, _ = wall_surface_mesh(tilted, lo, hi)
    np.testing.assert_allclose(tilted.signed_distance((xx, yy, zz)), 0.0, atol=1e-12)


def test_targets_on_a_rough_wall_have_no_x_faces():
    """On a height map a surface grid's X follows the rock: its extreme X values are not grid
    faces (the warning once named 'X = 0.157 m'); its Y and Z edges still are."""
    import pandas as pd

    from clio_reach.sweeps.grid_edges import touched_faces

    ys, zs = np.meshgrid([-1.0, 0.0, 1.0], [-12.0, -10.0, -8.0])
    ys, zs = ys.ravel(), zs.ravel()
    df = pd.DataFrame({"mu": 0.7, "x_m": 0.24 + 0.1 * np.sin(3 * ys + zs), "y_m": ys, "z_m": zs,
                       "status": "reachable"})
    names = {f.name for f in touched_faces(df)[0.7]}
    assert names == {"y_min", "y_max", "z_min", "z_max"}
    box = pd.concat([df.assign(x_m=0.5), df.assign(x_m=1.0)])   # a box grid keeps its X faces
    assert {"x_min", "x_max"} <= {f.name for f in touched_faces(box)[0.7]}


# --- a box grid of one X line is a wall grid --------------------------------------------------


def test_the_summary_of_a_one_x_box_grid_reports_its_wall_cells_and_area():
    """A box grid at X = 0.24 m (configs/two-ropes.toml's): the reachable (Y, Z) cells and their
    wall area (it reported one "cell" per Y and a null area), no volume (a plane has none)."""
    import pandas as pd

    from clio_reach.sweeps.summary import summarise

    ys, zs = [-2.0, 0.0, 2.0], [-12.0, -7.0, -2.0]
    reach = {(0.0, -12.0), (0.0, -7.0), (2.0, -7.0), (2.0, -2.0)}
    rows = pd.DataFrame([{"mu": 0.8, "x_m": 0.24, "y_m": y, "z_m": z,
                          "status": "reachable" if (y, z) in reach else "unreachable"} for y in ys for z in zs])
    s = summarise(rows).iloc[0]
    assert s.reachable_cells == 4
    assert s.reachable_area_m2 == pytest.approx(4 * 2.0 * 5.0)
    assert np.isnan(s.reachable_volume_m3)
    # several X lines: the projection over Z, as before
    box = pd.concat([rows, rows.assign(x_m=0.74)], ignore_index=True)
    s = summarise(box).iloc[0]
    assert s.reachable_cells == 2 * 2 and s.reachable_area_m2 == pytest.approx(4 * 0.5 * 2.0)


TWO_ROPES_WALL = """
[sweep.grid]              # two targets at Y = -2 (reachable at Z = -7, not at -2), two at Y = 2
x_m = [0.24]
y_m = [2.0]
z_m = [-7.0, -2.0]
"""


def test_refine_bisects_the_y_and_z_edges_of_a_one_x_box_grid(tmp_path):
    """configs/two-ropes.toml's robot on a 2 x 2 box grid at X = 0.24 m (N = 15, so that tf may
    go down to 0.75 s): `sweep --refine 1` bisects the Z edge (-2, -7) - (-2, -2) and the Y edge
    (-2, -2) - (2, -2) -- it bisected none along Z, mapping the grid from above -- at X = 0.24 m,
    and the summary's wall area is the refined one."""
    import re

    from clio_reach.sweeps.frontier import map_grid, refined_area, split_refined
    from clio_reach.sweeps.summary import summarise

    text = (ROOT / "configs" / "two-ropes.toml").read_text()
    text = text[:text.index("[sweep.grid]")] + TWO_ROPES_WALL + text[text.index("[[experiments]]"):]
    text = re.sub(r"n_intervals = 30", "n_intervals = 15", text).replace("tf_min_s = 1.5", "tf_min_s = 0.75")
    cfg = tmp_path / "two.toml"
    cfg.write_text(text)
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "clio_reach.cli", "sweep", "--config", str(cfg), "--out", str(out),
                        "--jobs", "2", "--no-progress", "--refine", "1"], capture_output=True, text=True, cwd=ROOT,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    rows = load_results(out)
    grid, refined = split_refined(rows)
    st = {(r.y_m, r.z_m): r.status for r in grid.itertuples()}
    assert st[(-2.0, -7.0)] == "reachable" and st[(-2.0, -2.0)] == "unreachable"
    assert st[(2.0, -2.0)] == "reachable"
    assert (refined["x_m"] == 0.24).all()
    got = set(zip(refined["y_m"], refined["z_m"]))
    assert got == {(-2.0, -4.5), (0.0, -2.0)}, got
    s = summarise(rows).iloc[0]
    assert s.refined == 2 and s.reachable_cells == 3
    assert s.reachable_area_m2 == pytest.approx(refined_area(map_grid(grid, surface=True), refined))
