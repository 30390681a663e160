"""Nav2-style navigation critics: goal, path follow, path align, prefer forward,
constraint, and the costmap cost with an inflation layer.

Each returns its weighted cost per rollout, (K,). The global path is a polyline the
controller is given once (the corridor centre line from start to goal).
"""

from __future__ import annotations

import math

import torch

from ducct.planning.critics.base import Critic, RolloutBatch, register


def _segments(path: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Path (P, 2) -> starts (S, 2), directions (S, 2), lengths (S,)."""
    a, b = path[:-1], path[1:]
    d = b - a
    return a, d, torch.linalg.norm(d, dim=-1).clamp_min(1e-9)


def distance_to_path(points: torch.Tensor, path: torch.Tensor) -> torch.Tensor:
    """Euclidean distance of points (..., 2) to the polyline path (P, 2). (...)."""
    a, d, n = _segments(path)
    rel = points[..., None, :] - a  # (..., S, 2)
    s = ((rel * d).sum(-1) / n**2).clamp(0.0, 1.0)
    nearest = a + s[..., None] * d
    return torch.linalg.norm(points[..., None, :] - nearest, dim=-1).min(dim=-1).values


def arclength_on_path(points: torch.Tensor, path: torch.Tensor) -> torch.Tensor:
    """Arc length of the projection of points (..., 2) onto the path. (...)."""
    a, d, n = _segments(path)
    cum = torch.cat((torch.zeros(1, device=path.device, dtype=path.dtype), torch.cumsum(n, 0)[:-1]))
    rel = points[..., None, :] - a
    s = ((rel * d).sum(-1) / n**2).clamp(0.0, 1.0)
    dist = torch.linalg.norm(rel - s[..., None] * d, dim=-1)
    idx = dist.argmin(dim=-1, keepdim=True)
    return torch.gather(cum + s * n, -1, idx).squeeze(-1)


def point_at_arclength(path: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """Points of the path (P, 2) at arc lengths s (...), clamped to the ends. (..., 2)."""
    a, d, n = _segments(path)
    cum = torch.cat((torch.zeros(1, device=path.device, dtype=path.dtype), torch.cumsum(n, 0)))
    s = s.clamp(0.0, float(cum[-1]))
    i = torch.searchsorted(cum[1:-1].contiguous(), s.reshape(-1).contiguous()).reshape(s.shape)
    return a[i] + ((s - cum[i]) / n[i])[..., None] * d[i]


class _PathCritic(Critic):
    """Critics that need the global path; inactive inside the goal critic's radius."""

    path: torch.Tensor | None = None
    goal_radius: float = 1.4

    def near_goal(self, batch: RolloutBatch) -> bool:
        return bool(torch.linalg.norm(batch.states[0, 0, :2] - batch.goal) < self.goal_radius)


@register
class GoalCritic(Critic):
    """Mean distance of the rollout to the goal, active within ``threshold`` m (Nav2 GoalCritic)."""

    name = "goal"

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        threshold = float(self.params.get("threshold", 1.4))
        if torch.linalg.norm(batch.states[0, 0, :2] - batch.goal) > threshold:
            return torch.zeros(batch.K, device=batch.states.device)
        return self.weight * torch.linalg.norm(batch.states[:, 1:, :2] - batch.goal, dim=-1).mean(dim=1)


@register
class PathFollowCritic(_PathCritic):
    """Distance of the rollout's end to the path point ``lookahead`` m ahead of the robot."""

    name = "path_follow"

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        if self.near_goal(batch):
            return torch.zeros(batch.K, device=batch.states.device)
        lookahead = float(self.params.get("lookahead", 2.5))
        s0 = arclength_on_path(batch.states[0, 0, :2], self.path)
        target = point_at_arclength(self.path, s0 + lookahead)
        return self.weight * torch.linalg.norm(batch.states[:, -1, :2] - target, dim=-1)


def path_occupancy_ratio(path: torch.Tensor, s0: torch.Tensor, reach: float, obstacles: torch.Tensor,
                         radius: float, spacing: float = 0.05) -> float:
    """Fraction of the path points in [s0, s0 + reach] (every ``spacing`` m) within
    ``radius`` of an obstacle centre (N, 2)."""
    if obstacles.shape[0] == 0:
        return 0.0
    s = s0 + torch.arange(0.0, reach, spacing, device=path.device, dtype=path.dtype)
    pts = point_at_arclength(path, s)  # (P, 2)
    near = torch.cdist(pts, obstacles.to(pts)).min(dim=1).values < radius
    return float(near.to(torch.float32).mean())


@register
class PathAlignCritic(_PathCritic):
    """Mean distance of the rollout's points to the path (Nav2 PathAlignCritic).

    As in Nav2, the critic switches off while more than ``max_path_occupancy_ratio``
    of the path the horizon can reach (``v_max * T * dt`` ahead) is blocked: a path
    point is blocked within ``occupancy_radius`` (robot + pedestrian radius) of a
    current detection. Otherwise it pins the robot to the centre line in front of a
    standing pedestrian (a local minimum: every forward rollout ends in collision).
    """

    name = "path_align"

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        if self.near_goal(batch):
            return torch.zeros(batch.K, device=batch.states.device)
        ratio = float(self.params.get("max_path_occupancy_ratio", 0.07))
        reach = float(self.params.get("reach", 2.0))
        s0 = arclength_on_path(batch.states[0, 0, :2], self.path)
        blocked = path_occupancy_ratio(self.path, s0, reach, batch.inp.obstacles_now,
                                       float(self.params.get("occupancy_radius", 0.6)))
        if blocked > ratio:
            return torch.zeros(batch.K, device=batch.states.device)
        return self.weight * distance_to_path(batch.states[:, 1:, :2], self.path).mean(dim=1)


@register
class PreferForwardCritic(Critic):
    """Penalise reversing: sum_t max(-v_t, 0) dt."""

    name = "prefer_forward"

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        return self.weight * torch.relu(-batch.controls[..., 0]).sum(dim=1) * batch.dt


@register
class ConstraintCritic(Critic):
    """Penalise sampled (pre-clamp) controls beyond the limits: sum_t overshoot * dt.

    The executed sequences are clamped; this keeps the distribution from leaning on the
    clamp (Nav2 ConstraintCritic). Params: v_max, v_min, w_max.
    """

    name = "constraint"

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        raw = batch.nominal[None] + batch.noise
        v, w = raw[..., 0], raw[..., 1]
        over = (torch.relu(v - self.params["v_max"]) + torch.relu(self.params["v_min"] - v)
                + torch.relu(w.abs() - self.params["w_max"]))
        return self.weight * over.sum(dim=1) * batch.dt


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
    walls: torch.Tensor | None = None  # (W, 4) segments

    def distance_to_obstacles(self, points: torch.Tensor, obstacles: torch.Tensor) -> torch.Tensor:
        """points (K, T, 2); obstacles (N, 2) -> (K, T) distance to the nearest surface."""
        a, b = self.walls[:, :2], self.walls[:, 2:]
        d = b - a
        rel = points[..., None, :] - a
        s = ((rel * d).sum(-1) / (d * d).sum(-1).clamp_min(1e-12)).clamp(0.0, 1.0)
        dist = torch.linalg.norm(rel - s[..., None] * d, dim=-1).min(dim=-1).values
        if self.params.get("include_pedestrians", True) and obstacles.shape[0] > 0:
            dp = torch.cdist(points.reshape(-1, 2), obstacles.to(points)).reshape(*points.shape[:-1], -1)
            dist = torch.minimum(dist, dp.min(dim=-1).values - float(self.params.get("obstacle_radius", 0.3)))
        return dist

    def cell_cost(self, dist: torch.Tensor) -> torch.Tensor:
        r_ins = float(self.params.get("inscribed_radius", 0.3))
        r_inf = float(self.params.get("inflation_radius", 0.7))
        k = float(self.params.get("cost_scaling", 3.0))
        inflated = 252.0 * torch.exp(-k * (dist - r_ins))
        return torch.where(dist <= r_ins, torch.full_like(dist, 254.0),
                           torch.where(dist <= r_inf, inflated, torch.zeros_like(dist)))

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        c = self.cell_cost(self.distance_to_obstacles(batch.states[:, 1:, :2], batch.inp.obstacles_now))
        collide = (c >= 254.0).any(dim=1)
        batch.failed = batch.failed or bool(collide.all())
        cost = self.weight * (c / 254.0).mean(dim=1)
        return torch.where(collide, torch.full_like(cost, float(self.params.get("collision_cost", 1e4))), cost)
