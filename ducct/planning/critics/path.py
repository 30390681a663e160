"""The local path of one cycle and the three Nav2 path critics: PathFollow, PathAlign,
PathAngle (nav2_mppi_controller ``critics/path_*_critic.cpp``, ``tools/utils.hpp``).

As in Nav2 the global plan is a list of points every costmap resolution (``densify``);
each cycle it is pruned to the part from the point closest to the robot to
``prune_distance`` ahead (Nav2's PathHandler), its points are marked valid unless they lie
in the lethal zone of a current detection (Nav2's ``path_pts_valid`` from the costmap),
and the furthest path point any rollout's end reaches (Nav2's
``furthest_reached_path_point``) is shared by the critics. The critics are batched over
the K rollouts; the path's own bookkeeping (pruning, validity, the furthest point) is a
few small numba loops on the host, on any device.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from numba import njit

from ducct.planning.critics.base import Critic, CriticParams, RolloutBatch, register
from ducct.planning.kernels import cpu_pass, kernel


@dataclass
class PathConfig:
    """``resolution``: spacing of the plan's points [m] (a Nav2 plan has one per costmap
    cell; the paper's costmap resolution 0.05 m); ``prune_distance`` [m]: how far ahead of
    the robot the local path reaches. Nav2's default is 1.5 m for vx_max 0.5 m/s
    (nav2_bringup: 1.7 m with a 1.4 m horizon reach); it must exceed the horizon's reach
    (v_max T dt = 2.0 m here) plus PathFollow's offset, else the path end caps the speed."""

    resolution: float = 0.05
    prune_distance: float = 2.5

    def __post_init__(self):
        for key in ("resolution", "prune_distance"):
            if not (math.isfinite(getattr(self, key)) and getattr(self, key) > 0):
                raise ValueError(f"controller.path.{key} must be a finite number > 0, got {getattr(self, key)}")


def densify(path: torch.Tensor, resolution: float) -> torch.Tensor:
    """Polyline (P, 2) -> points every ``resolution`` m along it, both ends kept. (M, 2).
    A path of zero length (NavFn's plan when the robot's cell is the goal's: the goal twice)
    is its one point (1, 2)."""
    seg = path[1:] - path[:-1]
    length = torch.linalg.norm(seg, dim=-1)
    cum = torch.cat((length.new_zeros(1), torch.cumsum(length, 0)))
    if not float(cum[-1]) > 0:
        return path[:1].clone()
    s = torch.arange(0.0, float(cum[-1]), resolution, dtype=path.dtype, device=path.device)
    s = torch.cat((s, cum[-1:])) if float(cum[-1] - s[-1]) > 1e-6 else s
    i = torch.searchsorted(cum[1:-1].contiguous(), s.contiguous(), right=True)
    frac = ((s - cum[i]) / length[i].clamp_min(1e-12))[:, None]
    return path[i] + frac * seg[i]


def _cumulative(step: torch.Tensor) -> torch.Tensor:
    """Segment lengths (P - 1,) -> (P,) arc length from the first point (0 there)."""
    return torch.cat((step.new_zeros(1), torch.cumsum(step, 0)))


def arc_length(points: torch.Tensor) -> torch.Tensor:
    """(P, 2) -> (P,) cumulative length along the points from the first (0 there)."""
    return _cumulative(torch.linalg.norm(points[1:] - points[:-1], dim=-1))


@dataclass
class LocalPath:
    """One cycle's pruned path: points (P, 2), valid (P,) bool (False in the lethal zone of
    a detection), length [m] (Nav2's ``local_path_length``), cum (P,) the arc length of each
    point from the first (computed when not given). ``points_host``, ``valid_host`` and
    ``cum_host`` are their host copies, for the furthest-point search and the critics'
    scalar gating (a few numpy ops instead of a dozen small torch ones; no device copy
    per cycle on CUDA)."""

    points: torch.Tensor
    valid: torch.Tensor
    length: float
    cum: torch.Tensor | None = None
    _furthest: int | None = None
    points_host: np.ndarray | None = None
    valid_host: np.ndarray | None = None
    cum_host: np.ndarray | None = None

    def __post_init__(self):
        if self.cum is None:
            self.cum = arc_length(self.points)
        if self.points_host is None:
            self.points_host = _host(self.points)
        if self.valid_host is None:
            self.valid_host = _host(self.valid)
        if self.cum_host is None:
            self.cum_host = _host(self.cum)

    def for_batch(self) -> "LocalPath":
        """The same path with its furthest-point cache cleared: one per rollout batch
        (a direct construction; ``dataclasses.replace`` costs several times more)."""
        return LocalPath(self.points, self.valid, self.length, self.cum, None, self.points_host, self.valid_host,
                         self.cum_host)

    def furthest_reached(self, states: torch.Tensor) -> int:
        """Nav2's ``findPathFurthestReachedPoint``: over the rollouts in order, each one's
        closest path point (float32 squared distances, the first of equal ones) searched
        from the furthest found so far on; the largest. states (K, T+1, 3)."""
        if self._furthest is None:
            self._furthest = int(_furthest_cpu(_host(states[:, -1, :2]), self.points_host))
        return self._furthest


class PlanHandler:
    """The global plan (M, 2) and Nav2's PathHandler step: each cycle the local path runs
    from the plan point closest to the robot to ``prune_distance`` ahead (the points whose
    arc length from it is at most that), and stops before the first point outside the
    local costmap's rolling window (``window_size`` square around the robot; Nav2's
    ``getGlobalPlanConsideringBoundsInCostmapFrame``). A point is invalid within
    ``blocked_radius`` (the costmap's inscribed radius + body radius: a lethal cell) of a
    current detection.

    - The closest point is searched over the whole plan. Nav2 searches from its pruned
      plan's start, but it replans every second (nav2_bringup's behaviour tree), and a new
      plan starts at the robot; on this fixed centre-line plan the global search is that.
    - The walls are not checked: every scenario's centre-line plan keeps >= 2 m from
      them, outside the inscribed radius, so Nav2's costmap would not mark those points."""

    def __init__(self, plan: torch.Tensor, cfg: PathConfig, blocked_radius: float, window_size: float = math.inf):
        self.plan, self.cfg, self.blocked_radius = plan, cfg, float(blocked_radius)
        self.half_window = 0.5 * float(window_size)
        # segment lengths once: a row's norm is the same in any slice of them
        self.steps = torch.linalg.norm(plan[1:] - plan[:-1], dim=-1)  # (M - 1,)
        self._steps_host = _host(self.steps)
        self._plan_host = _host(plan)

    def local_path(self, pose_xy: torch.Tensor, obstacles: torch.Tensor) -> LocalPath:
        """pose_xy (2,), obstacles (N, 2) current detections -> this cycle's LocalPath."""
        i0 = int(torch.linalg.norm(self.plan - pose_xy, dim=-1).argmin())
        cum = np.empty(self.plan.shape[0] - i0, dtype=np.float32)
        valid = np.empty_like(cum, dtype=np.bool_)
        c = _host(pose_xy).astype(np.float64)
        window = np.concatenate((c - self.half_window, c + self.half_window))
        n = _prune_cpu(self._steps_host, i0, np.float32(self.cfg.prune_distance + 1e-6), self._plan_host,
                       _host(obstacles).reshape(-1, 2), self.blocked_radius ** 2, window, cum, valid)
        dev = self.plan.device
        return LocalPath(self.plan[i0:i0 + n], torch.from_numpy(valid[:n]).to(dev),
                         float(self.steps[i0:i0 + n - 1].sum()), torch.from_numpy(cum[:n]).to(dev),
                         points_host=self._plan_host[i0:i0 + n], valid_host=valid[:n], cum_host=cum[:n])


def _host(x: torch.Tensor) -> np.ndarray:
    return x.detach().cpu().numpy()


@njit(cache=True, nogil=True)
def _prune_cpu(steps, i0, limit, plan, obstacles, r2, window, cum, valid):  # pragma: no cover - compiled
    """From point i0: cum[i] the arc length of point i0 + i (torch's cumsum of the
    float32 segment lengths: float64 accumulation rounded per point, 0 first), counted
    while cum <= limit (float32, as torch compares with a Python float) and the point lies
    in the window (x_lo, y_lo, x_hi, y_hi) (lo <= x < hi; the first point always counts);
    valid[i] whether the point is farther than sqrt(r2) from every obstacle (float64
    squared distances). Returns the count n (>= 1)."""
    acc = 0.0
    n = 0
    while True:
        c = np.float32(acc)
        if not (c <= limit):
            break
        p = i0 + n
        x, y = np.float64(plan[p, 0]), np.float64(plan[p, 1])
        if n > 0 and not (x >= window[0] and y >= window[1] and x < window[2] and y < window[3]):
            break
        cum[n] = c
        ok = True
        for o in range(obstacles.shape[0]):
            dx = np.float64(plan[p, 0]) - np.float64(obstacles[o, 0])
            dy = np.float64(plan[p, 1]) - np.float64(obstacles[o, 1])
            if not (dx * dx + dy * dy > r2):
                ok = False
        valid[n] = ok
        n += 1
        if p >= steps.shape[0]:
            break
        acc += np.float64(steps[p])
    return n


@njit(cache=True, nogil=True)
def _furthest_cpu(ends, pts):  # pragma: no cover - compiled
    """``LocalPath.furthest_reached`` on the rollouts' ends (K, 2) and pts (P, 2), as
    Nav2's loop (a NaN distance is never the closest)."""
    furthest = 0
    for k in range(ends.shape[0]):
        best, arg = np.float32(3.4028234663852886e38), 0
        for j in range(furthest, pts.shape[0]):
            dx = pts[j, 0] - ends[k, 0]
            dy = pts[j, 1] - ends[k, 1]
            d = dx * dx + dy * dy
            if d < best:
                best, arg = d, j
        furthest = max(furthest, arg)
    return furthest


def _within(pose_xy: torch.Tensor, point: torch.Tensor, tol: float) -> bool:
    return bool(torch.linalg.norm(pose_xy - point) < tol)


def wrap(a: torch.Tensor) -> torch.Tensor:
    """Angles to [-pi, pi)."""
    return torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi


@dataclass
class PathFollowParams(CriticParams):
    """Nav2 PathFollowCritic's defaults."""

    weight: float = 5.0
    offset_from_furthest: int = 6
    threshold_to_consider: float = 1.4


@register
class PathFollowCritic(Critic):
    """weight * |end of rollout - target|; target = the first valid path point from the
    furthest reached one + ``offset_from_furthest`` on (drive past a blocked point, not
    through it). Off within ``threshold_to_consider`` of the goal."""

    name = "path_follow"
    Params = PathFollowParams

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        lp, p = batch.path, self.p
        zero = torch.zeros(batch.K, device=batch.states.device)
        if lp is None or lp.points.shape[0] < 2 or _within(batch.states[0, 0, :2], batch.goal,
                                                           p.threshold_to_consider):
            return zero
        last = lp.points.shape[0] - 1
        idx = min(lp.furthest_reached(batch.states) + p.offset_from_furthest, last)
        while idx < last - 1 and not lp.valid_host[idx]:
            idx += 1
        return p.weight * torch.linalg.norm(batch.states[:, -1, :2] - lp.points[idx], dim=-1)


@dataclass
class PathAlignParams(CriticParams):
    """Nav2 PathAlignCritic's defaults."""

    weight: float = 10.0
    offset_from_furthest: int = 20
    trajectory_point_step: int = 4
    threshold_to_consider: float = 0.5
    max_path_occupancy_ratio: float = 0.07
    occupancy_check_min_distance: float = 2.0


def closest_by_arclength(cum: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """Nav2's findClosestPathPt, batched: the index of the sorted arc lengths cum (P,)
    closest to each s (...), from the lower bound (first cum >= s) or the one before it,
    which wins only when strictly closer; past the end, the last index. (...) long.
    (Nav2 dereferences end() past the end; the sequential search from the previous match
    equals this global one as both sequences are sorted.)"""
    n = cum.shape[0]
    i = torch.searchsorted(cum.contiguous(), s.contiguous(), right=False)
    hi = i.clamp(max=n - 1)
    lo = (i - 1).clamp(min=0)
    take_lo = (i > 0) & (i < n) & (s - cum[lo] < cum[hi] - s)
    return torch.where(i >= n, torch.full_like(i, n - 1), torch.where(take_lo, lo, hi))


@register
class PathAlignCritic(Critic):
    """Mean distance of every ``trajectory_point_step``-th rollout point to the path point
    at the same arc length (the rollout's travelled distance from its first point against
    the path's from its start), over the points whose matched path point is valid.

    Off while the local path is shorter than ``threshold_to_consider``, while no rollout has
    reached ``offset_from_furthest`` path points (not yet tracking the path), and while
    more than ``max_path_occupancy_ratio`` (and > 2) of the path points up to
    ``occupancy_check_min_distance`` (and at least the furthest reached) are blocked.
    Nav2 leaves the path's last point out of the matching; so does this.
    """

    name = "path_align"
    Params = PathAlignParams

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        lp, p = batch.path, self.p
        zero = torch.zeros(batch.K, device=batch.states.device)
        if lp is None or lp.points.shape[0] < 3 or lp.length < p.threshold_to_consider:
            return zero
        furthest = lp.furthest_reached(batch.states)
        if furthest < p.offset_from_furthest:
            return zero
        pts = lp.points[:-1]  # Nav2's path_segments_count points
        n = pts.shape[0]
        # the occupancy check on the host copies (cum is float32: compared as float32, as torch does)
        idx = np.arange(n)
        beyond = np.flatnonzero((lp.cum_host[:n] > np.float32(p.occupancy_check_min_distance))
                                & (idx >= furthest) & (idx >= 1))
        check = int(beyond[0]) if beyond.size else n
        invalid = int(np.count_nonzero(~lp.valid_host[:check]))
        if invalid > 2 and invalid / check > p.max_path_occupancy_ratio:
            return zero
        return p.weight * align_cost(batch.states, pts, lp.cum[:n], lp.valid[:n], p.trajectory_point_step,
                                     compiled=self.compile)


@kernel(dynamic=None)
def align_cost(states: torch.Tensor, pts: torch.Tensor, cum: torch.Tensor, valid: torch.Tensor, step: int) -> torch.Tensor:
    """PathAlign's mean distance (K,): every ``step``-th point of states (K, T+1, 3) after
    the first against the path point pts (P, 2) at the same arc length (cum (P,)), over
    the points whose match is valid (P,) bool; 0 where none is.

    Eagerly on a CPU in float32 the differences, the cumulative arc length and the
    matching run as two compiled passes (``_traj_steps_cpu``, ``_align_match_cpu``: the
    same float32 operations, torch's float64 cumsum accumulation and its searchsorted's
    lower-bound search), around torch's norms; identical results."""
    if cpu_pass(states):
        st = states.detach().contiguous().numpy()
        K, S = states.shape[0], len(range(1, states.shape[1], step))
        seg = states.new_empty(K, max(S - 1, 0), 2)
        _traj_steps_cpu(st, step, seg.numpy())
        diff = torch.empty_like(seg)
        ok = torch.empty(seg.shape[:2], dtype=torch.bool)
        _align_match_cpu(st, step, torch.linalg.norm(seg, dim=-1).numpy(), cum.detach().contiguous().numpy(),
                         pts.detach().contiguous().numpy(), valid.contiguous().numpy(), diff.numpy(), ok.numpy())
        d = torch.linalg.norm(diff, dim=-1) * ok
    else:
        traj = states[:, 1::step, :2]  # Nav2's trajectories start after step 1
        travelled = torch.cumsum(torch.linalg.norm(traj[:, 1:] - traj[:, :-1], dim=-1), dim=1)  # (K, S-1)
        match = closest_by_arclength(cum, travelled)
        ok = valid[match]
        d = torch.linalg.norm(pts[match] - traj[:, 1:], dim=-1) * ok
    count = ok.sum(dim=1)
    return torch.where(count > 0, d.sum(dim=1) / count.clamp_min(1), torch.zeros_like(d[:, 0]))


@njit(cache=True, nogil=True)
def _traj_steps_cpu(states, step, seg):  # pragma: no cover - compiled
    """seg[k, i] = traj[k, i + 1] - traj[k, i], traj = states[:, 1::step, :2]."""
    for k in range(seg.shape[0]):
        for i in range(seg.shape[1]):
            a, b = 1 + i * step, 1 + (i + 1) * step
            seg[k, i, 0] = states[k, b, 0] - states[k, a, 0]
            seg[k, i, 1] = states[k, b, 1] - states[k, a, 1]


@njit(cache=True, nogil=True)
def _align_match_cpu(states, step, lengths, cum, pts, valid, diff, ok):  # pragma: no cover - compiled
    """Per rollout k and point i: the travelled arc length (float64 accumulation of the
    float32 lengths (K, S-1), rounded per step, as torch's cumsum), its path point by
    ``closest_by_arclength`` (torch.searchsorted's lower bound: first cum >= s, NaN past
    the end), ok = valid there, diff = that point - traj[k, i + 1]."""
    n = cum.shape[0]
    for k in range(lengths.shape[0]):
        acc = 0.0
        for i in range(lengths.shape[1]):
            acc += np.float64(lengths[k, i])
            s = np.float32(acc)
            a, b = 0, n
            while a < b:
                mid = a + ((b - a) >> 1)
                if not (cum[mid] >= s):
                    a = mid + 1
                else:
                    b = mid
            hi, lo = min(a, n - 1), max(a - 1, 0)
            m = n - 1 if a >= n else (lo if (a > 0 and s - cum[lo] < cum[hi] - s) else hi)
            ok[k, i] = valid[m]
            r = 1 + (i + 1) * step
            diff[k, i, 0] = pts[m, 0] - states[k, r, 0]
            diff[k, i, 1] = pts[m, 1] - states[k, r, 1]


@dataclass
class PathAngleParams(CriticParams):
    """Nav2 PathAngleCritic's defaults (README); mode 0 = forward preference, 1 = no
    direction preference (mode 2 needs path orientations, which this plan has not)."""

    weight: float = 2.2
    offset_from_furthest: int = 4
    threshold_to_consider: float = 0.5
    max_angle_to_furthest: float = 0.785398
    mode: int = 0

    def __post_init__(self):
        if self.mode not in (0, 1):
            raise ValueError(f"controller.critics.path_angle.mode must be 0 or 1, got {self.mode}")


@register
class PathAngleCritic(Critic):
    """weight * mean_t |angle between the rollout's heading and the bearing to the path
    point ``offset_from_furthest`` past the furthest reached one|, active only while the
    robot's own heading is more than ``max_angle_to_furthest`` off that bearing and it is
    farther than ``threshold_to_consider`` from the path's end. Mode 1 measures against
    the heading or its reverse, whichever is closer."""

    name = "path_angle"
    Params = PathAngleParams

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        lp, p = batch.path, self.p
        zero = torch.zeros(batch.K, device=batch.states.device)
        pose = batch.states[0, 0]
        if lp is None or _within(pose[:2], lp.points[-1], p.threshold_to_consider):
            return zero
        target = lp.points[min(lp.furthest_reached(batch.states) + p.offset_from_furthest, lp.points.shape[0] - 1)]
        own = wrap(torch.atan2(target[1] - pose[1], target[0] - pose[0]) - pose[2]).abs()
        if p.mode == 1:
            own = torch.minimum(own, math.pi - own)
        if float(own) < p.max_angle_to_furthest:
            return zero
        s = batch.states[:, 1:]
        bearing = torch.atan2(target[1] - s[..., 1], target[0] - s[..., 0])
        err = wrap(bearing - s[..., 2]).abs()
        if p.mode == 1:
            err = torch.where(err < math.pi / 2, err, wrap(bearing + math.pi - s[..., 2]).abs())
        return p.weight * err.mean(dim=1)
