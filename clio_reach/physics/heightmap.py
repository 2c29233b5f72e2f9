"""A rough rock wall given as a height map X = h(Y, Z) on a regular (Y, Z) grid.

Notation (world frame of :mod:`clio_reach`, lengths in m):

    y_m (ny,), z_m (nz,)   the grid axes, strictly increasing
    x_m (ny, nz)           h at the grid nodes: the rock's X at (y_m[i], z_m[j]); X > h is free space
    s(Y, Z)                the cubic B-spline interpolant of x_m (CasADi ``interpolant``, "bspline"):
                           twice continuously differentiable, as IPOPT needs
    d(p) = X - s(Y', Z')   the signed distance this surface constrains [m], with (Y', Z') = (Y, Z)
                           clamped to the grid (beyond its edge the wall continues as its edge)
    n(p)                   (1, -ds/dY, -ds/dZ) / |...|, the unit normal into free space

``d`` is the distance *along X*, not along the normal.  The distance along the normal is
``d cos(theta)`` to first order, with theta the slope of the relief against the plane X = 0
(cos(theta) = 1 / sqrt(1 + |grad s|^2)): a clearance c [m] along X is a clearance of about
c cos(theta) from the rock, so on a 60 deg flank a 0.1 m clearance keeps 5 cm off the rock.  A
clearance of 0 (the default ``checks.wall_clearance_m``) means the same for both: the path does
not enter the rock.

Accuracy of the interpolant: it passes through every node value (to 1e-9 m, tested), and between
the nodes it departs from the bilinear interpolation of the four nodes around by at most
``spline_bound_m()`` = max over the grid of |second difference| / 2 along Y plus the same along Z
(the interpolation error bound of a cubic spline, with the grid's own curvature; tested on 4000
points of the generated wall).  The replay evaluates the same spline, at every RK45 output sample
(:mod:`clio_reach.jump.simulate`), so the OCP and the check judge the same rock.

Files (``[scene.wall] file = ...``): an ``.npz`` with the arrays ``y_m`` (ny,), ``z_m`` (nz,) and
``x_m`` (ny, nz); or a ``.csv`` grid as seen facing the wall: the header row is a label followed by
the Y values, each further row a Z value followed by h at every Y (so rows are Z, columns Y).  Both
in metres, both checked (:func:`load_wall_file`): at most ``MAX_FILE_BYTES`` and ``MAX_NODES``
(an .npz's shapes are read from its arrays' headers before any array is loaded), at least 4
values per axis, strictly increasing axes, finite values of at most ``MAX_EXTENT_M`` in
magnitude, matching shapes.

The generator (:func:`generate_relief`) makes a realistic relief from a seed: multi-scale
Gaussian-smoothed noise (correlation lengths 2, 1 and 0.5 m, weights 0.5, 0.3, 0.2) scaled to an
RMS roughness, plus vertical ridges and rounded bulges (Gaussian profiles) up to the given depth,
shifted so that the most protruding point lies on X = 0 (so h <= 0: the anchor's plane X = 0 is
the rock's outer envelope).  The idea follows the CLIO authors' ``generateRockWallMap.m`` (smoothed
multi-scale noise, a vertical ridge, Gaussian bumps); this code is written anew and, unlike theirs,
sums the octaves and keeps the ridge smooth.  It draws from numpy's ``Generator(PCG64(seed))``,
whose stream is the same on every machine; the wall's checksum is tested.
"""

from __future__ import annotations

import hashlib
import math
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

MAX_FILE_BYTES = 20_000_000   # largest wall file read [bytes]
MAX_NODES = 250_000           # largest grid (ny * nz) accepted
MIN_AXIS = 4                  # a cubic B-spline needs at least 4 values per axis
MAX_EXTENT_M = 1000.0         # largest |Y|, |Z| or height |X| of a grid node [m] (a 1 km cliff)
NPZ_ARRAYS = ("y_m", "z_m", "x_m")


class HeightMap:
    """The surface X = h(Y, Z) (see the module docstring); ``source`` describes where it came from."""

    kind = "heightmap"
    linear = False
    between_nodes = True  # rough relief: without the RK4 middles, plans cut through bulges between nodes

    def __init__(self, y_m, z_m, x_m, name: str = "wall", source: dict | None = None):
        self.y_m = np.asarray(y_m, float)
        self.z_m = np.asarray(z_m, float)
        self.x_m = np.asarray(x_m, float)
        self.name = name
        self.source = dict(source or {})
        self._fn = None
        self._maps = {}

    # pickles carry the data, not the CasADi functions (rebuilt on first use)
    def __getstate__(self):
        d = dict(self.__dict__)
        d["_fn"], d["_maps"] = None, {}
        return d

    @property
    def spline(self):
        """The CasADi B-spline s: (Y, Z) -> X [m]."""
        if self._fn is None:
            import casadi as ca

            self._fn = ca.interpolant(f"{self.name}_h", "bspline", [self.y_m, self.z_m],
                                      self.x_m.ravel(order="F"))
        return self._fn

    def _clamp(self, y, z, fmin, fmax):
        return (fmin(fmax(y, self.y_m[0]), self.y_m[-1]), fmin(fmax(z, self.z_m[0]), self.z_m[-1]))

    def height(self, y, z) -> np.ndarray:
        """s(Y, Z) [m] at arrays of points (numpy, clamped to the grid)."""
        y, z = np.broadcast_arrays(np.asarray(y, float), np.asarray(z, float))
        shape = y.shape
        yc, zc = self._clamp(y.ravel(), z.ravel(), np.minimum, np.maximum)
        n = yc.size
        if n == 0:
            return np.zeros(shape)
        if n not in self._maps:
            if len(self._maps) > 16:
                self._maps.clear()
            self._maps[n] = self.spline.map(n)
        return np.asarray(self._maps[n](np.vstack([yc, zc]))).reshape(shape)

    def signed_distance(self, p, sqrt=np.sqrt):
        """X - s(Y, Z) [m] (negative inside the rock), numpy (p of shape (3,) or (3, n)) or CasADi."""
        if sqrt is np.sqrt and not _is_casadi(p):
            p = np.asarray(p, float)
            return p[0] - self.height(p[1], p[2])
        import casadi as ca

        y, z = self._clamp(p[1], p[2], ca.fmin, ca.fmax)
        return p[0] - self.spline(ca.vertcat(y, z))

    def slope(self, y, z) -> np.ndarray:
        """(ds/dY, ds/dZ) [-] at one point (clamped to the grid)."""
        import casadi as ca

        if "grad" not in self._maps:
            yz = ca.MX.sym("yz", 2)
            self._maps["grad"] = ca.Function("grad", [yz], [ca.jacobian(self.spline(yz), yz)])
        yc, zc = self._clamp(float(y), float(z), min, max)
        return np.asarray(self._maps["grad"]([yc, zc])).ravel()

    def gradient(self, p):
        """Unit normal [-] into free space at (Y, Z) of p: (1, -s_Y, -s_Z) normalised."""
        sy, sz = self.slope(p[1], p[2])
        g = np.array([1.0, -sy, -sz])
        return g / np.linalg.norm(g)

    def symmetric_about_y0(self) -> bool:
        return False

    def checksum(self) -> str:
        """sha256 (16 hex digits) of the axes and heights rounded to 1 nm."""
        h = hashlib.sha256()
        for a in (self.y_m, self.z_m, self.x_m):
            h.update(np.ascontiguousarray(np.round(a, 9)).tobytes())
        return h.hexdigest()[:16]

    def spline_bound_m(self) -> float:
        """Bound [m] on |s - bilinear interpolation of the nodes| between the nodes."""
        dyy = np.abs(np.diff(self.x_m, 2, axis=0)).max(initial=0.0)
        dzz = np.abs(np.diff(self.x_m, 2, axis=1)).max(initial=0.0)
        return 0.5 * (dyy + dzz)

    def describe(self) -> dict:
        return {"kind": self.kind, "name": self.name, "shape": list(self.x_m.shape),
                "y_range_m": [float(self.y_m[0]), float(self.y_m[-1])],
                "z_range_m": [float(self.z_m[0]), float(self.z_m[-1])],
                "checksum": self.checksum(), **self.source}


def _is_casadi(p) -> bool:
    mod = type(p).__module__
    return mod.startswith("casadi")


# --- the generator ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ReliefSpec:
    """A generated wall: grid ranges [m] and spacing [m], ``depth_m`` the height of ridges and
    bulges [m], ``roughness_m`` the RMS of the small-scale noise [m], ``ridges`` and ``bulges``
    how many of each, ``seed`` the random seed."""

    y_range_m: tuple = (-6.0, 6.0)
    z_range_m: tuple = (-24.0, -2.0)
    spacing_m: float = 0.25
    depth_m: float = 1.0
    roughness_m: float = 0.1
    ridges: int = 2
    bulges: int = 6
    seed: int = 1


def generate_relief(spec: ReliefSpec, rounded: bool = True):
    """(y_m, z_m, x_m) of a generated wall (see the module docstring); ``rounded=False``: the
    heights as clio-reach generated them before they were rounded to 1 nm (the walls of datasets
    stored then, on the machine that stored them)."""
    from scipy.ndimage import gaussian_filter

    rng = np.random.Generator(np.random.PCG64(spec.seed))
    ny = int(round((spec.y_range_m[1] - spec.y_range_m[0]) / spec.spacing_m)) + 1
    nz = int(round((spec.z_range_m[1] - spec.z_range_m[0]) / spec.spacing_m)) + 1
    y = np.linspace(spec.y_range_m[0], spec.y_range_m[1], ny)
    z = np.linspace(spec.z_range_m[0], spec.z_range_m[1], nz)
    Y, Z = np.meshgrid(y, z, indexing="ij")
    noise = np.zeros((ny, nz))
    for corr_m, weight in ((2.0, 0.5), (1.0, 0.3), (0.5, 0.2)):
        layer = gaussian_filter(rng.standard_normal((ny, nz)), sigma=corr_m / spec.spacing_m, mode="reflect")
        noise += weight * layer / max(float(layer.std()), 1e-12)
    noise *= spec.roughness_m / max(float(noise.std()), 1e-12)
    forms = np.zeros((ny, nz))
    for _ in range(spec.ridges):  # a ridge along Z, slightly slanted, Gaussian cross-section
        yc = rng.uniform(y[0], y[-1])
        slant = rng.uniform(-0.1, 0.1)
        width = rng.uniform(0.4, 1.0)
        height = rng.uniform(0.5, 1.0) * spec.depth_m
        forms += height * np.exp(-0.5 * ((Y - yc - slant * (Z - z.mean())) / width) ** 2)
    for _ in range(spec.bulges):  # rounded bulges
        yc, zc = rng.uniform(y[0], y[-1]), rng.uniform(z[0], z[-1])
        radius = rng.uniform(0.6, 1.5)
        height = rng.uniform(0.3, 1.0) * spec.depth_m
        forms += height * np.exp(-0.5 * ((Y - yc) ** 2 + (Z - zc) ** 2) / radius**2)
    x = noise + forms
    # rounded to 1 nm: numpy's exp and sums take other code paths on other CPUs (AVX-512 or
    # not) and differ in the last bits; rounded, the wall -- its spline, the lift-off point on
    # it, the NLP and the result hash -- is the same to the bit on every machine
    return y, z, (np.round(x - x.max(), 9) if rounded else x - x.max())


# --- files ----------------------------------------------------------------------------------


def check_grid(field: str, y, z, x):
    """Raise InputError (naming ``field`` and the array) unless the grid is usable."""
    y, z, x = (np.asarray(a) for a in (y, z, x))
    for name, a in (("y_m", y), ("z_m", z)):
        if a.ndim != 1 or a.size < MIN_AXIS:
            raise InputError(f"{field}: {name}", f"shape {list(a.shape)}",
                             f"a 1-D array of at least {MIN_AXIS} values [m]")
        _check_values(field, name, a, "values")
        if np.any(np.diff(a.astype(float)) <= 0):
            i = int(np.argmax(np.diff(a.astype(float)) <= 0))
            raise InputError(f"{field}: {name}", f"{float(a[i]):g} then {float(a[i + 1]):g} at index {i}",
                             "strictly increasing values [m]")
    if x.shape != (y.size, z.size):
        raise InputError(f"{field}: x_m", f"shape {list(x.shape)}",
                         f"shape [len(y_m), len(z_m)] = [{y.size}, {z.size}]")
    if x.size > MAX_NODES:
        raise InputError(f"{field}: x_m", f"{x.size} nodes", f"at most {MAX_NODES} nodes")
    _check_values(field, "x_m", x, "heights")
    return y.astype(float), z.astype(float), x.astype(float)


def _check_values(field: str, name: str, a: np.ndarray, what: str) -> None:
    """InputError unless ``a`` holds finite numbers of at most MAX_EXTENT_M in magnitude."""
    if not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.complexfloating):
        raise InputError(f"{field}: {name}", f"values of type {a.dtype}", f"finite {what} [m]")
    with np.errstate(over="ignore", invalid="ignore"):
        v = a.astype(float)
    bad = ~np.isfinite(v)
    if bad.any():
        raise InputError(f"{field}: {name}", f"{int(bad.sum())} non-finite values", f"finite {what} [m]")
    big = np.abs(v) > MAX_EXTENT_M
    if big.any():
        worst = float(v.ravel()[np.argmax(np.abs(v).ravel())])
        raise InputError(f"{field}: {name}", f"{int(big.sum())} values beyond {MAX_EXTENT_M:g} m "
                         f"in magnitude (up to {worst:g})", f"finite {what} within +-{MAX_EXTENT_M:g} m")


def load_wall_file(path, field: str = "scene.wall.file"):
    """(y_m, z_m, x_m) from an .npz or .csv wall file (format: module docstring), checked."""
    p = Path(path)
    if not p.is_file():
        raise InputError(field, str(path), "an existing .npz or .csv file")
    size = p.stat().st_size
    if size > MAX_FILE_BYTES:
        raise InputError(field, f"{path} ({size} bytes)", f"a file of at most {MAX_FILE_BYTES} bytes")
    suffix = p.suffix.lower()
    if suffix == ".npz":
        y, z, x = _read_npz(p, field)
    elif suffix == ".csv":
        y, z, x = _read_csv(p, field)
    else:
        raise InputError(field, str(path), "a .npz or .csv file")
    return check_grid(field, y, z, x)


def _read_npz(p: Path, field: str):
    """(y_m, z_m, x_m) of an .npz (``numpy.savez``), each array's shape and type checked from its
    .npy header before the array is read, so that a small file that would inflate to gigabytes
    is refused first."""
    try:
        with zipfile.ZipFile(p) as zf:
            members = {n.removesuffix(".npy"): n for n in zf.namelist()}
            missing = [k for k in NPZ_ARRAYS if k not in members]
            if missing:
                raise InputError(f"{field}: {missing[0]}", "(missing)",
                                 "arrays y_m (ny,), z_m (nz,) and x_m (ny, nz) [m]")
            for k in NPZ_ARRAYS:
                with zf.open(members[k]) as f:
                    _check_npy_header(field, k, f)
            arrays = []
            for k in NPZ_ARRAYS:
                with zf.open(members[k]) as f:
                    arrays.append(np.lib.format.read_array(f, allow_pickle=False))
    except InputError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise InputError(field, str(p), "a readable .npz file (numpy.savez)",
                         f"{type(exc).__name__}: {_one_line(exc)}"[:120]) from None
    return tuple(arrays)


def _check_npy_header(field: str, name: str, f) -> None:
    """InputError unless the .npy stream ``f`` holds at most MAX_NODES real numbers."""
    version = np.lib.format.read_magic(f)
    if version == (1, 0):
        shape, _, dtype = np.lib.format.read_array_header_1_0(f)
    elif version == (2, 0):
        shape, _, dtype = np.lib.format.read_array_header_2_0(f)
    else:
        raise ValueError(f"{name}: .npy format version {version[0]}.{version[1]}")
    nodes = math.prod(shape)
    if nodes > MAX_NODES:
        raise InputError(f"{field}: {name}", f"shape {list(shape)} ({nodes} values)",
                         f"at most {MAX_NODES} nodes")
    if dtype.kind not in "iuf":
        raise InputError(f"{field}: {name}", f"values of type {dtype}", "real numbers [m]")


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _read_csv(p: Path, field: str):
    """(y_m, z_m, x_m) of a .csv grid (rows Z, columns Y; module docstring)."""
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(field, str(p), "a readable UTF-8 CSV file", type(exc).__name__) from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 2:
        raise InputError(field, str(p), "a header row (label, Y values) and rows (Z, heights)")
    head = [c.strip() for c in lines[0][1].split(",")]
    try:
        y = np.array([float(c) for c in head[1:]])
    except ValueError:
        raise InputError(f"{field}: y_m", head[1:6], "numbers [m] in the header after its label") from None
    rows = []
    for number, line in lines[1:]:
        cells = line.split(",")
        if len(cells) != y.size + 1:
            raise InputError(f"{field}: x_m", f"line {number}: a row of {len(cells)} values",
                             f"rows of 1 + len(y_m) = {y.size + 1} values (Z, then h at every Y)")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            bad = next(c for c in cells if not _is_float(c))
            raise InputError(f"{field}: x_m", f"line {number}: {bad.strip()[:20]!r}", "numbers [m]") from None
    rows = np.array(rows, float)
    z, x = rows[:, 0], rows[:, 1:].T
    order = np.argsort(z) if np.all(np.isfinite(z)) and np.all(np.diff(z) < 0) else slice(None)
    return y, z[order], x[:, order]   # rows may run top to bottom, as the wall is seen


def _is_float(c: str) -> bool:
    try:
        float(c)
    except ValueError:
        return False
    return True
