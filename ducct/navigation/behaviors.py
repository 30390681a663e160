"""nav2_behaviors' Spin, BackUp (DriveOnHeading backwards) and Wait, and the local
collision checker they stop on.

Each behaviour is started (``start``: Nav2's onRun) and then cycled at the behaviour
server's ``cycle_frequency`` (bringup 10 Hz: a new command every 0.1 s, held in between,
at the 20 Hz control steps). Poses are the odometry's (the behaviours' local_frame is
odom). ``cycle`` returns (status, command (2,)), status in running / success / failure
and a reason (collision_ahead, timeout).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ducct.messages import LaserScan


@dataclass
class BehaviorConfig:
    """nav2_bringup ``behavior_server`` (Jazzy) and the BT's arguments
    (navigate_to_pose_w_replanning_and_recovery.xml): cycle_frequency [Hz],
    simulate_ahead_time [s], rotational velocity limits [rad/s] and acceleration
    [rad/s^2]; spin_dist [rad], backup_dist [m], backup_speed [m/s], wait_duration [s];
    time_allowance [s] (the Spin / BackUp BT nodes' default)."""

    cycle_frequency: float = 10.0  # behaviour server: a new command this often [Hz]
    simulate_ahead_time: float = 2.0  # Spin / BackUp collision check looks this far ahead [s]
    max_rotational_vel: float = 1.0  # Spin's speed cap [rad/s]
    min_rotational_vel: float = 0.4  # Spin's speed floor [rad/s]
    rotational_acc_lim: float = 3.2  # Spin's deceleration profile sqrt(2 a remaining) [rad/s^2]
    spin_dist: float = 1.57  # the BT's Spin: angle to turn [rad]
    backup_dist: float = 0.30  # the BT's BackUp: distance to drive back [m]
    backup_speed: float = 0.15  # the BT's BackUp: speed [m/s]
    wait_duration: float = 5.0  # the BT's Wait [s]
    time_allowance: float = 10.0  # Spin / BackUp fail (timeout) after this long [s]

    def __post_init__(self):
        for key in ("cycle_frequency", "simulate_ahead_time", "max_rotational_vel", "min_rotational_vel",
                    "rotational_acc_lim", "spin_dist", "backup_dist", "backup_speed", "wait_duration",
                    "time_allowance"):
            if not getattr(self, key) > 0:
                raise ValueError(f"navigator.behavior.{key} must be > 0, got {getattr(self, key)}")
        if self.min_rotational_vel > self.max_rotational_vel:
            raise ValueError("navigator.behavior.min_rotational_vel must be <= max_rotational_vel")


class LocalCollisionChecker:
    """The local costmap as the behaviours see it: the latest scan's hits (robot frame).

    A pose (dx, dy) relative to the robot at the scan is in collision when a hit lies
    within ``robot_radius`` of it (Nav2: a lethal cell under the circular footprint)."""

    def __init__(self, robot_radius: float):
        self.robot_radius = float(robot_radius)
        self.hits = np.zeros((0, 2))

    def update(self, scan: LaserScan | None) -> None:
        if scan is None:
            return
        r = np.asarray(scan.ranges, float)
        keep = (r < scan.range_max) & (r >= scan.range_min)
        a = np.asarray(scan.angles, float)[keep]
        self.hits = np.stack((r[keep] * np.cos(a), r[keep] * np.sin(a)), axis=1)

    def clear(self) -> None:
        """ClearEntireCostmap on the local costmap: no marks until the next scan."""
        self.hits = np.zeros((0, 2))

    def collision_free(self, poses: np.ndarray) -> bool:
        """poses (P, 2) robot-frame centres -> whether none is in collision."""
        if not len(self.hits) or not len(poses):
            return True
        d2 = ((poses[:, None, :] - self.hits[None, :, :]) ** 2).sum(-1)
        return bool((d2 > self.robot_radius ** 2).all())


class Behavior:
    """Common timing: a command per cycle (1 / cycle_frequency), held between cycles."""

    kind = "behavior"

    def __init__(self, cfg: BehaviorConfig, checker: LocalCollisionChecker):
        self.cfg, self.checker = cfg, checker
        self.next_cycle = -math.inf
        self.cmd = np.zeros(2)
        self.reason = ""

    def start(self, t: float, odom_pose: np.ndarray) -> None:
        self.t_start, self.next_cycle, self.cmd, self.reason = t, t, np.zeros(2), ""
        self._start(np.asarray(odom_pose, float))

    def cycle(self, t: float, odom_pose: np.ndarray) -> tuple[str, np.ndarray]:
        if t + 1e-9 < self.next_cycle:
            return "running", self.cmd
        self.next_cycle += 1.0 / self.cfg.cycle_frequency
        status, cmd = self._cycle(t, np.asarray(odom_pose, float))
        self.cmd = cmd if status == "running" else np.zeros(2)  # stopRobot() on every exit
        return status, self.cmd

    def _fail(self, reason: str) -> tuple[str, np.ndarray]:
        self.reason = reason
        return "failure", np.zeros(2)

    def _timed_out(self, t: float) -> bool:
        return t - self.t_start > self.cfg.time_allowance + 1e-9

    def _start(self, pose: np.ndarray) -> None:
        raise NotImplementedError

    def _cycle(self, t: float, pose: np.ndarray) -> tuple[str, np.ndarray]:
        raise NotImplementedError


class Spin(Behavior):
    """nav2_behaviors/plugins/spin.cpp: turn ``spin_dist`` (counter-clockwise for > 0)."""

    kind = "spin"

    def _start(self, pose):
        self.prev_yaw, self.relative_yaw = pose[2], 0.0

    def _cycle(self, t, pose):
        if self._timed_out(t):
            return self._fail("timeout")
        delta = math.remainder(pose[2] - self.prev_yaw, 2 * math.pi)
        self.relative_yaw += delta
        self.prev_yaw = pose[2]
        remaining = abs(self.cfg.spin_dist) - abs(self.relative_yaw)
        if remaining < 1e-6:
            return "success", np.zeros(2)
        w = min(max(math.sqrt(2 * self.cfg.rotational_acc_lim * remaining), self.cfg.min_rotational_vel),
                self.cfg.max_rotational_vel)
        w = math.copysign(w, self.cfg.spin_dist)
        # Spin::isCollisionFree: poses turned by w k / f, k = 0, 1, ... while that stays below the
        # yaw turned so far (Nav2's bound, as written); a circular footprint turns in place
        n = int(self.cfg.cycle_frequency * self.cfg.simulate_ahead_time)
        k = np.arange(n)
        k = k[np.abs(w * k / self.cfg.cycle_frequency) < abs(self.relative_yaw)]
        if not self.checker.collision_free(np.zeros((len(k), 2))):
            return self._fail("collision_ahead")
        return "running", np.array([0.0, w])


class BackUp(Behavior):
    """nav2_behaviors DriveOnHeading with BackUp's negative target: ``backup_dist`` at
    ``backup_speed`` straight back."""

    kind = "backup"

    def _start(self, pose):
        self.initial = pose[:2].copy()

    def _cycle(self, t, pose):
        if self._timed_out(t):
            return self._fail("timeout")
        distance = float(np.linalg.norm(pose[:2] - self.initial))
        if distance >= self.cfg.backup_dist:
            return "success", np.zeros(2)
        speed = -abs(self.cfg.backup_speed)
        # DriveOnHeading::isCollisionFree: the poses speed k / f ahead, k = 0, 1, ... while that
        # is short of the distance still to go (k = 0 is the pose now)
        n = int(self.cfg.cycle_frequency * self.cfg.simulate_ahead_time)
        s = speed * np.arange(n) / self.cfg.cycle_frequency
        s = s[self.cfg.backup_dist - distance - np.abs(s) > 0]
        if not self.checker.collision_free(np.stack((s, np.zeros_like(s)), axis=1)):
            return self._fail("collision_ahead")
        return "running", np.array([speed, 0.0])


class Wait(Behavior):
    """nav2_behaviors/plugins/wait.cpp: no command for ``wait_duration``."""

    kind = "wait"

    def _start(self, pose):
        pass

    def _cycle(self, t, pose):
        if t - self.t_start >= self.cfg.wait_duration - 1e-9:
            return "success", np.zeros(2)
        return "running", np.zeros(2)
