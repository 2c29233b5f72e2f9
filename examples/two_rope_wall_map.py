"""A two-rope robot's map of a wall: which targets on the wall it reaches in one jump.

    python examples/two_rope_wall_map.py [OUT]   # OUT/two_rope_wall_map/{results,wall-map.png}

The authors' two-rope robot (configs/two-ropes.toml: anchors at Y = 0 and 5 m, a 3-D push)
lifts off at (0.24, 2.5, -6) m; the targets lie 0.24 m off the plane wall on a coarse (Y, Z)
grid (12 targets, about 8 s of CPU). configs/one-vs-two-ropes.toml maps the full window.
"""

import clio_reach
from clio_reach.report.wall_maps import plot_wall
from _common import ROOT, out_dir

out = out_dir("two_rope_wall_map")
text = (ROOT / "configs" / "two-ropes.toml").read_text()
# the config's box grid replaced by targets on the wall: Y = +-1, +-3 m (the sweep is not mirrored:
# it takes the Y values and their negatives), Z = -8, -6, -4 m
text = text.split("[sweep.grid]")[0].split("[[experiments]]")[0] + """
[sweep.surface_grid]
y_m = [1.0, 3.0]
z_m = { start = -8.0, stop = -4.0, step = 2.0 }
standoff_m = 0.24
"""
cfg_path = out / "two-ropes-small.toml"
cfg_path.write_text(text)
cfg = clio_reach.load_config(cfg_path)

clio_reach.sweep(cfg, out / "results", jobs=1)             # resumed when run again
df = clio_reach.load_results(out / "results")
print(df.groupby("status").size().to_string())
reach = df[df.status == "reachable"]
print(f"{len(reach)} of {len(df)} wall targets reachable at mu = {cfg.sweep.mu[0]:g}, "
      f"median winch energy {reach.winch_energy_J.median():.0f} J")

anchors = [a.position_m for a in cfg.robot.ropes]
fig = plot_wall(df, cfg.scene, misses=True, anchors=anchors, p0=cfg.p0_m)
fig.savefig(out / "wall-map.png", dpi=80)
print(f"map written to {out / 'wall-map.png'}")
