"""Per controller and scenario: runs with wall contact, and in the 3 s before each run's first
wall contact the share of steps on which the chance constraint rejected >= 390 of 400 rollouts
and the MPPI-weighted costmap cost was >= 300 (critical_cost: the averaged plan enters
inscribed/lethal cells)."""
import glob, json, sys
import numpy as np, pandas as pd
rows = []
for d in sorted(glob.glob(sys.argv[1] + "/controller=*")):
    ctrl = d.split("controller=")[1].split(",")[0]; scen = d.split("scenario=")[1].split(",")[0]
    df = pd.read_parquet(d + "/steps.parquet", columns=["t", "wall_contact", "n_rejected", "cost_costmap", "failed", "nav_mode"])
    ep = json.load(open(d + "/episode.json"))
    first = df.t[df.wall_contact].min() if df.wall_contact.any() else np.nan
    pre = df[(df.t >= first - 3) & (df.t < first)] if np.isfinite(first) else df.iloc[:0]
    rows.append(dict(controller=ctrl, scenario=scen, wall=bool(df.wall_contact.any()), wall_s=ep["wall_contact_s"], outcome=ep["outcome"],
                     pre_mostly_rejected=float((pre.n_rejected >= 390).mean()) if len(pre) else np.nan,
                     pre_costmap_critical=float((pre.cost_costmap >= 300).mean()) if len(pre) else np.nan,
                     run_mostly_rejected=float((df.n_rejected >= 390).mean())))
t = pd.DataFrame(rows)
g = t.groupby(["scenario", "controller"])
out = g.agg(runs=("wall", "size"), wall_runs=("wall", "sum"), aborted=("outcome", lambda s: int((s == "aborted").sum())),
            aborted_with_wall=("outcome", lambda s: int(((s == "aborted") & t.loc[s.index, "wall"]).sum())),
            pre_rejected=("pre_mostly_rejected", "median"), pre_critical=("pre_costmap_critical", "median"),
            steps_mostly_rejected=("run_mostly_rejected", "mean"))
print(out.round(3).to_markdown() if hasattr(out, "to_markdown") and False else out.round(3).to_string())
