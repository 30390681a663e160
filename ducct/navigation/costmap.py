"""Nav2's global costmap (nav2_costmap_2d): static layer + obstacle layer + inflation.

Cells are ``resolution`` m squares over the corridor, row i = y, column j = x (origin
at the map frame's origin). Costs are Nav2's uint8 values: 254 lethal, 253 inscribed,
252 exp(-cost_scaling_factor (d - inscribed_radius)) beyond it up to the inflation
radius, 0 free.

- static layer: the map's wall segments, rasterised as lethal cells;
- obstacle layer (one ``scan`` source): every update first clears the cells each beam
  passes through up to ``raytrace_max_range`` (the beam's end cell excluded), then marks
  the end cell of each beam that hit within ``obstacle_max_range``. Beams that report
  ``range_max`` (no hit) are dropped, as laser_geometry drops them before the obstacle
  layer sees the cloud: they neither mark nor clear. Marks persist until cleared;
- inflation layer: InflationLayer::computeCost of the Euclidean distance to the nearest
  lethal cell of the combined layers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import ndimage

from ducct.messages import CorridorMap, LaserScan

LETHAL = 254
INSCRIBED = 253


@dataclass
class CostmapConfig:
    """nav2_bringup nav2_params.yaml ``global_costmap`` (Jazzy): resolution [m],
    robot_radius [m] (the inscribed radius of a circular robot), inflation_radius [m],
    cost_scaling_factor [1/m], update_frequency [Hz], the scan source's
    obstacle_max_range and raytrace_max_range [m]."""

    resolution: float = 0.05  # global costmap cell size [m]
    robot_radius: float = 0.22  # the circular robot's radius, the inscribed radius of the inflation [m]
    inflation_radius: float = 0.7  # inflation layer: cost falls to 0 beyond this distance from a lethal cell [m]
    cost_scaling_factor: float = 3.0  # inflation layer: exp(-factor (d - inscribed)) [1/m]
    update_frequency: float = 1.0  # global costmap updates (scan into the obstacle layer, re-inflation) [Hz]
    obstacle_max_range: float = 2.5  # scan hits farther than this are not marked [m]
    raytrace_max_range: float = 3.0  # beams clear the cells they cross up to this range [m]

    def __post_init__(self):
        for key in ("resolution", "robot_radius", "inflation_radius", "cost_scaling_factor", "update_frequency",
                    "obstacle_max_range", "raytrace_max_range"):
            if not getattr(self, key) > 0:
                raise ValueError(f"navigator.costmap.{key} must be > 0, got {getattr(self, key)}")


def inflation_cost(dist_m: np.ndarray, inscribed_radius: float, cost_scaling_factor: float,
                   inflation_radius: float) -> np.ndarray:
    """InflationLayer::computeCost, vectorised: distance [m] to the nearest lethal cell -> uint8."""
    d = np.asarray(dist_m, dtype=float)
    factor = np.exp(-cost_scaling_factor * (d - inscribed_radius))
    # Nav2 inflates out to ceil(inflation_radius / resolution) cells: the cell exactly at the
    # radius is in, whatever the float rounding of cells x resolution
    cost = np.where(d <= inflation_radius + 1e-9, np.floor((INSCRIBED - 1) * factor), 0.0)
    cost = np.where(d <= inscribed_radius, INSCRIBED, cost)
    return np.where(d == 0, LETHAL, cost).astype(np.uint8)


class GlobalCostmap:
    """The layered global costmap of the corridor; ``cost`` (H, W) uint8 is the master grid."""

    def __init__(self, cfg: CostmapConfig, corridor: CorridorMap):
        self.cfg = cfg
        self.res = float(cfg.resolution)
        self.width = int(math.ceil(corridor.length / self.res - 1e-9))  # W columns (x)
        self.height = int(math.ceil(corridor.width / self.res - 1e-9))  # H rows (y)
        self.static = np.zeros((self.height, self.width), dtype=bool)
        for x0, y0, x1, y1 in np.asarray(corridor.walls, float):
            n = int(math.ceil(math.hypot(x1 - x0, y1 - y0) / (0.5 * self.res))) + 1
            s = np.linspace(0.0, 1.0, n)
            self.static[self.cells(np.stack((x0 + s * (x1 - x0), y0 + s * (y1 - y0)), axis=1))] = True
        self.obstacle = np.zeros_like(self.static)
        # the static layer inflated once; each mark stamps the inflated cost of one lethal
        # cell (computeCost falls with distance, so the max of the stamps is the cost of the
        # nearest lethal cell, as Nav2's inflation computes it)
        self.static_cost = self._inflation(ndimage.distance_transform_edt(~self.static) * self.res)
        r = int(math.ceil(cfg.inflation_radius / self.res))
        di, dj = np.mgrid[-r:r + 1, -r:r + 1]
        self._kernel = self._inflation(np.hypot(di, dj) * self.res)  # (2r + 1, 2r + 1) uint8
        self.cost = np.zeros(self.static.shape, dtype=np.uint8)
        self.inflate()

    def cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) map-frame points -> (rows, cols) of their cells, clipped to the grid."""
        j = np.clip(np.floor(xy[:, 0] / self.res).astype(int), 0, self.width - 1)
        i = np.clip(np.floor(xy[:, 1] / self.res).astype(int), 0, self.height - 1)
        return i, j

    def centre(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Cell indices -> (N, 2) map-frame cell centres."""
        return np.stack(((np.asarray(j) + 0.5) * self.res, (np.asarray(i) + 0.5) * self.res), axis=1)

    def update(self, pose: np.ndarray, scan: LaserScan | None) -> None:
        """One costmap update: the scan taken at ``pose`` (3,) (the belief: the sensor at the
        robot centre) into the obstacle layer, then the master grid re-inflated."""
        if scan is not None:
            self._raytrace(np.asarray(pose, float), scan)
        self.inflate()

    def _raytrace(self, pose: np.ndarray, scan: LaserScan) -> None:
        r = np.asarray(scan.ranges, float)
        keep = (r < scan.range_max) & (r >= scan.range_min)  # laser_geometry drops the rest
        r, a = r[keep], np.asarray(scan.angles, float)[keep] + pose[2]
        if not len(r):
            return
        ux, uy = np.cos(a), np.sin(a)
        # clearing: the cells along each beam up to min(range, raytrace_max_range), end cell excluded
        reach = np.minimum(r, self.cfg.raytrace_max_range)
        s = np.arange(0.0, self.cfg.raytrace_max_range, 0.5 * self.res)  # (S,) half-cell steps
        pts = np.stack((pose[0] + s[None, :] * ux[:, None], pose[1] + s[None, :] * uy[:, None]), axis=-1)  # (B, S, 2)
        ends = np.stack((pose[0] + r * ux, pose[1] + r * uy), axis=1)  # (B, 2)
        ei, ej = self.cells(ends)
        ci, cj = self.cells(pts.reshape(-1, 2))
        ci, cj = ci.reshape(len(r), -1), cj.reshape(len(r), -1)
        along = (s[None, :] < reach[:, None]) & ~((ci == ei[:, None]) & (cj == ej[:, None]))
        self.obstacle[ci[along], cj[along]] = False
        mark = r < self.cfg.obstacle_max_range
        self.obstacle[ei[mark], ej[mark]] = True

    def clear(self) -> None:
        """ClearEntireCostmap: the obstacle layer forgets every mark (the static layer stays)."""
        self.obstacle[:] = False
        self.inflate()

    def _inflation(self, dist_m: np.ndarray) -> np.ndarray:
        return inflation_cost(dist_m, self.cfg.robot_radius, self.cfg.cost_scaling_factor, self.cfg.inflation_radius)

    def inflate(self) -> None:
        """The master grid: each cell's cost from its nearest lethal cell of either layer."""
        self.cost = self.static_cost.copy()
        _stamp_max(self.cost, self.obstacle, self._kernel)


@njit(cache=True, nogil=True)
def _stamp_max(cost, marks, kernel):  # pragma: no cover - compiled
    """cost = max(cost, kernel centred on every marked cell), in place (clipped at the edges)."""
    H, W = cost.shape
    r = kernel.shape[0] // 2
    for i in range(H):
        for j in range(W):
            if not marks[i, j]:
                continue
            for a in range(max(i - r, 0), min(i + r + 1, H)):
                for b in range(max(j - r, 0), min(j + r + 1, W)):
                    v = kernel[a - i + r, b - j + r]
                    if v > cost[a, b]:
                        cost[a, b] = v
