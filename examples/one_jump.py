"""One jump: plan, replay and verify it (what `clio-reach solve` does), then save the plan.

    python examples/one_jump.py [OUT]      # writes OUT/one_jump/plan.json (default results/examples)

The paper's robot and wall (configs/paper.toml) jumps from p0 = (0.24, 0, -8) m to a target
1.5 m out from the wall, 0.5 m to the side and 6 m lower, at the friction coefficient mu = 0.7.
"""

import json

import clio_reach
from _common import ROOT, out_dir

cfg = clio_reach.load_config(ROOT / "configs" / "paper.toml")
plan = clio_reach.plan_jump(cfg, (1.508, 0.5, -14.0), mu=0.7)

print(f"status: {plan.status}")                      # verified: the replay landed within 1 cm
print(f"jump duration tf = {plan.tf_s:.3f} s")
d = plan.as_dict()
print(f"push (Fun, Fut) = ({d['fun_N']:.1f}, {d['fut_N']:.1f}) N, winch energy {d['winch_energy_J']:.1f} J")
print(f"replayed landing error {1000 * d['final_error_m']:.2f} mm")

out = out_dir("one_jump") / "plan.json"
out.write_text(json.dumps(d, indent=1))
print(f"plan written to {out}")
