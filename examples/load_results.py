"""Loading results: a dataset is plain Parquet, one folder mu_<value> per friction coefficient.

    python examples/load_results.py [OUT]   # sweeps configs/small.toml into OUT/load_results/small

Reads the dataset with clio-reach's own loader (typed columns, only what you ask for), with
pandas and with DuckDB (SQL over the files), and prints the summary table of `clio-reach summary`.
"""

import duckdb
import pandas as pd

import clio_reach
from _common import ROOT, out_dir

out = out_dir("load_results") / "small"
cfg = clio_reach.load_config(ROOT / "configs" / "small.toml")   # 16 targets, mu = 0.7 and 1.0
clio_reach.sweep(cfg, out, jobs=1)                               # resumed when run again

# 1. clio-reach's loader: a pandas DataFrame sorted by (mu, x_m, y_m, z_m)
df = clio_reach.load_results(out, columns=["winch_energy_J", "tf_s"], status="reachable")
print("median winch energy [J] of the reachable targets per mu:")
print(df.groupby("mu")["winch_energy_J"].median().round(2).to_string())

# 2. pandas on the folder: mu comes from the folder names (Hive partitions); _warm/ is skipped
raw = pd.read_parquet(out)
print(f"pandas: {len(raw)} rows, mu is {raw['mu'].dtype}")

# 3. DuckDB: SQL over the same files
con = duckdb.connect()
counts = con.execute(f"""
    SELECT mu, status, count(*) AS n
    FROM read_parquet('{out}/**/*.parquet', hive_partitioning = true)
    GROUP BY mu, status ORDER BY mu, status""").df()
print(counts.to_string(index=False))

# 4. the per-mu summary of `clio-reach summary` (unrounded)
table = clio_reach.summarise(out)
print(table[["mu", "targets", "reachable", "reachable_share", "reachable_area_m2"]].to_string(index=False))
