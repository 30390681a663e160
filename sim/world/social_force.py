"""Social-force pedestrian model (lightsfm / HuNavSim flavour).

All forces are *accelerations* [m/s^2] as in lightsfm (no mass): the simulator integrates
``v <- v + F * h`` and caps the speed (``SocialForceConfig.speed_cap``).

Components (docs/design.md §5, docs/pedestrians.md; lightsfm ``sfm.hpp``):

* desired force   ``F_d = k_d (v0 e_goal - v) / tau`` while the goal is farther than the
  goal radius, else ``-v / tau`` (stop);
* obstacle force  ``F_o = k_o exp(-(|p - o| - r) / sigma) (p - o)/|p - o|`` for each
  obstacle point ``o`` (nearest wall point, the robot centre — pedestrians are
  *impassive*: the robot is just an obstacle point to them), summed over the obstacle
  points as lightsfm since 187f677 (April 2025; ``obstacle_aggregation='mean'`` divides by
  their number as before). r is the SFM agent radius ``agent_radius`` (lightsfm's 0.35),
  not the physical body radius (``WorldConfig.ped_radius``, what the lidar sees and what
  collides): docs/pedestrians.md;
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

Implementation: each force is written once, as a scalar function compiled by numba
(``_desired``, ``_nearest_wall``, ``_point_repulsion``, ``_social``); the array API
below (``desired_force``, ``obstacle_force``, ``social_force_pair``, ``total_force``,
...) loops over them in compiled code. The world calls ``total_force`` ten times per
20 Hz step for up to 18 pedestrians: as numpy expressions that cost ~170 us a call
(per-op overhead on tiny arrays), compiled a few microseconds. ``cache=True`` keeps the
compiled code in ``__pycache__`` so sweeps and tests compile once per machine.
theta is computed as atan2(t x e, t . e) (= angle(e) - angle(t) wrapped to (-pi, pi],
with one atan2 and no wrap; atan2 is scale-invariant, so D and d stand for t and e).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit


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
    agent_radius: float = 0.35  # r of the obstacle term [m], lightsfm Agent::radius (not the body)
    # "max": cap |v| at max_speed after each update (paper: nominal 1.0, max 1.5);
    # "desired": cap at the pedestrian's own desired speed, as lightsfm's updatePosition.
    speed_cap: str = "max"
    # "sum": add the obstacle-point forces (lightsfm since 187f677); "mean": average them (before).
    obstacle_aggregation: str = "sum"


class SFMForces(NamedTuple):
    desired: np.ndarray  # (N, 2)
    obstacle: np.ndarray  # (N, 2)
    social: np.ndarray  # (N, 2)
    total: np.ndarray  # (N, 2)


_JIT = dict(cache=True, nogil=True)

# ----------------------------------------------------------------------------- scalar forces


@njit(**_JIT)
def _desired(px, py, vx, vy, gx, gy, v0, k_d, tau, goal_radius):
    """k_d (v0 e - v) / tau towards the goal beyond goal_radius, else -v / tau."""
    dx, dy = gx - px, gy - py
    dist = np.sqrt(dx * dx + dy * dy)
    if dist > goal_radius:
        return k_d * (dx / dist * v0 - vx) / tau, k_d * (dy / dist * v0 - vy) / tau
    return -vx / tau, -vy / tau


@njit(**_JIT)
def _nearest_wall(px, py, walls):
    """The nearest point on any segment of walls (W, 4) to (px, py)."""
    best, bx, by = np.inf, px, py
    for w in range(walls.shape[0]):
        ax, ay = walls[w, 0], walls[w, 1]
        ex, ey = walls[w, 2] - ax, walls[w, 3] - ay
        s = ((px - ax) * ex + (py - ay) * ey) / max(ex * ex + ey * ey, 1e-12)
        s = min(max(s, 0.0), 1.0)
        qx, qy = ax + s * ex, ay + s * ey
        d2 = (qx - px) ** 2 + (qy - py) ** 2
        if d2 < best:
            best, bx, by = d2, qx, qy
    return bx, by


@njit(**_JIT)
def _point_repulsion(px, py, ox, oy, radius, k_o, sigma):
    """k_o exp(-(|p - o| - r) / sigma) along (p - o) / |p - o|; zero at |p - o| = 0."""
    ax, ay = px - ox, py - oy
    dist = np.sqrt(ax * ax + ay * ay)
    if dist <= 0.0:
        return 0.0, 0.0
    m = k_o * np.exp(-(dist - radius) / sigma) / dist
    return m * ax, m * ay


@njit(**_JIT)
def _social(dx, dy, rvx, rvy, factor, lambda_, gamma, n, n_prime, swap):
    """Moussaid force on me from other: d = p_other - p_me, rv = v_me - v_other."""
    dist = np.sqrt(dx * dx + dy * dy)
    if dist <= 0.0:
        return 0.0, 0.0
    Dx, Dy = lambda_ * rvx + dx / dist, lambda_ * rvy + dy / dist
    dlen = np.sqrt(Dx * Dx + Dy * Dy)
    B = gamma * dlen
    if B <= 0.0:
        return 0.0, 0.0
    tx, ty = Dx / dlen, Dy / dlen
    ax, ay = (Dy, Dx) if swap else (Dx, Dy)
    theta = np.arctan2(ax * dy - ay * dx, ax * dx + ay * dy)
    base = -dist / B
    f_v = -factor * np.exp(base - (n_prime * B * theta) ** 2)
    f_th = -factor * np.sign(theta) * np.exp(base - (n * B * theta) ** 2)
    return f_v * tx - f_th * ty, f_v * ty + f_th * tx  # f_v t + f_theta leftnormal(t)


# ----------------------------------------------------------------------------- compiled loops


@njit(**_JIT)
def _desired_rows(pos, vel, goal, v0, k_d, tau, goal_radius):
    out = np.empty_like(pos)
    for i in range(pos.shape[0]):
        out[i, 0], out[i, 1] = _desired(pos[i, 0], pos[i, 1], vel[i, 0], vel[i, 1], goal[i, 0], goal[i, 1], v0[i],
                                        k_d, tau, goal_radius)
    return out


@njit(**_JIT)
def _nearest_wall_rows(pos, walls):
    out = np.empty_like(pos)
    for i in range(pos.shape[0]):
        out[i, 0], out[i, 1] = _nearest_wall(pos[i, 0], pos[i, 1], walls)
    return out


@njit(**_JIT)
def _obstacle_rows(pos, obs, valid, radius, k_o, sigma, mean):
    out = np.zeros_like(pos)
    for i in range(pos.shape[0]):
        cnt = 0
        for m in range(obs.shape[1]):
            if valid[i, m]:
                fx, fy = _point_repulsion(pos[i, 0], pos[i, 1], obs[i, m, 0], obs[i, m, 1], radius, k_o, sigma)
                out[i, 0] += fx
                out[i, 1] += fy
                cnt += 1
        if mean and cnt > 0:
            out[i, 0] /= cnt
            out[i, 1] /= cnt
    return out


@njit(**_JIT)
def _social_flat(d, rv, factor, lambda_, gamma, n, n_prime, swap):
    out = np.empty_like(d)
    for i in range(d.shape[0]):
        out[i, 0], out[i, 1] = _social(d[i, 0], d[i, 1], rv[i, 0], rv[i, 1], factor, lambda_, gamma, n, n_prime, swap)
    return out


@njit(**_JIT)
def _social_rows(pos, vel, factor, lambda_, gamma, n, n_prime):
    out = np.zeros_like(pos)
    for i in range(pos.shape[0]):
        for j in range(pos.shape[0]):
            if i != j:
                fx, fy = _social(pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], vel[i, 0] - vel[j, 0],
                                 vel[i, 1] - vel[j, 1], factor, lambda_, gamma, n, n_prime, False)
                out[i, 0] += fx
                out[i, 1] += fy
    return out


@njit(**_JIT)
def _all_forces(pos, vel, goal, v0, walls, robot, has_robot, radius, k_d, tau, goal_radius, k_o, sigma, mean,
                factor, lambda_, gamma, n, n_prime):
    """(desired, obstacle, social) (3, N, 2): the obstacle points are the nearest wall
    point and (has_robot) the robot centre."""
    out = np.zeros((3, pos.shape[0], 2))
    out[0] = _desired_rows(pos, vel, goal, v0, k_d, tau, goal_radius)
    for i in range(pos.shape[0]):
        wx, wy = _nearest_wall(pos[i, 0], pos[i, 1], walls)
        fx, fy = _point_repulsion(pos[i, 0], pos[i, 1], wx, wy, radius, k_o, sigma)
        if has_robot:
            rx, ry = _point_repulsion(pos[i, 0], pos[i, 1], robot[0], robot[1], radius, k_o, sigma)
            fx, fy = fx + rx, fy + ry
            if mean:
                fx, fy = fx / 2.0, fy / 2.0
        out[1, i, 0], out[1, i, 1] = fx, fy
    out[2] = _social_rows(pos, vel, factor, lambda_, gamma, n, n_prime)
    return out


@njit(**_JIT)
def _capped_velocities(vel, F, h, cap):
    """cap_speed(vel + F h, cap) row by row, the same float operations in the same order."""
    out = np.empty_like(vel)
    for i in range(vel.shape[0]):
        vx = vel[i, 0] + F[i, 0] * h
        vy = vel[i, 1] + F[i, 1] * h
        s = math.sqrt(vx * vx + vy * vy)
        scale = cap[i] / (s if s > 0 else 1.0) if s > cap[i] else 1.0
        out[i, 0], out[i, 1] = vx * scale, vy * scale
    return out


# ----------------------------------------------------------------------------- array API


def _rows(x) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1, 2))


def _mean_aggregation(cfg: SocialForceConfig) -> bool:
    if cfg.obstacle_aggregation not in ("mean", "sum"):
        raise ValueError(f"obstacle_aggregation must be mean|sum, got {cfg.obstacle_aggregation!r}")
    return cfg.obstacle_aggregation == "mean"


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
    pos = _rows(pos)
    v0 = np.ascontiguousarray(np.broadcast_to(np.asarray(desired_speed, float), (pos.shape[0],)))
    return _desired_rows(pos, _rows(vel), _rows(goal), v0, cfg.desired_factor, cfg.relaxation_time, cfg.goal_radius)


def nearest_wall_point(pos: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """The nearest point on any wall segment (W, 4) for each position: (N, 2)."""
    return _nearest_wall_rows(_rows(pos), np.ascontiguousarray(np.asarray(walls, float).reshape(-1, 4)))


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
    the sum (lightsfm) or the mean over valid points (``cfg.obstacle_aggregation``).
    """
    mean = _mean_aggregation(cfg)
    pos = _rows(pos)
    obs = np.ascontiguousarray(np.asarray(obstacles, float).reshape(pos.shape[0], -1, 2))
    valid = np.ones(obs.shape[:2], dtype=np.bool_) if valid is None else np.ascontiguousarray(valid, dtype=np.bool_)
    return _obstacle_rows(pos, obs, valid, float(radius), cfg.obstacle_factor, cfg.obstacle_sigma, mean)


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
    d = np.asarray(other_pos, float) - np.asarray(me_pos, float)
    rv = np.asarray(me_vel, float) - np.asarray(other_vel, float)
    if d.shape != rv.shape:
        d, rv = np.broadcast_arrays(d, rv)
    out = _social_flat(_rows(d), _rows(rv), float(factor), float(lambda_), float(gamma), float(n), float(n_prime),
                       bool(evaluator_atan2_swap))
    return out.reshape(d.shape)


def social_force(
    pos: np.ndarray,
    vel: np.ndarray,
    cfg: SocialForceConfig,
    factor: float | None = None,
) -> np.ndarray:
    """Total social force on each agent from all others, (N, 2). factor defaults to cfg."""
    return _social_rows(_rows(pos), _rows(vel), cfg.social_factor if factor is None else float(factor), cfg.lambda_,
                        cfg.gamma, cfg.n, cfg.n_prime)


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
    pos = _rows(pos)
    N = pos.shape[0]
    v0 = np.ascontiguousarray(np.broadcast_to(np.asarray(desired_speed, float), (N,)))
    robot = np.zeros(2) if robot_pos is None else np.asarray(robot_pos, float).reshape(2)
    f = _all_forces(pos, _rows(vel), _rows(goal), v0, np.ascontiguousarray(np.asarray(walls, float).reshape(-1, 4)),
                    robot, robot_pos is not None, float(radius), cfg.desired_factor, cfg.relaxation_time,
                    cfg.goal_radius, cfg.obstacle_factor, cfg.obstacle_sigma, _mean_aggregation(cfg),
                    cfg.social_factor, cfg.lambda_, cfg.gamma, cfg.n, cfg.n_prime)
    return SFMForces(f[0], f[1], f[2], f[0] + f[1] + f[2])


def substep_velocities(
    pos: np.ndarray,
    vel: np.ndarray,
    goal: np.ndarray,
    desired_speed: np.ndarray,
    walls: np.ndarray,
    robot_pos: np.ndarray,
    radius: float,
    cfg: SocialForceConfig,
    h: float,
    cap: np.ndarray,
) -> np.ndarray:
    """The pedestrians' velocities after one physics sub-step of length h: equal to
    ``cap_speed(vel + total_force(...).total * h, cap)`` bit for bit, in two compiled
    calls (the world calls it every sub-step). pos, vel, goal (N, 2) float64 contiguous;
    desired_speed, cap (N,); walls (W, 4); robot_pos (2,)."""
    return substep_rows(pos, vel, goal, desired_speed, walls, robot_pos, radius, force_params(cfg),
                        _mean_aggregation(cfg), h, cap)


def force_params(cfg: SocialForceConfig) -> np.ndarray:
    """The force constants ``substep_rows`` takes, in its order (float64 (10,)): desired
    factor, relaxation time, goal radius, obstacle factor and sigma, social factor, lambda,
    gamma, n, n'."""
    return np.array([cfg.desired_factor, cfg.relaxation_time, cfg.goal_radius, cfg.obstacle_factor, cfg.obstacle_sigma,
                     cfg.social_factor, cfg.lambda_, cfg.gamma, cfg.n, cfg.n_prime], dtype=np.float64)


@njit(**_JIT)
def substep_rows(pos, vel, goal, v0, walls, robot, radius, prm, mean, h, cap):
    """``substep_velocities`` in compiled code (callable from other compiled passes, e.g.
    the world's sub-step): prm from ``force_params``, mean the obstacle aggregation."""
    f = _all_forces(pos, vel, goal, v0, walls, robot, True, radius, prm[0], prm[1], prm[2], prm[3], prm[4], mean,
                    prm[5], prm[6], prm[7], prm[8], prm[9])
    return _capped_velocities(vel, f[0] + f[1] + f[2], h, cap)


def cap_speed(vel: np.ndarray, cap: np.ndarray | float) -> np.ndarray:
    """Scale each velocity row down to at most ``cap`` (N,) or scalar."""
    vel = np.asarray(vel, float).reshape(-1, 2)
    s = np.sqrt(vel[:, 0] ** 2 + vel[:, 1] ** 2)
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
    # the source as one (1, 2) row: the differences broadcast it over the agents
    F = social_force_pair(ap, av, np.asarray(src_pos, float).reshape(1, 2), np.asarray(src_vel, float).reshape(1, 2),
                          factor, lambda_, gamma, n, n_prime, evaluator_atan2_swap)
    return np.sqrt(F[:, 0] ** 2 + F[:, 1] ** 2)
