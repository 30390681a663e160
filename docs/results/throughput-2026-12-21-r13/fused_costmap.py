"""Experiment (not used by the code): what a whole-critic compiled CPU pass would give.

The costmap critic as it runs now (numba passes for the squared distances and the cell
selections, torch for sqrt, minimum, exp, mean and the collision select: bitwise torch's
results) against one numba pass that does all of it per rollout, with numba's own exp and a
sequential mean: results equal to float rounding, not bitwise. Inputs are the costmap calls
of a Vanilla c9p9 seed 0 episode (cycles 100-400), recorded in this process.

usage: python fused_costmap.py   (from the repository root; one torch thread)
"""

from __future__ import annotations

import time

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from numba import njit

import ducct.planning.critics.nav as nav
from sim.harness.app import CONF_DIR
from sim.harness.episode import Episode
from sim.harness.schema import to_config

torch.set_num_threads(1)


@njit(cache=False, nogil=True, fastmath=False)
def fused_costmap(p, walls, obs, obstacle_radius, inscribed, inflation, scaling, weight, collision_cost, cost,
                  collide):
    """p (K, T, 2) float32 rollout points; walls (W, 5) as nav._wall_array; obs (N, 2) ->
    cost (K,), collide (K,): nav.costmap_cost in one pass (float32 throughout, the mean
    accumulated sequentially in float32)."""
    zero, one = np.float32(0.0), np.float32(1.0)
    lethal, c252, inv254 = np.float32(254.0), np.float32(252.0), np.float32(1.0 / 254.0)
    K, T = p.shape[0], p.shape[1]
    for k in range(K):
        acc = zero
        hit = False
        for t in range(T):
            px, py = p[k, t, 0], p[k, t, 1]
            d2 = np.float32(np.inf)
            for w in range(walls.shape[0]):
                rx, ry = px - walls[w, 0], py - walls[w, 1]
                s = min(max((rx * walls[w, 2] + ry * walls[w, 3]) * walls[w, 4], zero), one)
                ex, ey = rx - s * walls[w, 2], ry - s * walls[w, 3]
                d2 = min(d2, ex * ex + ey * ey)
            d = np.sqrt(d2)
            if obs.shape[0] > 0:
                dp2 = np.float32(np.inf)
                for j in range(obs.shape[0]):
                    ex, ey = px - obs[j, 0], py - obs[j, 1]
                    dp2 = min(dp2, ex * ex + ey * ey)
                d = min(d, np.sqrt(dp2) - obstacle_radius)
            if d <= inscribed:
                c = lethal
            elif d <= inflation:
                c = c252 * np.exp(-scaling * (d - inscribed))
            else:
                c = zero
            hit = hit or c >= lethal
            acc += c * inv254
        collide[k] = hit
        cost[k] = collision_cost if hit else weight * (acc / np.float32(T))


def main() -> None:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = to_config(compose(config_name="config", overrides=["controller=vanilla", "scenario=c9p9",
                                                                 "log.cycles=false", "episode.time_limit_s=30"]))
    calls = []
    orig = nav.costmap_cost

    def record(*a, **k):
        out = orig(*a, **k)
        if 100 <= ep.step_index < 400:
            calls.append((a, k, out))
        return out

    nav.costmap_cost = record
    ep = Episode(cfg, None)
    while not ep.done and ep.step_index < 400:
        ep.step()
    nav.costmap_cost = orig
    f32 = np.float32
    dmax, flips, n = 0.0, 0, 0
    t_torch = t_fused = 0.0
    for a, k, (ref_cost, ref_collide) in calls:
        points, walls, obstacles, r_obs, ins, infl, scal, wgt, coll = a
        P = points.detach().contiguous().numpy()
        W = nav._wall_array(tuple(walls))
        O = obstacles.detach().to(points).reshape(-1, 2).numpy()
        cost, collide = np.empty(P.shape[0], f32), np.empty(P.shape[0], np.bool_)
        args = (P, W, O, f32(r_obs), f32(ins), f32(infl), f32(scal), f32(wgt), f32(coll), cost, collide)
        fused_costmap(*args)  # compiled on the first call
        t0 = time.perf_counter()
        for _ in range(5):
            orig(*a, **k)
        t1 = time.perf_counter()
        for _ in range(5):
            fused_costmap(*args)
        t2 = time.perf_counter()
        t_torch += (t1 - t0) / 5
        t_fused += (t2 - t1) / 5
        rc = ref_cost.numpy()
        dmax = max(dmax, float(np.max(np.abs(cost - rc) / np.maximum(np.abs(rc), 1e-12))))
        flips += int(np.sum(collide != ref_collide.numpy()))
        n += 1
    print(f"{n} costmap calls (K x T = {P.shape[0]} x {P.shape[1]}, {W.shape[0]} walls, up to "
          f"{max(c[0][2].shape[0] for c in calls)} detections)")
    print(f"now (numba passes + torch ops): {t_torch / n * 1e3:.3f} ms per call")
    print(f"one fused numba pass:           {t_fused / n * 1e3:.3f} ms per call")
    print(f"largest relative cost difference {dmax:.2e}; collision flags that differ: {flips}")


if __name__ == "__main__":
    main()
