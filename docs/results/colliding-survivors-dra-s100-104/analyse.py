"""Per-run and per-arm statistics of this study (README.md's rule) from the sweep folder:

    python docs/results/colliding-survivors-dra-s100-104/analyse.py SWEEP_DIR
"""

import json
import sys
from pathlib import Path

import pandas as pd

from sim.harness.report.agreement import frame_markdown

rows = []
for d in sorted(Path(sys.argv[1]).glob("*colliding_survivors=*")):
    ep = json.loads((d / "episode.json").read_text())
    rows.append({"arm": d.name.split("colliding_survivors=")[1].split(",")[0], "seed": ep["seed"], "outcome": ep["outcome"],
                 "td_s": round(ep["td_s"], 2), "cr_pct": round(ep["cr_pct"], 2), "wall_contact_s": ep["wall_contact_s"],
                 "n_recoveries": ep["n_recoveries"], "n_all_rejected": ep["n_all_rejected"], "reverse_s": round(ep["reverse_s"], 2)})
t = pd.DataFrame(rows).sort_values(["arm", "seed"])
print(frame_markdown(t))
print()
arms = t.groupby("arm").agg(runs=("seed", "size"), wall_contact_runs=("wall_contact_s", lambda s: int((s > 0).sum())),
                            aborted=("outcome", lambda s: int((s == "aborted").sum())),
                            successes=("outcome", lambda s: int((s == "success").sum())),
                            td_success_median=("td_s", lambda s: float(s[t.loc[s.index, "outcome"] == "success"].median())),
                            cr_median=("cr_pct", "median")).reset_index()
print(frame_markdown(arms))
