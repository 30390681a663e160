"""Per-run reversing statistics of the under-prediction study (README.md's rule):

    python docs/results/reverse-under-pred-s100-104/analyse.py SWEEP_DIR

reversing = v < -0.05 m/s; norej_share = share of reversing steps with no rollout rejected by
the chance constraint; med_min_dist = median nearest-pedestrian distance on reversing steps;
top_critic = the critic with the largest MPPI-weighted mean cost (steps.parquet cost_*) on
reversing steps; *_med = that cost's median there."""
import json, sys, glob, os
import numpy as np, pandas as pd
rows = []
for d in sorted(glob.glob(sys.argv[1] + "/calib*")):
    w = d.split("controller.risk.weight=")[1].split(",")[0]
    seed = int(d.split("seed=")[1])
    ep = json.load(open(d + "/episode.json"))
    df = pd.read_parquet(d + "/steps.parquet")
    dt = float(np.median(np.diff(df.t)))
    rev = df.v < -0.05
    costs = [c for c in df.columns if c.startswith("cost_")]
    r = df[rev]
    share_norej = float((r.n_rejected == 0).mean()) if len(r) else float("nan")
    fin = r.min_dist[np.isfinite(r.min_dist)]
    # which critic has the largest weighted-mean cost on the reversing steps vs forward steps
    cm_rev = r[costs].median() if len(r) else None
    rows.append(dict(arm="A w=100" if w == "100" else "B w=0", seed=seed, outcome=ep.get("outcome", ep.get("status")),
                     td_s=ep.get("td_s", ep.get("metrics", {}).get("td_s")),
                     reverse_s=rev.sum() * dt, reverse_share=rev.mean(),
                     norej_share=share_norej, med_min_dist=float(fin.median()) if len(fin) else float("nan"),
                     follow_share=float((r.nav_mode == "follow_path").mean()) if len(r) else float("nan"),
                     top_critic=(cm_rev.drop("cost_control", errors="ignore").idxmax() if cm_rev is not None else "-"),
                     risk_med=float(cm_rev["cost_risk"]) if cm_rev is not None else float("nan"),
                     costmap_med=float(cm_rev["cost_costmap"]) if cm_rev is not None else float("nan"),
                     pf_med=float(cm_rev["cost_prefer_forward"]) if cm_rev is not None else float("nan")))
t = pd.DataFrame(rows).sort_values(["arm", "seed"])
pd.set_option("display.width", 250)
print(t.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
for arm, g in t.groupby("arm"):
    print(arm, "median reverse_s", g.reverse_s.median(), "median no-reject share", g.norej_share.median(), "median dist", g.med_min_dist.median())
