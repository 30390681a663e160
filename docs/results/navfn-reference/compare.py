"""Our NavFn (ducct/navigation/planner.py) against navigation2's own navfn.cpp at f4108e5,
compiled: the same costmaps, start and goal into both; the potentials compared bit for bit
(float32) and the paths of calcPath point for point.

    python compare.py NAVFN_REF_BINARY [EPISODE_SIM_S]

NAVFN_REF_BINARY is navfn.cpp + a 30-line driver (stdin: H, W, si, sj, gi, gj, astar and the
uint8 costmap; stdout: the potential and calcPath's points), built as README.md says. The
costmaps: 40 random grids (random marks inflated as Nav2, random start and goal) and the
global costmap at every replan of two episodes (DRA and DUCCT, c9p9, seed 0).
"""
import json
import subprocess
import sys

import numpy as np

from ducct.messages import CorridorMap
from ducct.navigation.costmap import CostmapConfig, GlobalCostmap
from ducct.navigation.planner import COST_NEUTRAL, NavfnPlanner, PATH_STEP, descend, potential, traversal_cost
from sim.harness.episode import Episode
from sim.harness.schema import compose_config

REF = sys.argv[1]
SIM_S = float(sys.argv[2]) if len(sys.argv) > 2 else 60.0


def reference(cost: np.ndarray, s, g, astar: bool):
    H, W = cost.shape
    head = np.array([H, W, s[0], s[1], g[0], g[1], int(astar)], dtype=np.int32).tobytes()
    out = subprocess.run([REF], input=head + cost.astype(np.uint8).tobytes(), capture_output=True, check=True).stdout
    pot = np.frombuffer(out[:4 * H * W], dtype=np.float32).reshape(H, W)
    n = int(np.frombuffer(out[4 * H * W:4 * H * W + 4], dtype=np.int32)[0])
    xy = np.frombuffer(out[4 * H * W + 4:], dtype=np.float32)
    return pot, np.stack((xy[:n], xy[n:2 * n]), axis=1)


def ours(cost: np.ndarray, s, g, astar: bool):
    c = traversal_cost(cost)
    c[s] = COST_NEUTRAL
    pot = potential(c, s[0], s[1], g[0], g[1], astar)
    return pot, descend(pot, g[0], g[1], s[0], s[1], PATH_STEP)


def case(cost, s, g, astar, rows, tag):
    cost = cost.copy()
    cost[s] = 0  # clearRobotCell
    pr, path_r = reference(cost, s, g, astar)
    po, path_o = ours(cost, s, g, astar)
    same_path = path_r.shape == path_o.shape and np.array_equal(path_r, path_o)
    rows.append({"case": tag, "astar": astar, "pot_bitwise": bool(np.array_equal(pr, po)),
                 "pot_max_abs_diff": float(np.max(np.abs(pr.astype(float) - po.astype(float)))),
                 "path_points_ref": len(path_r), "path_points_ours": len(path_o), "path_bitwise": bool(same_path)})


rows: list = []
rng = np.random.default_rng(0)
for k in range(40):
    cm = GlobalCostmap(CostmapConfig(), CorridorMap.rectangle(float(rng.uniform(6, 20)), float(rng.uniform(3, 6))))
    cm.obstacle[rng.integers(0, cm.height, 30), rng.integers(0, cm.width, 30)] = True
    cm.inflate()
    free = np.argwhere(cm.cost < 253)
    s, g = (tuple(int(v) for v in free[rng.integers(len(free))]) for _ in range(2))
    case(cm.cost, s, g, bool(k % 4 == 3), rows, f"random {k}")

for ctrl in ("dra", "ducct"):
    cfg = compose_config([f"controller={ctrl}", "scenario=c9p9", "seed=0",
                          "log.cycles=false", f"episode.time_limit_s={SIM_S}"])
    ep = Episode(cfg, None)
    nav = ep.navigator
    plan = nav.planner.plan

    def spy(costmap, start, goal, ctrl=ctrl):
        s, g = NavfnPlanner._to_map(costmap, start), NavfnPlanner._to_map(costmap, goal)
        case(costmap.cost, s, g, False, rows, f"{ctrl} c9p9 seed 0 t={ep.step_index * cfg.world.dt:.1f}")
        return plan(costmap, start, goal)

    nav.planner.plan = spy
    while not ep.done:
        ep.step()

n = len(rows)
print(json.dumps({"cases": n, "pot_bitwise": sum(r["pot_bitwise"] for r in rows),
                  "path_bitwise": sum(r["path_bitwise"] for r in rows),
                  "pot_max_abs_diff": max(r["pot_max_abs_diff"] for r in rows)}))
for r in rows:
    if not (r["pot_bitwise"] and r["path_bitwise"]):
        print(json.dumps(r))
