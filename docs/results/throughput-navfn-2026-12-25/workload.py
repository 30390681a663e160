"""The risk workload of the c9p9 bench episode (seed 0, 20 s): per controller cycle, the
rollout steps with a relevant pedestrian, the grid cells the quadrature evaluates and the
pedestrians. One JSON line; run it on a tree with PYTHONPATH=TREE:

    PYTHONPATH=TREE python workload.py CONTROLLER [OVERRIDE ...]

It composes its config by hand, not with sim.harness.schema.compose_config, because it must
also run on 726deb8, which predates that helper."""
import json, sys
import numpy as np
import ducct.planning.risk as R
import ducct.planning.risk.grid as G
from hydra import compose, initialize_config_dir
from sim.harness.app import CONF_DIR
from sim.harness.episode import Episode
from sim.harness.schema import register_configs, to_config

rec = []
orig = G.grid_risk
def wrapped(cfg, positions, robot_cov, peds, info=None):
    info = {} if info is None else info
    out = orig(cfg, positions, robot_cov, peds, info)
    steps = int(info["steps"].numel()) if "steps" in info else 0
    rec.append((steps, int(info.get("cells", 0)), int(peds.n)))
    return out
R.grid_risk = wrapped
register_configs()
ctrl = sys.argv[1] if len(sys.argv) > 1 else "dra"
ovs = [f"controller={ctrl}", "scenario=c9p9", "seed=0", "log.cycles=false", "episode.time_limit_s=20", *sys.argv[2:]]
with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
    cfg = to_config(compose(config_name="config", overrides=ovs))
ep = Episode(cfg, None)
while not ep.done:
    ep.step()
a = np.array(rec)
print(json.dumps({"controller": ctrl, "overrides": sys.argv[2:], "cycles": len(a), "steps_per_cycle": a[:, 0].mean(),
                  "cells_per_cycle": a[:, 1].mean(), "peds_per_cycle": a[:, 2].mean(),
                  "cycles_with_risk_steps": int((a[:, 0] > 0).sum())}))
