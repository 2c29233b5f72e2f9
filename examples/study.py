"""A study over a parameter: one sweep per value of any config field, here the leg's push bound.

    python examples/study.py [OUT]   # OUT/study/results/fu_max_N=<value>/ per value

A config with a [sweep.study] table (docs/design.md, "Studies over any parameter") is swept once
per value, each value an ordinary dataset in <out>/<column>=<value>/, the value a column of every
Parquet reader. The paper's robot with a push of at most 200, 400 and 1000 N (the paper's), on
7 targets across the lateral frontier at mu = 0.7: 1, 3 and 3 of them reachable (measured).
"""

import clio_reach
from clio_reach.sweeps.study import load_study, run_study
from _common import out_dir

out = out_dir("study")
(out / "push-study.toml").write_text("""
name = "push-study"
[ocp]
n_intervals = 30
transcription = "shooting"
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
[sweep.grid]
x_m = [1.508]
y_m = [0.0, 1.0, 2.0, 3.0]
z_m = [-14.0]
[sweep.study]
parameter = "robot.leg.fu_max_N"
values = [200.0, 400.0, 1000.0]
name = "fu_max_N"
""")
cfg = clio_reach.load_config(out / "push-study.toml")
run_study(cfg, out / "results", echo=lambda line: None, jobs=1, progress=False)

df = load_study(out / "results")        # every value's rows, fu_max_N a float column
table = df.groupby("fu_max_N").agg(targets=("status", "size"),
                                  reachable=("status", lambda s: int((s == "reachable").sum())))
print(table.to_string())
