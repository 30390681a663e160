"""Nav2-style navigation critics: goal, prefer forward, constraint, and the costmap cost
with an inflation layer (the path critics are in ``critics.path``).

Each returns its weighted cost per rollout, (K,); each declares its parameters once, typed,
in a ``CriticParams`` dataclass with Nav2's defaults.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import torch
from numba import njit

from ducct.planning.critics.base import Critic, CriticParams, RolloutBatch, register
from ducct.planning.kernels import cpu_pass, kernel, pad_rows, relu32, tmax, tmin


@dataclass
class GoalParams(CriticParams):
    """Nav2 GoalCritic's defaults."""

    weight: float = 5.0
    threshold_to_consider: float = 1.4


@register
class GoalCritic(Critic):
    """Mean distance of the rollout to the goal, active within ``threshold_to_consider`` m
    (Nav2 GoalCritic)."""

    name = "goal"
    Params = GoalParams

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        if torch.linalg.norm(batch.states[0, 0, :2] - batch.goal) > self.p.threshold_to_consider:
            return torch.zeros(batch.K, device=batch.states.device)
        return self.weight * torch.linalg.norm(batch.states[:, 1:, :2] - batch.goal, dim=-1).mean(dim=1)


@dataclass
class PreferForwardParams(CriticParams):
    weight: float = 5.0


@dataclass
class ConstraintParams(CriticParams):
    """The limits it measures against (conf: interpolated from controller.mppi)."""

    weight: float = 4.0
    v_max: float = 1.0
    v_min: float = -0.3
    w_max: float = 1.8


@dataclass
class CostmapParams(CriticParams):
    """See CostmapCritic; radii [m]. conf/controller/vanilla.yaml takes inscribed_radius
    and obstacle_radius from controller.risk.l_robot / l_person (lethal at 0.8 m)."""

    weight: float = 3.81
    include_pedestrians: bool = True
    inflation_radius: float = 0.7
    cost_scaling: float = 3.0
    inscribed_radius: float = 0.3
    obstacle_radius: float = 0.5
    collision_cost: float = 1.0e4


@register
class PreferForwardCritic(Critic):
    """Penalise reversing: sum_t max(-v_t, 0) dt."""

    name = "prefer_forward"
    Params = PreferForwardParams

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        return self.weight * torch.relu(-batch.controls[..., 0]).sum(dim=1) * batch.dt


@register
class ConstraintCritic(Critic):
    """Penalise sampled (pre-clamp) controls beyond the limits: sum_t overshoot * dt.

    The executed sequences are clamped; this keeps the distribution from leaning on the
    clamp (Nav2 ConstraintCritic). Params: v_max, v_min, w_max.
    """

    name = "constraint"
    Params = ConstraintParams

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        return self.weight * overshoot(batch.nominal, batch.noise, self.p).sum(dim=1) * batch.dt


def overshoot(nominal: torch.Tensor, noise: torch.Tensor, p: ConstraintParams) -> torch.Tensor:
    """(K, T) relu(v - v_max) + relu(v_min - v) + relu(|w| - w_max) of the sampled controls
    nominal (T, 2) + noise (K, T, 2). On a CPU in float32 one compiled pass
    (``_overshoot_cpu``: the same float32 operations, torch's relu keeping NaN and -0),
    identical results; elsewhere torch ops."""
    if cpu_pass(noise):
        out = noise.new_empty(noise.shape[:2])
        lim = np.array((p.v_max, p.v_min, p.w_max), dtype=np.float32)  # as torch rounds Python scalar operands
        _overshoot_cpu(nominal.detach().to(noise).contiguous().numpy(), noise.detach().contiguous().numpy(), lim,
                       out.numpy())
        return out
    raw = nominal[None] + noise
    v, w = raw[..., 0], raw[..., 1]
    return torch.relu(v - p.v_max) + torch.relu(p.v_min - v) + torch.relu(w.abs() - p.w_max)


@njit(cache=True, nogil=True)
def _overshoot_cpu(nominal, noise, lim, out):  # pragma: no cover - compiled
    """``overshoot`` on float32 arrays nominal (T, 2), noise (K, T, 2), lim (v_max, v_min,
    w_max) into out (K, T)."""
    v_max, v_min, w_max = lim[0], lim[1], lim[2]
    for k in range(noise.shape[0]):
        for t in range(noise.shape[1]):
            v = nominal[t, 0] + noise[k, t, 0]
            w = nominal[t, 1] + noise[k, t, 1]
            out[k, t] = relu32(v - v_max) + relu32(v_min - v) + relu32(abs(w) - w_max)


@register
class CostmapCritic(Critic):
    """Nav2 CostCritic over an analytic costmap of the walls and the current detections.

    A costmap cell's value follows Nav2's inflation layer: 254 (lethal/inscribed) when
    the robot centre is within ``inscribed_radius`` of an obstacle surface, else
    252 * exp(-cost_scaling * (d - inscribed_radius)) out to ``inflation_radius``,
    else 0; d is the distance from the robot centre to the nearest obstacle surface
    (walls, and pedestrians as disks of ``obstacle_radius`` around their *current*
    detected centres when ``include_pedestrians``). Evaluated exactly at each rollout
    point instead of on a rasterised grid. A rollout touching a lethal cell costs
    ``collision_cost``; otherwise weight * mean_t(cost/254).
    """

    name = "costmap"
    Params = CostmapParams
    walls: torch.Tensor | None = None  # (W, 4) segments

    def _wall_constants(self) -> list[tuple[float, float, float, float, float]]:
        """(a_x, a_y, d_x, d_y, 1 / |d|^2) per wall segment a -> a + d, cached."""
        if getattr(self, "_walls_key", None) is not self.walls:
            w = self.walls.detach().cpu().double().tolist()
            self._walls_const = [(x0, y0, x1 - x0, y1 - y0, 1.0 / max((x1 - x0) ** 2 + (y1 - y0) ** 2, 1e-12))
                                 for x0, y0, x1, y1 in w]
            self._walls_key = self.walls
        return self._walls_const

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        p = self.p
        obstacles = batch.inp.obstacles_now.detach() if p.include_pedestrians else batch.inp.obstacles_now[:0]
        if self.compile:  # few distinct shapes for the compiled kernel: far-away padding rows
            obstacles = pad_rows(obstacles.reshape(-1, 2), 8, PAD_FAR)
        cost, collide = costmap_cost(batch.states[:, 1:, :2], self._wall_constants(), obstacles, p.obstacle_radius,
                                     p.inscribed_radius, p.inflation_radius, p.cost_scaling, self.weight,
                                     p.collision_cost, compiled=self.compile)
        batch.collide = collide if batch.collide is None else batch.collide | collide
        batch.failed = batch.failed or bool(collide.all())
        return cost


PAD_FAR = 1.0e4  # [m] where padding obstacle rows sit: never the nearest surface


def obstacle_distance(points: torch.Tensor, walls: list[tuple[float, float, float, float, float]],
                      obstacles: torch.Tensor, obstacle_radius: float, reach: float = math.inf) -> torch.Tensor:
    """points (K, T, 2); walls [(a_x, a_y, d_x, d_y, 1 / |d|^2)] per segment a -> a + d;
    obstacles (N, 2) disk centres (N may be 0) -> (K, T) distance to the nearest surface.
    A caller that only reads distances up to ``reach`` (the costmap: its inflation radius)
    may let the CPU pass skip the obstacles whose surface is farther than that from the
    points' bounding box: every distance up to ``reach`` stays exact, larger ones may grow.

    One wall segment (and one obstacle) at a time on (K, T) component tensors: eagerly on
    a CPU several times faster than broadcasting to (K, T, W, 2) and reducing over the
    small W axis (per-op overhead dominates), and compiled one fused loop. Exact squared
    distances (torch.cdist's matrix-product mode is off by millimetres at these
    coordinates). Eagerly on a CPU in float32 the squared distances come from one compiled
    pass (``_squared_distances_cpu``: the same float32 operations in the same order, no
    (K, T) temporaries per segment); the square roots stay torch's (not the correctly
    rounded ones), so the results are identical."""
    if cpu_pass(points):
        obstacles = obstacles.detach().to(points).reshape(-1, 2)
        d2 = points.new_empty(points.shape[:-1])
        dp2 = points.new_empty(points.shape[:-1] if obstacles.shape[0] else (0, 0))
        skip2 = (reach + obstacle_radius + _REACH_MARGIN) ** 2  # float64: inf when reach is
        _squared_distances_cpu(points.detach().numpy(), _wall_array(tuple(walls)), obstacles.numpy(), skip2,
                               d2.numpy(), dp2.numpy())
        dist = d2.sqrt_()
        return torch.minimum(dist, dp2.sqrt_() - obstacle_radius) if obstacles.shape[0] else dist
    return _obstacle_distance_torch(points, walls, obstacles, obstacle_radius)


def _obstacle_distance_torch(points, walls, obstacles, obstacle_radius) -> torch.Tensor:
    px, py = points[..., 0], points[..., 1]
    d2 = None
    for ax, ay, dx, dy, inv in walls:
        rx, ry = px - ax, py - ay
        s = ((rx * dx + ry * dy) * inv).clamp_(0.0, 1.0)
        ex, ey = rx - s * dx, ry - s * dy
        dd = ex * ex + ey * ey
        d2 = dd if d2 is None else torch.minimum(d2, dd)
    dist = d2.sqrt_()
    if obstacles.shape[0] > 0:
        dp2 = None
        for i in range(obstacles.shape[0]):
            dx, dy = px - obstacles[i, 0], py - obstacles[i, 1]
            dd = dx * dx + dy * dy
            dp2 = dd if dp2 is None else torch.minimum(dp2, dd)
        dist = torch.minimum(dist, dp2.sqrt_() - obstacle_radius)
    return dist


@functools.lru_cache(maxsize=16)
def _wall_array(walls: tuple) -> np.ndarray:
    """The wall constants as a read-only float32 (W, 5) array: each rounded as torch rounds
    a Python scalar operand of a float32 tensor op."""
    a = np.array(walls, dtype=np.float32).reshape(-1, 5)
    a.flags.writeable = False
    return a


_REACH_MARGIN = 0.01  # [m] beyond float32 rounding of the distances near ``reach``


@njit(cache=True, nogil=True)
def _squared_distances_cpu(p, walls, obs, skip2, d2, dp2):  # pragma: no cover - compiled
    """Squared distances of the points p (K, T, 2) (float32, any strides) to the nearest
    wall segment (walls (W, 5)) into d2 (K, T), and to the nearest obstacle centre
    (obs (N, 2)) into dp2 (K, T) when N > 0, leaving out the obstacles whose squared
    distance to the points' bounding box exceeds skip2 (float64; NaN points are not in the
    box, an infinite one stretches it). The coordinates are first copied to contiguous
    rows, so that the loops over the points (innermost) vectorise."""
    zero, one, inf = np.float32(0.0), np.float32(1.0), np.float32(np.inf)
    K, T = p.shape[0], p.shape[1]
    n = K * T
    px, py = np.empty(n, np.float32), np.empty(n, np.float32)
    lo_x, lo_y, hi_x, hi_y = np.inf, np.inf, -np.inf, -np.inf
    for k in range(K):
        for t in range(T):
            x, y = p[k, t, 0], p[k, t, 1]
            px[k * T + t], py[k * T + t] = x, y
            lo_x, hi_x = min(lo_x, x) if x == x else lo_x, max(hi_x, x) if x == x else hi_x
            lo_y, hi_y = min(lo_y, y) if y == y else lo_y, max(hi_y, y) if y == y else hi_y
    m = d2.reshape(n)
    m[:] = inf
    for w in range(walls.shape[0]):
        ax, ay, dx, dy, inv = walls[w, 0], walls[w, 1], walls[w, 2], walls[w, 3], walls[w, 4]
        for i in range(n):
            rx, ry = px[i] - ax, py[i] - ay
            s = tmin(tmax((rx * dx + ry * dy) * inv, zero), one)
            ex, ey = rx - s * dx, ry - s * dy
            m[i] = tmin(m[i], ex * ex + ey * ey)
    if obs.shape[0] > 0:
        m = dp2.reshape(n)
        m[:] = inf
        for j in range(obs.shape[0]):
            ox, oy = obs[j, 0], obs[j, 1]
            gx = max(max(lo_x - np.float64(ox), np.float64(ox) - hi_x), 0.0)
            gy = max(max(lo_y - np.float64(oy), np.float64(oy) - hi_y), 0.0)
            if gx * gx + gy * gy > skip2:  # no point within reach of this obstacle's surface
                continue
            for i in range(n):
                ex, ey = px[i] - ox, py[i] - oy
                m[i] = tmin(m[i], ex * ex + ey * ey)


def cell_cost(dist: torch.Tensor, inscribed: float, inflation: float, scaling: float) -> torch.Tensor:
    """Nav2's inflation layer at distance dist: 254 within ``inscribed``, 252 exp(-scaling
    (d - inscribed)) out to ``inflation``, else 0."""
    inflated = 252.0 * torch.exp(-scaling * (dist - inscribed))
    return torch.where(dist <= inscribed, torch.full_like(dist, 254.0),
                       torch.where(dist <= inflation, inflated, torch.zeros_like(dist)))


def cell_cost_and_collide(dist: torch.Tensor, inscribed: float, inflation: float,
                          scaling: float) -> tuple[torch.Tensor, torch.Tensor]:
    """(``cell_cost`` (K, T), collide (K,) bool: a lethal cell on the rollout). Eagerly on
    a CPU in float32 torch takes the exponentials and one compiled pass
    (``_select_cells_cpu``) the two selections and the any-reduction, which torch's
    where / comparison / bool kernels run several times slower than the arithmetic; a
    selection copies values, so the results are identical."""
    if cpu_pass(dist):
        inflated = (252.0 * torch.exp(-scaling * (dist - inscribed))).contiguous()
        c = torch.empty_like(inflated)
        collide = torch.empty(dist.shape[0], dtype=torch.bool, device=dist.device)
        _select_cells_cpu(dist.detach().contiguous().numpy(), inflated.numpy(), np.float32(inscribed),
                          np.float32(inflation), c.numpy(), collide.numpy())
        return c, collide
    c = cell_cost(dist, inscribed, inflation, scaling)
    return c, (c >= 254.0).any(dim=1)


@njit(cache=True, nogil=True)
def _select_cells_cpu(dist, inflated, inscribed, inflation, c, collide):  # pragma: no cover - compiled
    """``cell_cost``'s selections (254 within inscribed, inflated out to inflation, else 0:
    a NaN distance is neither, so 0) into c (K, T), and collide (K,) = any(c >= 254)."""
    lethal, zero = np.float32(254.0), np.float32(0.0)
    for k in range(dist.shape[0]):
        hit = False
        for t in range(dist.shape[1]):
            d = dist[k, t]
            v = lethal if d <= inscribed else (inflated[k, t] if d <= inflation else zero)
            c[k, t] = v
            hit = hit or v >= lethal
        collide[k] = hit


@kernel
def costmap_cost(points: torch.Tensor, walls: list, obstacles: torch.Tensor, obstacle_radius: float,
                 inscribed: float, inflation: float, scaling: float, weight: float,
                 collision_cost: float) -> tuple[torch.Tensor, torch.Tensor]:
    """-> (cost (K,), collide (K,) bool): weight * mean_t(cell cost / 254), or
    ``collision_cost`` for a rollout touching a lethal cell."""
    # the cell costs read distances up to the inflation radius only (0 beyond)
    c, collide = cell_cost_and_collide(obstacle_distance(points, walls, obstacles, obstacle_radius, reach=inflation),
                                       inscribed, inflation, scaling)
    cost = weight * (c / 254.0).mean(dim=1)
    return torch.where(collide, torch.full_like(cost, collision_cost), cost), collide
