"""Social-force pedestrian model (lightsfm / HuNavSim flavour), pure numpy, vectorised.

All forces are *accelerations* [m/s^2] as in lightsfm (no mass): the simulator integrates
``v <- v + F * h`` and caps the speed (``SocialForceConfig.speed_cap``).

Components (DESIGN §5, §10; lightsfm ``sfm.hpp``):

* desired force   ``F_d = k_d (v0 e_goal - v) / tau`` while the goal is farther than the
  goal radius, else ``-v / tau`` (stop);
* obstacle force  ``F_o = k_o exp(-(|p - o| - r) / sigma) (p - o)/|p - o|`` for each
  obstacle point ``o`` (nearest wall point, the robot centre — pedestrians are
  *impassive*: the robot is just an obstacle point to them), aggregated by the mean over
  the obstacle points (lightsfm's ``obstacles1`` branch; ``obstacle_aggregation='sum'``
  to add them instead);
* social force (Moussaïd et al. 2009), the force on agent *me* caused by agent *j*::

      d = p_j - p_me,  e = d / |d|
      D = lambda (v_me - v_j) + e,  t = D / |D|,  B = gamma |D|
      theta = wrap(atan2(e_y, e_x) - atan2(t_y, t_x))            # in (-pi, pi]
      f_v = -exp(-|d| / B - (n' B theta)^2)
      f_theta = -sign(theta) exp(-|d| / B - (n B theta)^2)
      F = factor (f_v t + f_theta leftnormal(t)),  leftnormal(t) = (-t_y, t_x)

  HuNavSim's evaluator (``hunav_evaluator/sfm.py``) computes the second angle as
  ``atan2(t_x, t_y)`` (arguments swapped); ``evaluator_atan2_swap=True`` reproduces it
  for comparison. The correct formula is the default.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


@dataclass
class SocialForceConfig:
    """Parameters of the pedestrians' social-force model (HuNavSim defaults)."""

    desired_factor: float = 2.0  # k_d, lightsfm forceFactorDesired
    relaxation_time: float = 0.5  # tau [s]
    obstacle_factor: float = 10.0  # k_o, forceFactorObstacle
    obstacle_sigma: float = 0.2  # sigma [m], forceSigmaObstacle
    social_factor: float = 5.0  # HuNavSim's agents (lightsfm default is 2.1)
    lambda_: float = 2.0  # lambda, weight of the velocity difference
    gamma: float = 0.35
    n: float = 2.0
    n_prime: float = 3.0
    nominal_speed: float = 1.0  # v0 [m/s] when a pedestrian spec does not set one
    max_speed: float = 1.5  # speed cap [m/s] (paper §V-A: v_max = 1.5 m/s)
    goal_radius: float = 0.3  # waypoint switching radius [m]
    # "max": cap |v| at max_speed after each update (paper: nominal 1.0, max 1.5);
    # "desired": cap at the pedestrian's own desired speed, as lightsfm's updatePosition.
    speed_cap: str = "max"
    # "mean": lightsfm averages the obstacle-point forces; "sum": add them.
    obstacle_aggregation: str = "mean"


class SFMForces(NamedTuple):
    desired: np.ndarray  # (N, 2)
    obstacle: np.ndarray  # (N, 2)
    social: np.ndarray  # (N, 2)
    total: np.ndarray  # (N, 2)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi] (lightsfm's ``utils::Angle`` range)."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi  # [-pi, pi)
    return np.where(w == -np.pi, np.pi, w)


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.sqrt(np.sum(v * v, axis=-1))
    safe = np.where(n > 0.0, n, 1.0)
    return v / safe[..., None] * (n > 0.0)[..., None], n


def desired_force(
    pos: np.ndarray,
    vel: np.ndarray,
    goal: np.ndarray,
    desired_speed: np.ndarray | float,
    cfg: SocialForceConfig,
) -> np.ndarray:
    """Desired (goal-attraction) force, (N, 2).

    pos, vel, goal: (N, 2); desired_speed: (N,) or scalar v0 [m/s].
    ``k_d (v0 e - v) / tau`` if ``|goal - pos| > goal_radius`` else ``-v / tau``.
    """
    pos = np.asarray(pos, float).reshape(-1, 2)
    vel = np.asarray(vel, float).reshape(-1, 2)
    goal = np.asarray(goal, float).reshape(-1, 2)
    v0 = np.broadcast_to(np.asarray(desired_speed, float), (pos.shape[0],))
    e, dist = _unit(goal - pos)
    far = dist > cfg.goal_radius
    f_go = cfg.desired_factor * (e * v0[:, None] - vel) / cfg.relaxation_time
    f_stop = -vel / cfg.relaxation_time
    return np.where(far[:, None], f_go, f_stop)


def nearest_points_on_segments(pos: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Nearest point of each segment to each position: (N, W, 2).

    pos: (N, 2); segments: (W, 4) rows x0, y0, x1, y1.
    """
    pos = np.asarray(pos, float).reshape(-1, 2)
    seg = np.asarray(segments, float).reshape(-1, 4)
    a = seg[:, :2]  # (W, 2)
    ab = seg[:, 2:] - a  # (W, 2)
    ab2 = np.maximum(np.sum(ab * ab, axis=-1), 1e-12)  # (W,)
    s = np.sum((pos[:, None, :] - a[None]) * ab[None], axis=-1) / ab2  # (N, W)
    s = np.clip(s, 0.0, 1.0)
    return a[None] + s[..., None] * ab[None]


def nearest_wall_point(pos: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """The nearest point on any wall segment for each position: (N, 2)."""
    pts = nearest_points_on_segments(pos, walls)  # (N, W, 2)
    d2 = np.sum((pts - np.asarray(pos, float).reshape(-1, 1, 2)) ** 2, axis=-1)
    idx = np.argmin(d2, axis=1)
    return pts[np.arange(pts.shape[0]), idx]


def obstacle_force(
    pos: np.ndarray,
    obstacles: np.ndarray,
    radius: float,
    cfg: SocialForceConfig,
    valid: np.ndarray | None = None,
) -> np.ndarray:
    """Obstacle repulsion, (N, 2).

    pos: (N, 2); obstacles: (N, M, 2) obstacle points per agent (e.g. nearest wall point
    and the robot centre); radius: the agent's radius r (the obstacle is a point);
    valid: optional (N, M) bool mask. Each point pushes with
    ``k_o exp(-(|p - o| - r) / sigma)`` along ``(p - o)/|p - o|``; the per-agent result is
    the mean (lightsfm) or the sum over valid points (``cfg.obstacle_aggregation``).
    """
    pos = np.asarray(pos, float).reshape(-1, 2)
    obs = np.asarray(obstacles, float).reshape(pos.shape[0], -1, 2)
    if valid is None:
        valid = np.ones(obs.shape[:2], dtype=bool)
    away, dist = _unit(pos[:, None, :] - obs)  # (N, M, 2), (N, M)
    mag = cfg.obstacle_factor * np.exp(-(dist - radius) / cfg.obstacle_sigma)
    f = np.where(valid[..., None], mag[..., None] * away, 0.0).sum(axis=1)
    if cfg.obstacle_aggregation == "mean":
        cnt = valid.sum(axis=1)
        f = f / np.maximum(cnt, 1)[:, None]
    elif cfg.obstacle_aggregation != "sum":
        raise ValueError(f"obstacle_aggregation must be mean|sum, got {cfg.obstacle_aggregation!r}")
    return f


def social_force_pair(
    me_pos: np.ndarray,
    me_vel: np.ndarray,
    other_pos: np.ndarray,
    other_vel: np.ndarray,
    factor: float,
    lambda_: float = 2.0,
    gamma: float = 0.35,
    n: float = 2.0,
    n_prime: float = 3.0,
    evaluator_atan2_swap: bool = False,
) -> np.ndarray:
    """Moussaïd social force on *me* caused by *other*, broadcast over leading dims: (..., 2).

    Coincident agents (|d| = 0) or a zero interaction vector give a zero force.
    ``evaluator_atan2_swap`` reproduces HuNavSim evaluator's ``atan2(t_x, t_y)``.
    """
    me_pos, me_vel = np.asarray(me_pos, float), np.asarray(me_vel, float)
    other_pos, other_vel = np.asarray(other_pos, float), np.asarray(other_vel, float)
    e, dist = _unit(other_pos - me_pos)
    D = lambda_ * (me_vel - other_vel) + e
    t, dlen = _unit(D)
    ang_e = np.arctan2(e[..., 1], e[..., 0])
    if evaluator_atan2_swap:
        ang_t = np.arctan2(t[..., 0], t[..., 1])
    else:
        ang_t = np.arctan2(t[..., 1], t[..., 0])
    theta = wrap_angle(ang_e - ang_t)
    B = gamma * dlen
    ok = (dist > 0.0) & (B > 0.0)
    Bs = np.where(ok, B, 1.0)
    base = -dist / Bs
    f_v = -np.exp(base - (n_prime * Bs * theta) ** 2)
    f_th = -np.sign(theta) * np.exp(base - (n * Bs * theta) ** 2)
    left = np.stack([-t[..., 1], t[..., 0]], axis=-1)
    F = factor * (f_v[..., None] * t + f_th[..., None] * left)
    return np.where(ok[..., None], F, 0.0)


def social_force(
    pos: np.ndarray,
    vel: np.ndarray,
    cfg: SocialForceConfig,
    factor: float | None = None,
) -> np.ndarray:
    """Total social force on each agent from all others, (N, 2). factor defaults to cfg."""
    pos = np.asarray(pos, float).reshape(-1, 2)
    vel = np.asarray(vel, float).reshape(-1, 2)
    N = pos.shape[0]
    if N < 2:
        return np.zeros((N, 2))
    F = social_force_pair(
        pos[:, None, :],
        vel[:, None, :],
        pos[None, :, :],
        vel[None, :, :],
        cfg.social_factor if factor is None else factor,
        cfg.lambda_,
        cfg.gamma,
        cfg.n,
        cfg.n_prime,
    )  # (N me, N other, 2); the diagonal is zero (|d| = 0)
    return F.sum(axis=1)


def total_force(
    pos: np.ndarray,
    vel: np.ndarray,
    goal: np.ndarray,
    desired_speed: np.ndarray | float,
    walls: np.ndarray,
    robot_pos: np.ndarray | None,
    radius: float,
    cfg: SocialForceConfig,
) -> SFMForces:
    """All forces on N pedestrians.

    walls: (W, 4) segments (the nearest point over all walls is one obstacle point);
    robot_pos: (2,) the robot centre as a second obstacle point (impassive), or None.
    """
    pos = np.asarray(pos, float).reshape(-1, 2)
    vel = np.asarray(vel, float).reshape(-1, 2)
    N = pos.shape[0]
    if N == 0:
        z = np.zeros((0, 2))
        return SFMForces(z, z, z, z)
    f_d = desired_force(pos, vel, goal, desired_speed, cfg)
    obs = [nearest_wall_point(pos, walls)[:, None, :]]
    if robot_pos is not None:
        obs.append(np.broadcast_to(np.asarray(robot_pos, float).reshape(1, 1, 2), (N, 1, 2)))
    f_o = obstacle_force(pos, np.concatenate(obs, axis=1), radius, cfg)
    f_s = social_force(pos, vel, cfg)
    return SFMForces(f_d, f_o, f_s, f_d + f_o + f_s)


def cap_speed(vel: np.ndarray, cap: np.ndarray | float) -> np.ndarray:
    """Scale each velocity row down to at most ``cap`` (N,) or scalar."""
    vel = np.asarray(vel, float).reshape(-1, 2)
    s = np.sqrt(np.sum(vel * vel, axis=-1))
    cap = np.broadcast_to(np.asarray(cap, float), s.shape)
    scale = np.where(s > cap, cap / np.where(s > 0, s, 1.0), 1.0)
    return vel * scale[:, None]


def social_force_on_agents(
    src_pos: np.ndarray,
    src_vel: np.ndarray,
    agent_pos: np.ndarray,
    agent_vel: np.ndarray,
    factor: float = 2.1,
    lambda_: float = 2.0,
    gamma: float = 0.35,
    n: float = 2.0,
    n_prime: float = 3.0,
    evaluator_atan2_swap: bool = False,
) -> np.ndarray:
    """|F_soc(src -> agent)| for each agent, (N,): HuNavSim evaluator's SF metric term.

    src_pos, src_vel: (2,) the robot; agent_pos, agent_vel: (N, 2) pedestrians. The SF
    metric sums these over agents and over (1 Hz) samples, not multiplied by dt.
    """
    ap = np.asarray(agent_pos, float).reshape(-1, 2)
    av = np.asarray(agent_vel, float).reshape(-1, 2)
    sp = np.broadcast_to(np.asarray(src_pos, float).reshape(1, 2), ap.shape)
    sv = np.broadcast_to(np.asarray(src_vel, float).reshape(1, 2), ap.shape)
    F = social_force_pair(ap, av, sp, sv, factor, lambda_, gamma, n, n_prime, evaluator_atan2_swap)
    return np.sqrt(np.sum(F * F, axis=-1))
