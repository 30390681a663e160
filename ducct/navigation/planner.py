"""A NavFn-like grid planner (nav2_navfn_planner, ``use_astar: false``) on the global costmap.

NavFn::setCostmap turns a costmap value c < 253 into the traversal cost
COST_NEUTRAL + COST_FACTOR c = 50 + 0.8 c and makes c >= 253 (inscribed or lethal)
impassable; the robot's own cell is cleared (NavFn's clearRobotCell). As NavFn (whose
makePlan swaps start and goal) the potential spreads from the robot's cell with
NavFn::updateCell's planar-wave update, and the path descends its gradient from the
goal in half-cell steps (NavFn::calcPath), then is reversed. The one difference: cells
are settled in exact potential order from a binary heap, where NavFn uses threshold
buckets. ``tolerance`` (bringup 0.5 m): when the goal cell is not reachable, the path
ends at the reachable cell nearest the goal within it, as NavFn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ducct.navigation.costmap import INSCRIBED, GlobalCostmap

COST_NEUTRAL = 50.0
COST_FACTOR = 0.8
PATH_STEP = 0.5  # NavFn's pathStep [cells]


@dataclass
class PlannerConfig:
    """nav2_bringup ``planner_server.GridBased`` (NavfnPlanner): tolerance [m]; use_astar:
    A* with the admissible heuristic COST_NEUTRAL x Euclidean cell distance (bringup: false)."""

    tolerance: float = 0.5  # NavFn: an unreachable goal is replaced by the nearest reachable cell this close [m]
    use_astar: bool = False  # NavFn: A* order instead of Dijkstra (bringup: false)

    def __post_init__(self):
        if not self.tolerance >= 0:
            raise ValueError(f"navigator.planner.tolerance must be >= 0, got {self.tolerance}")


def traversal_cost(cost: np.ndarray) -> np.ndarray:
    """(H, W) uint8 costmap -> float64 per-cell traversal cost, inf where impassable."""
    c = COST_NEUTRAL + COST_FACTOR * cost.astype(np.float64)
    return np.where(cost >= INSCRIBED, np.inf, c)


@njit(cache=True, nogil=True)
def _heap_push(heap_k, heap_v, n, k, v):  # pragma: no cover - compiled
    p = n
    while p > 0:
        q = (p - 1) // 2
        if heap_k[q] <= k:
            break
        heap_k[p], heap_v[p] = heap_k[q], heap_v[q]
        p = q
    heap_k[p], heap_v[p] = k, v
    return n + 1


@njit(cache=True, nogil=True)
def _heap_pop(heap_k, heap_v, n):  # pragma: no cover - compiled
    v = heap_v[0]
    n -= 1
    if n > 0:
        k_last, v_last = heap_k[n], heap_v[n]
        p = 0
        while True:
            c = 2 * p + 1
            if c >= n:
                break
            if c + 1 < n and heap_k[c + 1] < heap_k[c]:
                c += 1
            if heap_k[c] < k_last:
                heap_k[p], heap_v[p] = heap_k[c], heap_v[c]
                p = c
            else:
                break
        heap_k[p], heap_v[p] = k_last, v_last
    return v, n


@njit(cache=True, nogil=True)
def potential(cell_cost, si, sj, gi, gj, h_scale):  # pragma: no cover - compiled
    """NavFn's potential: the planar-wave update of NavFn::updateCell from (si, sj),
    cells settled in increasing potential (a binary heap where NavFn uses threshold
    buckets), stopped once (gi, gj) is settled. cell_cost (H, W) float64, inf impassable.
    A cell's potential from its lowest 4-neighbour ta and the lowest across tc:
    ta + hf if tc - ta >= hf, else ta + hf (-0.2301 d^2 + 0.5307 d + 0.7040), d = (tc - ta) / hf
    (NavFn's quadratic fit of the eikonal solution). h_scale > 0: A* order (key + h_scale x
    Euclidean cell distance to (gi, gj)). Returns pot (H, W), inf where not reached."""
    H, W = cell_cost.shape
    pot = np.full((H, W), np.inf)
    done = np.zeros((H, W), dtype=np.bool_)
    cap = 4 * H * W + 1
    heap_k = np.empty(cap, dtype=np.float64)
    heap_v = np.empty(cap, dtype=np.int64)
    pot[si, sj] = 0.0
    n = _heap_push(heap_k, heap_v, 0, h_scale * math.hypot(si - gi, sj - gj), si * W + sj)
    di = np.array([-1, 1, 0, 0])
    dj = np.array([0, 0, -1, 1])
    while n > 0:
        v, n = _heap_pop(heap_k, heap_v, n)
        i, j = v // W, v % W
        if done[i, j]:
            continue
        done[i, j] = True
        if i == gi and j == gj:
            break
        for m in range(4):
            a, b = i + di[m], j + dj[m]
            if a < 0 or a >= H or b < 0 or b >= W or done[a, b]:
                continue
            hf = cell_cost[a, b]
            if not hf < np.inf:
                continue
            l = pot[a, b - 1] if b > 0 else np.inf
            r = pot[a, b + 1] if b < W - 1 else np.inf
            u = pot[a - 1, b] if a > 0 else np.inf
            d = pot[a + 1, b] if a < H - 1 else np.inf
            tc = min(l, r)
            ta = min(u, d)
            if tc < ta:
                ta, tc = tc, ta
            dc = tc - ta  # inf when only one direction is known
            if dc >= hf:
                p = ta + hf
            else:
                x = dc / hf
                p = ta + hf * (-0.2301 * x * x + 0.5307 * x + 0.7040)
            if p < pot[a, b]:
                pot[a, b] = p
                n = _heap_push(heap_k, heap_v, n, p + h_scale * math.hypot(a - gi, b - gj), a * W + b)
    return pot


@njit(cache=True, nogil=True)
def descend(pot, gi, gj, si, sj, step):  # pragma: no cover - compiled
    """NavFn::calcPath: from cell (gi, gj) down the potential to (si, sj), ``step`` cells
    at a time along the bilinearly interpolated normalised gradient; next to an unreached
    cell, or when oscillating, it moves to the lowest 8-neighbour instead. Returns (P, 2)
    points in cell units (x = column + 0.5, y = row + 0.5), ending at the start cell."""
    H, W = pot.shape
    max_steps = 4 * (H + W) * 4
    out = np.empty((max_steps + 2, 2))
    x, y = gj + 0.5, gi + 0.5
    out[0, 0], out[0, 1] = x, y
    k = 1
    for _ in range(max_steps):
        j, i = int(x), int(y)
        if abs(i - si) <= 1 and abs(j - sj) <= 1:
            break
        near_unknown = i < 2 or i >= H - 2 or j < 2 or j >= W - 2
        if not near_unknown:
            for a in range(i - 2, i + 3):
                for b in range(j - 2, j + 3):
                    if not pot[a, b] < np.inf:
                        near_unknown = True
        osc = k >= 3 and abs(out[k - 3, 0] - x) < 1e-9 and abs(out[k - 3, 1] - y) < 1e-9
        if near_unknown or osc:
            bi, bj, best = i, j, pot[i, j]
            for a in range(max(i - 1, 0), min(i + 2, H)):
                for b in range(max(j - 1, 0), min(j + 2, W)):
                    if pot[a, b] < best:
                        bi, bj, best = a, b, pot[a, b]
            if bi == i and bj == j:
                break  # a local minimum off the start: cannot happen on a settled potential
            x, y = bj + 0.5, bi + 0.5
        else:
            # gradients at the 4 cell centres around (x, y), bilinearly interpolated
            j0, i0 = int(x - 0.5), int(y - 0.5)
            fx, fy = x - 0.5 - j0, y - 0.5 - i0
            gx = 0.0
            gy = 0.0
            for a, wa in ((i0, 1.0 - fy), (i0 + 1, fy)):
                for b, wb in ((j0, 1.0 - fx), (j0 + 1, fx)):
                    gx += wa * wb * 0.5 * (pot[a, b + 1] - pot[a, b - 1])
                    gy += wa * wb * 0.5 * (pot[a + 1, b] - pot[a - 1, b])
            norm = math.hypot(gx, gy)
            if norm == 0.0:
                break
            x -= step * gx / norm
            y -= step * gy / norm
        out[k, 0], out[k, 1] = x, y
        k += 1
    out[k, 0], out[k, 1] = sj + 0.5, si + 0.5
    return out[:k + 1]


class NavfnPlanner:
    """``plan(costmap, start (2,), goal (2,)) -> (M, 2) path`` or None (no valid path)."""

    def __init__(self, cfg: PlannerConfig):
        self.cfg = cfg

    def plan(self, costmap: GlobalCostmap, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        start, goal = np.asarray(start, float)[:2], np.asarray(goal, float)[:2]
        cell_cost = traversal_cost(costmap.cost)
        (si,), (sj,) = costmap.cells(start[None])
        (gi,), (gj,) = costmap.cells(goal[None])
        cell_cost[si, sj] = COST_NEUTRAL  # clearRobotCell
        h = COST_NEUTRAL if self.cfg.use_astar else 0.0
        target = (gi, gj)
        if not np.isfinite(cell_cost[gi, gj]):
            target = self._nearest_free(cell_cost, costmap, goal)
            if target is None:
                return None
        pot = potential(cell_cost, si, sj, target[0], target[1], h)
        if not np.isfinite(pot[target]):
            # the goal's region is cut off: NavFn's tolerance takes the reached cell nearest the goal
            target = self._nearest_free(np.where(np.isfinite(pot), cell_cost, np.inf), costmap, goal)
            if target is None:
                return None
            pot = potential(cell_cost, si, sj, target[0], target[1], h)
        cells = descend(pot, target[0], target[1], si, sj, PATH_STEP)[::-1]  # start -> goal, cell units
        path = cells * costmap.res
        path[0] = start
        if target == (gi, gj):
            path[-1] = goal
        return path

    def _nearest_free(self, cell_cost: np.ndarray, costmap: GlobalCostmap, goal: np.ndarray):
        """The finite-cost cell nearest the goal within ``tolerance`` (None if none)."""
        r = int(math.ceil(self.cfg.tolerance / costmap.res))
        (gi,), (gj,) = costmap.cells(goal[None])
        i0, i1 = max(gi - r, 0), min(gi + r + 1, costmap.height)
        j0, j1 = max(gj - r, 0), min(gj + r + 1, costmap.width)
        ii, jj = np.mgrid[i0:i1, j0:j1]
        d = np.linalg.norm(costmap.centre(ii.ravel(), jj.ravel()) - goal, axis=1)
        ok = np.isfinite(cell_cost[ii.ravel(), jj.ravel()]) & (d <= self.cfg.tolerance)
        if not ok.any():
            return None
        k = np.flatnonzero(ok)[np.argmin(d[ok])]
        return int(ii.ravel()[k]), int(jj.ravel()[k])
