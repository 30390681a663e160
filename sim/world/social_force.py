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
    d = np.asarray(goal, float).reshape(-1, 2) - pos
    dist = np.hypot(d[:, 0], d[:, 1])
    far = dist > cfg.goal_radius  # far implies dist > 0
    # e * v0 on the far rows (zero elsewhere), then one expression for both branches
    ev0 = d * (np.asarray(desired_speed, float) * far / np.where(far, dist, 1.0))[:, None]
    k = np.where(far, cfg.desired_factor, 1.0)[:, None]
    return k * (ev0 - vel) / cfg.relaxation_time


def nearest_points_on_segments(pos: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Nearest point of each segment to each position: (N, W, 2).

    pos: (N, 2); segments: (W, 4) rows x0, y0, x1, y1.
    """
    pos = np.asarray(pos, float).reshape(-1, 2)
    seg = np.asarray(segments, float).reshape(-1, 4)
    a = seg[:, :2]  # (W, 2)
    ab = seg[:, 2:] - a  # (W, 2)
    ab2 = np.maximum(np.sum(ab * ab, axis=-1), 1e-12)  # (W,)
    s = (pos @ ab.T - np.sum(a * ab, axis=-1)) / ab2  # (N, W): <pos - a, ab> / |ab|^2
    s = np.clip(s, 0.0, 1.0)
    return a[None] + s[..., None] * ab[None]


def nearest_wall_point(pos: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """The nearest point on any wall segment for each position: (N, 2)."""
    pos = np.asarray(pos, float).reshape(-1, 2)
    pts = nearest_points_on_segments(pos, walls)  # (N, W, 2)
    diff = pts - pos[:, None, :]
    idx = np.argmin(diff[..., 0] ** 2 + diff[..., 1] ** 2, axis=1)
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
    if cfg.obstacle_aggregation not in ("mean", "sum"):
        raise ValueError(f"obstacle_aggregation must be mean|sum, got {cfg.obstacle_aggregation!r}")
    pos = np.asarray(pos, float).reshape(-1, 2)
    away = pos[:, None, :] - np.asarray(obstacles, float).reshape(pos.shape[0], -1, 2)  # (N, M, 2)
    dist = np.hypot(away[..., 0], away[..., 1])  # (N, M)
    # magnitude / |p - o| (a point on the obstacle pushes nowhere), masked by valid
    w = np.exp((radius - dist) / cfg.obstacle_sigma) * (cfg.obstacle_factor * (dist > 0.0)) / np.where(dist > 0.0, dist, 1.0)
    if valid is not None:
        w = w * valid
    f = np.einsum("nm,nmi->ni", w, away)
    if cfg.obstacle_aggregation == "mean":
        cnt = away.shape[1] if valid is None else np.maximum(valid.sum(axis=1), 1)[:, None]
        f = f / cnt
    return f


def _social_xy(dx, dy, rvx, rvy, factor, lambda_, gamma, n, n_prime, swap):
    """Moussaid social force in components (the hot path: no (..., 2) stacking).

    dx, dy: other - me; rvx, rvy: v_me - v_other (broadcast arrays). Returns (Fx, Fy).
    theta = angle(e) - angle(t) wrapped to (-pi, pi] is computed as
    atan2(t x e, t . e), one atan2 and no wrap; with ``swap`` the evaluator's
    atan2(t_x, t_y) is the angle of the vector (t_y, t_x), which takes t's place there.
    """
    dist = np.hypot(dx, dy)
    pos_d = dist > 0.0
    inv = 1.0 / np.where(pos_d, dist, 1.0)
    Dx = lambda_ * rvx + dx * inv  # D = lambda (v_me - v_j) + e; e = 0 for coincident agents
    Dy = lambda_ * rvy + dy * inv
    dlen = np.hypot(Dx, Dy)
    ok = pos_d & (dlen > 0.0)  # B = gamma |D| > 0
    tinv = 1.0 / np.where(ok, dlen, 1.0)
    tx, ty = Dx * tinv, Dy * tinv
    ax, ay = (Dy, Dx) if swap else (Dx, Dy)
    theta = np.arctan2(ax * dy - ay * dx, ax * dx + ay * dy)  # atan2 is scale-invariant in e and t
    Bs = np.where(ok, gamma * dlen, 1.0)
    base = -dist / Bs
    Bt = Bs * theta
    f_v = np.exp(base - (n_prime * Bt) ** 2) * np.where(ok, -factor, 0.0)
    f_th = np.exp(base - (n * Bt) ** 2) * np.where(ok, -factor * np.sign(theta), 0.0)
    return f_v * tx - f_th * ty, f_v * ty + f_th * tx  # f_v t + f_theta leftnormal(t)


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
    d = other_pos - me_pos
    rv = me_vel - other_vel
    d, rv = np.broadcast_arrays(d, rv)
    Fx, Fy = _social_xy(d[..., 0], d[..., 1], rv[..., 0], rv[..., 1], factor, lambda_, gamma, n, n_prime,
                        evaluator_atan2_swap)
    return np.stack((Fx, Fy), axis=-1)


def social_force(
    pos: np.ndarray,
    vel: np.ndarray,
    cfg: SocialForceConfig,
    factor: float | None = None,
) -> np.ndarray:
    """Total social force on each agent from all others, (N, 2). factor defaults to cfg."""
    pos = np.asarray(pos, float).reshape(-1, 2)
    vel = np.asarray(vel, float).reshape(-1, 2)
    if pos.shape[0] < 2:
        return np.zeros((pos.shape[0], 2))
    return np.stack(_social_sum(pos, vel, cfg, factor), axis=-1)


def _social_sum(pos: np.ndarray, vel: np.ndarray, cfg: SocialForceConfig, factor: float | None = None):
    """Components (N,), (N,) of the social force on each agent summed over all others
    (rows: me, columns: other; the diagonal is zero since |d| = 0)."""
    px, py, vx, vy = pos[:, 0], pos[:, 1], vel[:, 0], vel[:, 1]
    Fx, Fy = _social_xy(px[None, :] - px[:, None], py[None, :] - py[:, None],
                        vx[:, None] - vx[None, :], vy[:, None] - vy[None, :],
                        cfg.social_factor if factor is None else factor, cfg.lambda_, cfg.gamma, cfg.n,
                        cfg.n_prime, False)
    return Fx.sum(axis=1), Fy.sum(axis=1)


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
    obs = np.empty((N, 1 if robot_pos is None else 2, 2))
    obs[:, 0] = nearest_wall_point(pos, walls)
    if robot_pos is not None:
        obs[:, 1] = robot_pos
    f_o = obstacle_force(pos, obs, radius, cfg)
    f_s = np.stack(_social_sum(pos, vel, cfg), axis=-1) if N > 1 else np.zeros((N, 2))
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
