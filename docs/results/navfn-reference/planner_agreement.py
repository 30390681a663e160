"""NavFn as now against the heap planner it replaced (d7d8a49~1), on the same costmaps: one
episode runs with the current planner and, at every replan, the old one plans on the same
global costmap from the same pose. Prints per replan the distance of each new path point to
the old path (max and mean over points), summarised over the episode, and both planners' ms.

    python planner_agreement.py OLD_PLANNER_PY CONTROLLER SCENARIO SEED SIM_S
"""
import importlib.util
import json
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

from sim.harness.episode import Episode
from sim.harness.schema import compose_config

spec = importlib.util.spec_from_file_location("oldplanner", sys.argv[1])
old = importlib.util.module_from_spec(spec)
sys.modules["oldplanner"] = old  # its dataclass looks itself up there
spec.loader.exec_module(old)
ctrl, scen, seed, sim_s = sys.argv[2], sys.argv[3], int(sys.argv[4]), float(sys.argv[5])
cfg = compose_config([f"controller={ctrl}", f"scenario={scen}", f"seed={seed}",
                      "log.cycles=false", f"episode.time_limit_s={sim_s}"])
ep = Episode(cfg, None)
nav = ep.navigator
new_plan = nav.planner.plan
old_planner = old.NavfnPlanner(old.PlannerConfig(**vars(nav.planner.cfg)))
rows = []


def both(costmap, start, goal):
    t0 = time.perf_counter()
    p_new = new_plan(costmap, start, goal)
    t1 = time.perf_counter()
    p_old = old_planner.plan(costmap, start, goal)
    t2 = time.perf_counter()
    if p_new is not None and p_old is not None:
        seg = np.linspace(0, 1, 5)[:-1]  # the old path densified to 4 points per segment
        dense = np.concatenate([p_old[:-1] + s * np.diff(p_old, axis=0) for s in seg] + [p_old[-1:]])
        d, _ = cKDTree(dense).query(p_new)
        rows.append({"max": float(d.max()), "mean": float(d.mean()), "len_new": float(np.linalg.norm(np.diff(p_new, axis=0), axis=1).sum()),
                     "len_old": float(np.linalg.norm(np.diff(p_old, axis=0), axis=1).sum()), "ms_new": (t1 - t0) * 1e3,
                     "ms_old": (t2 - t1) * 1e3})
    else:
        rows.append({"new_none": p_new is None, "old_none": p_old is None, "ms_new": (t1 - t0) * 1e3, "ms_old": (t2 - t1) * 1e3})
    return p_new


nav.planner.plan = both
while not ep.done:
    ep.step()
ok = [r for r in rows if "max" in r]
q = lambda k, f: float(f([r[k] for r in ok]))  # noqa: E731
print(json.dumps({"controller": ctrl, "scenario": scen, "seed": seed, "replans": len(rows), "compared": len(ok),
                  "only_one_found": sum(1 for r in rows if "max" not in r and r["new_none"] != r["old_none"]),
                  "max_dist_m_median": q("max", np.median), "max_dist_m_p90": q("max", lambda a: np.percentile(a, 90)),
                  "max_dist_m_max": q("max", np.max), "mean_dist_m_median": q("mean", np.median),
                  "length_ratio_median": float(np.median([r["len_new"] / r["len_old"] for r in ok])),
                  "ms_new_median": float(np.median([r["ms_new"] for r in rows])),
                  "ms_old_median": float(np.median([r["ms_old"] for r in rows]))}))
