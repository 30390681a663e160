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
class ConstraintParams(CriticParams):
    """The limits it measures against (conf: interpolated from controller.mppi)."""

    weight: float = 4.0
    v_max: float = 1.0
    v_min: float = -0.3


@dataclass
class CostmapParams(CriticParams):
    """See CostmapCritic; lengths [m]. The defaults are nav2_bringup's (Jazzy
    ``nav2_params.yaml``: CostCritic, ``local_costmap``); conf/controller/vanilla.yaml takes
    ``obstacle_radius`` from ``world.ped_radius`` (the body the lidar sees)."""

    weight: float = 3.81
    include_pedestrians: bool = True
    inflation_radius: float = 0.7
    cost_scaling: float = 3.0
    inscribed_radius: float = 0.22        # local_costmap robot_radius
    obstacle_radius: float = 0.25         # pedestrian body radius: the surface the lidar hits
    obstacle_max_range: float = 2.5       # voxel layer: hits farther from the sensor are not marked
    collision_cost: float = 1.0e6
    critical_cost: float = 300.0
    near_collision_cost: int = 253
    near_goal_distance: float = 1.0
    trajectory_point_step: int = 2
    window_size: float = 3.0              # rolling window width = height
    track_unknown_space: bool = False     # False: a point outside the window (255) is a collision

    def __post_init__(self):
        if self.trajectory_point_step < 1:
            raise ValueError(f"controller.critics.costmap.trajectory_point_step must be >= 1, "
                             f"got {self.trajectory_point_step}")
        if not self.window_size > 0:
            raise ValueError(f"controller.critics.costmap.window_size must be > 0, got {self.window_size}")


@dataclass
class PreferForwardParams(CriticParams):
    """Nav2 PreferForwardCritic (nav2_bringup)."""

    weight: float = 5.0
    threshold_to_consider: float = 0.5


@dataclass
class GoalAngleParams(CriticParams):
    """Nav2 GoalAngleCritic (nav2_bringup)."""

    weight: float = 3.0
    threshold_to_consider: float = 0.5


@register
class GoalAngleCritic(Critic):
    """Nav2 GoalAngleCritic: weight * mean_t |shortest angle from the rollout's yaw to the
    goal yaw|, t = 1..T, active within ``threshold_to_consider`` m of the goal (Nav2:
    robot-goal distance < threshold; the goal yaw is the plan's last pose's,
    ``RolloutBatch.goal_yaw``)."""

    name = "goal_angle"
    Params = GoalAngleParams

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        if batch.goal_yaw is None or not _near(batch, self.p.threshold_to_consider):
            return torch.zeros(batch.K, device=batch.states.device)
        err = torch.remainder(batch.states[:, 1:, 2] - batch.goal_yaw + math.pi, 2.0 * math.pi) - math.pi
        return self.weight * err.abs().mean(dim=1)


def _near(batch: RolloutBatch, tolerance: float) -> bool:
    """Nav2's withinPositionGoalTolerance: robot-goal distance < tolerance."""
    return bool(torch.linalg.norm(batch.states[0, 0, :2] - batch.goal) < tolerance)


@register
class PreferForwardCritic(Critic):
    """Penalise reversing: weight * sum_t max(-v_t, 0) dt; off within
    ``threshold_to_consider`` m of the goal (Nav2 PreferForwardCritic)."""

    name = "prefer_forward"
    Params = PreferForwardParams

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        if _near(batch, self.p.threshold_to_consider):
            return torch.zeros(batch.K, device=batch.states.device)
        return self.weight * torch.relu(-batch.controls[..., 0]).sum(dim=1) * batch.dt


@register
class ConstraintCritic(Critic):
    """Nav2's ConstraintCritic for a differential drive: weight * sum_t (relu(v_t - v_max) +
    relu(v_min - v_t)) dt over the sampled linear velocities. The samples are bounded by
    the acceleration limits only (``Mppi.sample``), so this cost is what keeps them near
    [v_min, v_max]; Nav2's diff-drive branch does not look at omega."""

    name = "constraint"
    Params = ConstraintParams

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        return self.weight * overshoot(batch.controls, self.p).sum(dim=1) * batch.dt


def overshoot(controls: torch.Tensor, p: ConstraintParams) -> torch.Tensor:
    """(K, T) relu(v - v_max) + relu(v_min - v) of the sampled controls (K, T, 2). On a
    CPU in float32 one compiled pass (``_overshoot_cpu``: the same float32 operations,
    torch's relu keeping NaN and -0), identical results; elsewhere torch ops."""
    if cpu_pass(controls):
        out = controls.new_empty(controls.shape[:2])
        lim = np.array((p.v_max, p.v_min), dtype=np.float32)  # as torch rounds Python scalar operands
        _overshoot_cpu(controls.detach().contiguous().numpy(), lim, out.numpy())
        return out
    v = controls[..., 0]
    return torch.relu(v - p.v_max) + torch.relu(p.v_min - v)


@njit(cache=True, nogil=True)
def _overshoot_cpu(controls, lim, out):  # pragma: no cover - compiled
    """``overshoot`` on float32 arrays controls (K, T, 2), lim (v_max, v_min) into out (K, T)."""
    v_max, v_min = lim[0], lim[1]
    for k in range(controls.shape[0]):
        for t in range(controls.shape[1]):
            v = controls[k, t, 0]
            out[k, t] = relu32(v - v_max) + relu32(v_min - v)


@register
class CostmapCritic(Critic):
    """Nav2 CostCritic (circular robot, ``consider_footprint: false``) over an analytic local
    costmap: the walls and the pedestrians' bodies as the lidar sees them.

    A pedestrian is marked as its body surface: a disk of ``obstacle_radius`` (the physical
    body radius) around its current detected centre, when that surface is within
    ``obstacle_max_range`` of the robot (the voxel layer's marking range). A point's cell
    cost follows Nav2's inflation layer from its distance d to the nearest surface: 253
    (inscribed) for d <= ``inscribed_radius``, floor(252 exp(-cost_scaling (d -
    inscribed_radius))) out to ``inflation_radius``, else 0; a point outside the rolling
    window (``window_size`` square centred on the robot) is 255 (no information). Every
    ``trajectory_point_step``-th rollout point, states[:, 1::step] (Nav2's trajectory
    columns 0, step, ...), floor(T / step) of them, is checked: 253 and, unless
    ``track_unknown_space``, 255 are a collision (the rollout costs ``collision_cost``), a
    cost >= ``near_collision_cost`` adds ``critical_cost``, any other adds itself (nothing
    within ``near_goal_distance`` of the goal). The sum is scaled by weight / 254 / n_points.
    Evaluated exactly at each point instead of on a rasterised 0.05 m grid.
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
        robot = batch.states[0, 0, :2]
        obstacles = batch.inp.obstacles_now.detach().reshape(-1, 2)
        if not p.include_pedestrians:
            obstacles = obstacles[:0]
        elif obstacles.shape[0] and math.isfinite(p.obstacle_max_range):
            obstacles = obstacles[torch.linalg.norm(obstacles - robot, dim=-1) - p.obstacle_radius
                                  <= p.obstacle_max_range]
        if self.compile:  # few distinct shapes for the compiled kernel: far-away padding rows
            obstacles = pad_rows(obstacles, 8, PAD_FAR)
        step = p.trajectory_point_step
        n = batch.T // step
        half = 0.5 * p.window_size  # the rolling window around the robot: (x_lo, y_lo, x_hi, y_hi)
        window = torch.cat((robot - half, robot + half)).detach()
        cost, collide = costmap_cost(batch.states[:, 1:1 + step * n:step, :2], self._wall_constants(), obstacles,
                                     p.obstacle_radius, p.inscribed_radius, p.inflation_radius, p.cost_scaling,
                                     window, p.track_unknown_space, p.weight / 254.0 / max(n, 1), p.collision_cost,
                                     p.critical_cost, float(p.near_collision_cost),
                                     _near(batch, p.near_goal_distance), compiled=self.compile)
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


INSCRIBED, NO_INFORMATION = 253.0, 255.0  # nav2_costmap_2d cost_values.hpp


def cell_cost(dist: torch.Tensor, points: torch.Tensor, inscribed: float, inflation: float, scaling: float,
              window: torch.Tensor) -> torch.Tensor:
    """Nav2's local costmap at the points (K, S, 2), dist (K, S) from each to the nearest
    surface: 253 within ``inscribed``, floor(252 exp(-scaling (d - inscribed))) out to
    ``inflation``, else 0 (a NaN distance: 0); 255 outside the window (4,) = (x_lo, y_lo,
    x_hi, y_hi) (a point is inside when lo <= x < hi, as Costmap2D::worldToMap). (K, S)."""
    inflated = torch.floor(252.0 * torch.exp(-scaling * (dist - inscribed)))
    c = torch.where(dist <= inscribed, torch.full_like(dist, INSCRIBED),
                    torch.where(dist <= inflation, inflated, torch.zeros_like(dist)))
    x, y = points[..., 0], points[..., 1]
    inside = (x >= window[0]) & (y >= window[1]) & (x < window[2]) & (y < window[3])
    return torch.where(inside, c, torch.full_like(c, NO_INFORMATION))


def point_costs(dist: torch.Tensor, points: torch.Tensor, inscribed: float, inflation: float, scaling: float,
                window: torch.Tensor, track_unknown: bool, critical_cost: float,
                near_collision_cost: float, near_goal: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """CostCritic's per-point terms from the cell costs: (added (K, S): critical_cost where
    cost >= near_collision_cost, else the cost, 0 when near_goal; collide (K,) bool: a 253,
    or a 255 unless track_unknown). Eagerly on a CPU in float32 torch takes the
    exponentials and one compiled pass (``_point_costs_cpu``) the selections and the
    any-reduction, which torch's where / comparison / bool kernels run several times slower
    than the arithmetic; a selection copies values, so the results are identical."""
    if cpu_pass(dist):
        inflated = torch.floor(252.0 * torch.exp(-scaling * (dist - inscribed))).contiguous()
        added = torch.empty_like(inflated)
        collide = torch.empty(dist.shape[0], dtype=torch.bool, device=dist.device)
        f32 = np.float32
        _point_costs_cpu(dist.detach().contiguous().numpy(), points.detach().numpy(), inflated.numpy(),
                         f32(inscribed), f32(inflation), window.detach().to(dist).contiguous().numpy(), bool(track_unknown),
                         f32(critical_cost), f32(near_collision_cost), bool(near_goal), added.numpy(),
                         collide.numpy())
        return added, collide
    c = cell_cost(dist, points, inscribed, inflation, scaling, window)
    hit = (c == INSCRIBED) | ((c == NO_INFORMATION) if not track_unknown else torch.zeros_like(c, dtype=torch.bool))
    added = torch.where(c >= near_collision_cost, torch.full_like(c, critical_cost),
                        torch.zeros_like(c) if near_goal else c)
    return added, hit.any(dim=1)


@njit(cache=True, nogil=True)
def _point_costs_cpu(dist, points, inflated, inscribed, inflation, window, track_unknown, critical, near_collision,
                     near_goal, added, collide):  # pragma: no cover - compiled
    """``point_costs``' selections into added (K, S) and collide (K,): the cell cost
    (``cell_cost``: 253 within inscribed, inflated out to inflation, else 0, a NaN distance
    0; 255 outside the window), then critical / itself / 0."""
    lethal, unknown, zero = np.float32(253.0), np.float32(255.0), np.float32(0.0)
    x_lo, y_lo, x_hi, y_hi = window[0], window[1], window[2], window[3]
    for k in range(dist.shape[0]):
        hit = False
        for t in range(dist.shape[1]):
            x, y = points[k, t, 0], points[k, t, 1]
            if x >= x_lo and y >= y_lo and x < x_hi and y < y_hi:
                d = dist[k, t]
                c = lethal if d <= inscribed else (inflated[k, t] if d <= inflation else zero)
            else:
                c = unknown
            hit = hit or c == lethal or (c == unknown and not track_unknown)
            added[k, t] = critical if c >= near_collision else (zero if near_goal else c)
        collide[k] = hit


@kernel
def costmap_cost(points: torch.Tensor, walls: list, obstacles: torch.Tensor, obstacle_radius: float,
                 inscribed: float, inflation: float, scaling: float, window: torch.Tensor, track_unknown: bool,
                 scale: float, collision_cost: float, critical_cost: float, near_collision_cost: float,
                 near_goal: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """Nav2 CostCritic on the checked points (K, S, 2) -> (cost (K,), collide (K,) bool):
    scale * (collision_cost if the rollout collides, else the sum of its points' terms);
    ``scale`` = weight / 254 / S (Nav2 normalises the weight by 254 and the number of points)."""
    # the cell costs read distances up to the inflation radius only (0 beyond)
    added, collide = point_costs(obstacle_distance(points, walls, obstacles, obstacle_radius, reach=inflation),
                                 points, inscribed, inflation, scaling, window, track_unknown, critical_cost,
                                 near_collision_cost, near_goal)
    total = torch.where(collide, torch.full_like(collide, collision_cost, dtype=added.dtype), added.sum(dim=1))
    return scale * total, collide
