"""NavFn (nav2_navfn_planner, navigation2 f4108e5 ``src/navfn.cpp``, ``src/navfn_planner.cpp``)
on the global costmap, line for line where it decides anything.

- NavFn::setCostmap: a costmap value c < 253 becomes the uint8 traversal cost
  int(COST_NEUTRAL + COST_FACTOR c) = int(50 + 0.8 c); c >= 253 (inscribed, lethal)
  becomes COST_OBS = 254, impassable; setupNavFn makes the grid's outer border COST_OBS.
- makePlan swaps start and goal: the potential spreads from the robot's cell (cleared
  first: clearRobotCell) and the path descends it from the goal.
- propNavFnDijkstra / propNavFnAstar: float32 potentials, NavFn::updateCell's planar-wave
  update, cells kept in three threshold buffers (current, next, overflow; the threshold
  rises by 2 COST_NEUTRAL when the current one empties), PRIORITYBUFSIZE entries each, at
  most max(nx ny / 20, nx + ny) cycles, stopped as soon as the goal cell has a potential.
  This is O(cells) per plan and settles cells only approximately in potential order, as
  NavFn does.
- NavFn::calcPath / gradCell: from the goal in pathStep = 0.5-cell steps along the
  bilinear interpolation of per-cell normalised gradients; beside an unreached cell, or
  when oscillating, to the lowest 8-neighbour; done when the nearest cell's potential is
  below COST_NEUTRAL (the robot's cell); at most 4 max(nx, ny) steps.
- NavfnPlanner::worldToMap rounds (cell k sits at k resolution, half a cell from the
  costmap's own cell centre; mapToWorld likewise), the goal tolerance (bringup 0.5 m) scans
  a square of points ``resolution`` apart for the reached one nearest the goal, and
  smoothApproachToGoal ends the path at the goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ducct.navigation.costmap import INSCRIBED, GlobalCostmap

COST_NEUTRAL = 50  # NavFn: open space
COST_FACTOR = 0.8  # NavFn: costmap value -> traversal cost slope
COST_OBS = 254  # NavFn: impassable
POT_HIGH = 1.0e10  # NavFn: unassigned potential
PRIORITYBUFSIZE = 10000  # NavFn: entries per threshold buffer
PATH_STEP = 0.5  # NavFn's pathStep [cells]


@dataclass
class PlannerConfig:
    """nav2_bringup ``planner_server.GridBased`` (NavfnPlanner): tolerance [m]; use_astar:
    NavFn's A* (propNavFnAstar, heuristic COST_NEUTRAL x Euclidean cell distance; bringup: false)."""

    tolerance: float = 0.5  # NavFn: an unreachable goal is replaced by the nearest reached point this close [m]
    use_astar: bool = False  # NavFn: A* order instead of Dijkstra (bringup: false)

    def __post_init__(self):
        if not self.tolerance >= 0:
            raise ValueError(f"navigator.planner.tolerance must be >= 0, got {self.tolerance}")


def traversal_cost(cost: np.ndarray) -> np.ndarray:
    """NavFn::setCostmap (a ROS map): (H, W) uint8 costmap -> (H, W) uint8 NavFn cost,
    int(50 + 0.8 c) below INSCRIBED, COST_OBS from it."""
    c = (COST_NEUTRAL + COST_FACTOR * cost.astype(np.float64)).astype(np.int64)  # C's int conversion truncates
    return np.where(cost >= INSCRIBED, COST_OBS, np.minimum(c, COST_OBS - 1)).astype(np.uint8)


@njit(cache=True, nogil=True)
def potential(cost, si, sj, gi, gj, astar):  # pragma: no cover - compiled
    """NavFn's propagation from the robot's cell (si, sj) until the goal cell (gi, gj) has a
    potential. cost (H, W) uint8 NavFn costs (setupNavFn makes the border COST_OBS here).
    Returns pot (H, W) float32, POT_HIGH where not reached."""
    H, W = cost.shape
    ns = H * W
    c = cost.copy().reshape(ns)
    for j in range(W):
        c[j] = COST_OBS
        c[(H - 1) * W + j] = COST_OBS
    for i in range(H):
        c[i * W] = COST_OBS
        c[i * W + W - 1] = COST_OBS
    pot = np.full(ns, np.float32(POT_HIGH), dtype=np.float32)
    pending = np.zeros(ns, dtype=np.bool_)
    buf = np.empty((3, PRIORITYBUFSIZE), dtype=np.int64)  # rows: current, next, overflow (swapped by index)
    fill = np.zeros(3, dtype=np.int64)
    cur, nxt, over = 0, 1, 2
    start = gi * W + gj if 0 <= gi < H and 0 <= gj < W else -1  # NavFn's "start" after the swap: the goal
    k = si * W + sj
    pot[k] = 0.0  # initCost
    for n in (k + 1, k - 1, k - W, k + W):
        if 0 <= n < ns and not pending[n] and c[n] < COST_OBS and fill[cur] < PRIORITYBUFSIZE:
            buf[cur, fill[cur]] = n
            fill[cur] += 1
            pending[n] = True
    inv_sqrt2 = 0.707106781
    cur_t = np.float32(COST_OBS)
    if astar:
        cur_t = np.float32(np.float32(math.hypot(sj - gj, si - gi) * COST_NEUTRAL) + cur_t)
    cycles = max(ns // 20, H + W)
    for _ in range(cycles):
        if fill[cur] == 0 and fill[nxt] == 0:
            break
        for q in range(fill[cur]):
            pending[buf[cur, q]] = False
        for q in range(fill[cur]):
            n = buf[cur, q]
            if c[n] >= COST_OBS:
                continue
            l, r, u, d = pot[n - 1], pot[n + 1], pot[n - W], pot[n + W]
            tc = l if l < r else r
            ta = u if u < d else d
            hf = np.float32(c[n])
            dc = np.float32(tc - ta)
            if dc < 0:
                dc = -dc
                ta = tc
            if dc >= hf:
                p = np.float32(ta + hf)
            else:
                div = np.float32(dc / hf)
                v = np.float32(-0.2301 * div * div + 0.5307 * div + 0.7040)
                p = np.float32(ta + np.float32(hf * v))
            if p < pot[n]:
                le = np.float32(inv_sqrt2 * np.float32(c[n - 1]))
                re = np.float32(inv_sqrt2 * np.float32(c[n + 1]))
                ue = np.float32(inv_sqrt2 * np.float32(c[n - W]))
                de = np.float32(inv_sqrt2 * np.float32(c[n + W]))
                pot[n] = p
                if astar:
                    p = np.float32(p + np.float32(math.hypot(n % W - gj, n // W - gi) * COST_NEUTRAL))
                b = nxt if p < cur_t else over
                for m, lim, e in ((n - 1, l, le), (n + 1, r, re), (n - W, u, ue), (n + W, d, de)):
                    if lim > np.float32(p + e) and 0 <= m < ns and not pending[m] and c[m] < COST_OBS \
                            and fill[b] < PRIORITYBUFSIZE:
                        buf[b, fill[b]] = m
                        fill[b] += 1
                        pending[m] = True
        fill[cur] = 0
        cur, nxt = nxt, cur  # the next buffer becomes the current one
        if fill[cur] == 0:
            cur_t = np.float32(cur_t + np.float32(2 * COST_NEUTRAL))
            cur, over = over, cur  # the overflow buffer becomes the current one
        if start >= 0 and pot[start] < POT_HIGH:
            break
    return pot.reshape(H, W)


@njit(cache=True, nogil=True)
def _c_round(x):  # pragma: no cover - compiled
    """C's round(): halves away from zero (Python's round() takes them to even)."""
    return int(math.floor(x + 0.5)) if x >= 0 else -int(math.floor(-x + 0.5))


@njit(cache=True, nogil=True)
def _grad_cell(pot, gx, gy, n, W, ns):  # pragma: no cover - compiled
    """NavFn::gradCell: the normalised downhill gradient of cell n, cached in (gx, gy)."""
    if gx[n] + gy[n] > 0.0:
        return
    if n < W or n >= ns - W:  # NavFn: n > ns - nx, which at ns - nx reads past the grid
        return
    cv = pot[n]
    dx = np.float32(0.0)
    dy = np.float32(0.0)
    if cv >= POT_HIGH:
        if pot[n - 1] < POT_HIGH:
            dx = np.float32(-COST_OBS)
        elif pot[n + 1] < POT_HIGH:
            dx = np.float32(COST_OBS)
        if pot[n - W] < POT_HIGH:
            dy = np.float32(-COST_OBS)
        elif pot[n + W] < POT_HIGH:
            dy = np.float32(COST_OBS)
    else:
        if pot[n - 1] < POT_HIGH:
            dx += pot[n - 1] - cv
        if pot[n + 1] < POT_HIGH:
            dx += cv - pot[n + 1]
        if pot[n - W] < POT_HIGH:
            dy += pot[n - W] - cv
        if pot[n + W] < POT_HIGH:
            dy += cv - pot[n + W]
    norm = np.float32(math.hypot(dx, dy))
    if norm > 0:
        norm = np.float32(1.0 / norm)
        gx[n] = np.float32(norm * dx)
        gy[n] = np.float32(norm * dy)


@njit(cache=True, nogil=True)
def descend(pot2, gi, gj, si, sj, step):  # pragma: no cover - compiled
    """NavFn::calcPath from the goal cell (gi, gj) down ``pot2`` (H, W) float32 to the
    robot's cell (si, sj). Returns (P, 2) points (column, row) in cell units, goal first and
    the robot's cell last; (0, 2) when NavFn fails (out of bounds, unreached, zero gradient
    or out of steps)."""
    H, W = pot2.shape
    ns = H * W
    pot = pot2.reshape(ns)
    gx = np.zeros(ns, dtype=np.float32)
    gy = np.zeros(ns, dtype=np.float32)
    n_max = 4 * max(H, W)
    out = np.empty((n_max + 1, 2), dtype=np.float32)
    stc = gi * W + gj
    dx = np.float32(0.0)
    dy = np.float32(0.0)
    npath = 0
    for _ in range(n_max):
        near = min(max(stc + _c_round(dx) + W * _c_round(dy), 0), ns - 1)
        if pot[near] < COST_NEUTRAL:
            out[npath, 0], out[npath, 1] = sj, si
            return out[:npath + 1]
        if stc < W or stc >= ns - W:  # NavFn's test is stc > ns - nx; at ns - nx it would read past the grid
            return out[:0]
        out[npath, 0] = np.float32(stc % W + dx)
        out[npath, 1] = np.float32(stc // W + dy)
        npath += 1
        osc = npath > 2 and out[npath - 1, 0] == out[npath - 3, 0] and out[npath - 1, 1] == out[npath - 3, 1]
        unreached = False
        for a in (stc - W, stc, stc + W):
            for b in (a - 1, a, a + 1):
                if pot[b] >= POT_HIGH:
                    unreached = True
        if unreached or osc:
            if pot[stc] >= POT_HIGH:
                return out[:0]  # NavFn: int(POT_HIGH) overflows, nothing is lower, "no path"
            minc = stc
            minp = int(pot[stc])  # NavFn keeps the minimum as an int
            for a in (stc - W, stc, stc + W):
                for b in (a - 1, a, a + 1):
                    if b != stc and pot[b] < minp:
                        minp = int(pot[b])
                        minc = b
            stc = minc
            dx = np.float32(0.0)
            dy = np.float32(0.0)
            if pot[stc] >= POT_HIGH:
                return out[:0]
        else:
            for n in (stc, stc + 1, stc + W, stc + W + 1):
                _grad_cell(pot, gx, gy, n, W, ns)
            x1 = np.float32((1.0 - dx) * gx[stc] + dx * gx[stc + 1])
            x2 = np.float32((1.0 - dx) * gx[stc + W] + dx * gx[stc + W + 1])
            x = np.float32((1.0 - dy) * x1 + dy * x2)
            y1 = np.float32((1.0 - dx) * gy[stc] + dx * gy[stc + 1])
            y2 = np.float32((1.0 - dx) * gy[stc + W] + dx * gy[stc + W + 1])
            y = np.float32((1.0 - dy) * y1 + dy * y2)
            if x == 0.0 and y == 0.0:
                return out[:0]
            ss = np.float32(step / math.hypot(x, y))
            dx = np.float32(dx + x * ss)
            dy = np.float32(dy + y * ss)
            if dx > 1.0:
                stc += 1
                dx = np.float32(dx - 1.0)
            if dx < -1.0:
                stc -= 1
                dx = np.float32(dx + 1.0)
            if dy > 1.0:
                stc += W
                dy = np.float32(dy - 1.0)
            if dy < -1.0:
                stc -= W
                dy = np.float32(dy + 1.0)
    return out[:0]


class NavfnPlanner:
    """``plan(costmap, start (2,), goal (2,)) -> (M, 2) path`` [m] or None (no valid path):
    NavfnPlanner::makePlan."""

    def __init__(self, cfg: PlannerConfig):
        self.cfg = cfg

    @staticmethod
    def _to_map(costmap: GlobalCostmap, xy) -> tuple[int, int] | None:
        """NavfnPlanner::worldToMap: (row, col) by rounding, None off the grid."""
        if xy[0] < 0 or xy[1] < 0:
            return None
        j, i = int(math.floor(xy[0] / costmap.res + 0.5)), int(math.floor(xy[1] / costmap.res + 0.5))  # std::round
        return (i, j) if i < costmap.height and j < costmap.width else None

    def plan(self, costmap: GlobalCostmap, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        start, goal = np.asarray(start, float)[:2], np.asarray(goal, float)[:2]
        s, g = self._to_map(costmap, start), self._to_map(costmap, goal)
        if s is None:
            return None
        cost = traversal_cost(costmap.cost)
        cost[s] = COST_NEUTRAL  # clearRobotCell: the costmap cell is FREE_SPACE
        # an off-grid goal: the propagation runs to its end (no cell to stop at), then the tolerance
        gi, gj = g if g is not None else (-1, -1)
        pot = potential(cost, s[0], s[1], gi, gj, self.cfg.use_astar)
        best = goal if self._potential(costmap, pot, goal) < POT_HIGH else self._within_tolerance(costmap, pot, goal)
        if best is None:
            return None
        b = self._to_map(costmap, best)
        cells = descend(pot, b[0], b[1], s[0], s[1], PATH_STEP)
        if not len(cells):
            return None
        path = cells[::-1].astype(np.float64) * costmap.res  # robot -> goal, mapToWorld
        # smoothApproachToGoal: the goal replaces a last point farther from the one before it,
        # or one on the goal; else it is appended
        if len(path) >= 2 and (np.sum((path[-1] - path[-2]) ** 2) > np.sum((best - path[-2]) ** 2)
                               or np.sum((path[-1] - best) ** 2) < 1e-6):
            path[-1] = best
            return path
        return np.vstack((path, best))

    def _potential(self, costmap: GlobalCostmap, pot: np.ndarray, xy) -> float:
        """NavfnPlanner::getPointPotential."""
        c = self._to_map(costmap, xy)
        return float(pot[c]) if c is not None else math.inf

    def _within_tolerance(self, costmap: GlobalCostmap, pot: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """makePlan's tolerance: the reached point nearest the goal on the square of points
        ``resolution`` apart within ``tolerance`` of it (None if none)."""
        tol, res = self.cfg.tolerance, costmap.res
        best, best_d = None, math.inf
        y = goal[1] - tol
        while y <= goal[1] + tol:
            x = goal[0] - tol
            while x <= goal[0] + tol:
                if self._potential(costmap, pot, (x, y)) < POT_HIGH:
                    d = (x - goal[0]) ** 2 + (y - goal[1]) ** 2
                    if d < best_d:
                        best, best_d = np.array([x, y]), d
                x += res
            y += res
        return best
