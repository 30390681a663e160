"""Per-run and per-arm statistics of the colliding-survivors studies (their READMEs' rule)
from one or more sweep folders:

    python docs/results/colliding-survivors-dra-s100-104/analyse.py SWEEP_DIR [SWEEP_DIR ...]

Per arm and scene, and per arm pooled over the scenes when there are several.
"""

import json
import sys
from pathlib import Path

import pandas as pd

from sim.harness.report.agreement import frame_markdown


def arm_stats(t: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Runs, wall-contact runs, aborts, successes, median TD of successes, median CR per group."""
    success = t["outcome"] == "success"
    return t.groupby(by).agg(
        runs=("seed", "size"), wall_contact_runs=("wall_contact_s", lambda s: int((s > 0).sum())),
        aborted=("outcome", lambda s: int((s == "aborted").sum())),
        successes=("outcome", lambda s: int((s == "success").sum())),
        td_success_median=("td_s", lambda s: float(s[success.loc[s.index]].median())),
        cr_median=("cr_pct", "median")).reset_index()


rows = []
for sweep in sys.argv[1:]:
    for d in sorted(Path(sweep).glob("*colliding_survivors=*")):
        ep = json.loads((d / "episode.json").read_text())
        scene = d.name.split("scenario=")[1].split(",")[0] if "scenario=" in d.name else "?"
        rows.append({"arm": d.name.split("colliding_survivors=")[1].split(",")[0], "scenario": scene,
                     "seed": ep["seed"], "outcome": ep["outcome"], "td_s": round(ep["td_s"], 2),
                     "cr_pct": round(ep["cr_pct"], 2), "wall_contact_s": ep["wall_contact_s"],
                     "n_recoveries": ep["n_recoveries"], "n_all_rejected": ep["n_all_rejected"],
                     "reverse_s": round(ep["reverse_s"], 2)})
t = pd.DataFrame(rows).sort_values(["scenario", "arm", "seed"])
print(frame_markdown(t))
print()
print(frame_markdown(arm_stats(t, ["scenario", "arm"])))
if t["scenario"].nunique() > 1:
    print()
    print(frame_markdown(arm_stats(t, ["arm"])))
