"""A rock wall from your own height-map file: write the file, point a config at it, map it.

    python examples/rock_wall_from_file.py [OUT]   # OUT/rock_wall_from_file/{my-wall.npz,results}

A height map is X = h(Y, Z) [m] on a regular (Y, Z) grid (docs/models.md, "Height maps"). The
.npz file holds three arrays in metres: ``y_m`` (ny,), ``z_m`` (nz,) and ``x_m`` (ny, nz), with
``x_m[i, j]`` the rock's X at (y_m[i], z_m[j]); a .csv file works too (docs/models.md). Here the
wall is a smooth bulge 0.3 m high on a plane, and the paper's robot maps 8 targets on it.
"""

import numpy as np

import clio_reach
from _common import out_dir

out = out_dir("rock_wall_from_file")

# 1. the height map: Y = -4 ... 4 m and Z = -16 ... -4 m every 0.25 m, a bulge centred at (1, -10) m
y = np.arange(-4.0, 4.0 + 1e-9, 0.25)
z = np.arange(-16.0, -4.0 + 1e-9, 0.25)
Y, Z = np.meshgrid(y, z, indexing="ij")
x = 0.3 * np.exp(-((Y - 1.0) ** 2 + (Z + 10.0) ** 2) / (2 * 1.5**2))
wall_file = out / "my-wall.npz"
np.savez(wall_file, y_m=y, z_m=z, x_m=x)

# 2. a config on it: the paper's robot, lift-off 0.24 m off the rock at (Y, Z) = (0, -8) m, the
#    targets on the rock (0.24 m off it along X) on a coarse grid; the file's path as given here
#    is read relative to the working directory
(out / "rock.toml").write_text(f"""
name = "my-rock-wall"
[ocp]
n_intervals = 30
transcription = "shooting"
[scene.wall]
kind = "heightmap"
file = "{wall_file.resolve()}"
[jump]
p0_on_wall = {{ y_m = 0.0, z_m = -8.0, standoff_m = 0.24 }}
[sweep]
mu = [0.7]
mirror = "no"
[sweep.surface_grid]
y_m = [1.0, 2.5]
z_m = [-12.0, -10.0]
standoff_m = 0.24
""")
cfg = clio_reach.load_config(out / "rock.toml")
print(f"wall: {type(cfg.scene.wall).__name__} from {wall_file.name}, lift-off p0 = "
      f"({cfg.p0_m[0]:.3f}, {cfg.p0_m[1]:g}, {cfg.p0_m[2]:g}) m")

# 3. the sweep and its rows
clio_reach.sweep(cfg, out / "results", jobs=1)
df = clio_reach.load_results(out / "results", columns=["status", "winch_energy_J", "miss_distance_m"])
print(df[["x_m", "y_m", "z_m", "status", "winch_energy_J", "miss_distance_m"]].round(3).to_string(index=False))
