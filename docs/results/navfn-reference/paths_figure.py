"""paths.png: NavFn (now) and the exact-order heap planner it replaced (d7d8a49~1) on one
global costmap: DRA, c9p9, seed 0, at t = 12 s, from the believed pose to the goal.

    python paths_figure.py OLD_PLANNER_PY OUT_PNG
"""
import importlib.util
import sys

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sim.harness.episode import Episode  # noqa: E402
from sim.harness.schema import compose_config  # noqa: E402

spec = importlib.util.spec_from_file_location("oldplanner", sys.argv[1])
old = importlib.util.module_from_spec(spec)
sys.modules["oldplanner"] = old
spec.loader.exec_module(old)
cfg = compose_config(["controller=dra", "scenario=c9p9", "seed=0",
                      "log.cycles=false", "episode.time_limit_s=12"])
ep = Episode(cfg, None)
while not ep.done:
    ep.step()
nav, cm = ep.navigator, ep.navigator.costmap
s, g = nav.ctx.belief.mean[:2], nav.goal[:2]
new, heap = nav.planner.plan(cm, s, g), old.NavfnPlanner(old.PlannerConfig()).plan(cm, s, g)
length = lambda p: np.linalg.norm(np.diff(p, axis=0), axis=1).sum()  # noqa: E731
fig, ax = plt.subplots(figsize=(14, 3.2))
ax.imshow(cm.cost, origin="lower", extent=(0, cm.width * cm.res, 0, cm.height * cm.res), cmap="gray_r", vmin=0, vmax=254)
ax.plot(new[:, 0], new[:, 1], "r-", lw=1.5, label=f"NavFn, navfn.cpp's propagation ({length(new):.2f} m)")
ax.plot(heap[:, 0], heap[:, 1], "b--", lw=1.5, label=f"exact-order heap, until d7d8a49 ({length(heap):.2f} m)")
ax.plot(*s, "go", label="robot (belief)")
ax.plot(*g, "k*", ms=10, label="goal")
ax.set_xlabel("x [m]")
ax.set_ylabel("y [m]")
ax.set_title("Global plans on the same costmap (DRA, c9p9, seed 0, t = 12 s); grey: Nav2 costmap cost")
ax.legend(loc="lower right", fontsize=8)
fig.savefig(sys.argv[2], dpi=90, bbox_inches="tight")
print(f"NavFn {length(new):.3f} m, heap {length(heap):.3f} m")
