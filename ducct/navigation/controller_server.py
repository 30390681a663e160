"""nav2_controller's controller server around the MPPI controller: the progress checker,
the goal checker and the failure tolerance that turn controller cycles into FollowPath's
outcome (nav2_controller/src/controller_server.cpp, plugins/simple_*_checker.cpp, Jazzy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class ControllerServerConfig:
    """nav2_bringup ``controller_server`` (Jazzy): progress_checker required_movement_radius
    [m] and movement_time_allowance [s]; general_goal_checker xy_goal_tolerance [m],
    yaw_goal_tolerance [rad], stateful. (failure_tolerance is controller.failure_tolerance_s.)"""

    required_movement_radius: float = 0.5  # progress checker: the robot must leave this radius [m]
    movement_time_allowance: float = 10.0  # progress checker: ... within this long, else FollowPath fails [s]
    xy_goal_tolerance: float = 0.25  # goal checker: believed position this close to the goal [m]
    yaw_goal_tolerance: float = 0.25  # goal checker: believed yaw this close to the goal's [rad]
    stateful: bool = True  # goal checker: once the position is in, only the yaw is checked

    def __post_init__(self):
        for key in ("required_movement_radius", "movement_time_allowance", "xy_goal_tolerance", "yaw_goal_tolerance"):
            if not getattr(self, key) > 0:
                raise ValueError(f"navigator.controller_server.{key} must be > 0, got {getattr(self, key)}")


class ProgressChecker:
    """SimpleProgressChecker: fails once the robot has stayed within
    ``required_movement_radius`` of its baseline pose for more than
    ``movement_time_allowance``; moving out of that radius resets the baseline."""

    def __init__(self, radius: float, allowance: float):
        self.radius, self.allowance = float(radius), float(allowance)
        self.reset()

    def reset(self) -> None:
        self.baseline: np.ndarray | None = None
        self.baseline_t = 0.0

    def check(self, t: float, pose: np.ndarray) -> bool:
        xy = np.asarray(pose, float)[:2]
        if self.baseline is None or float(np.linalg.norm(xy - self.baseline)) > self.radius:
            self.baseline, self.baseline_t = xy.copy(), t
            return True
        return not (t - self.baseline_t > self.allowance + 1e-9)


class GoalChecker:
    """SimpleGoalChecker (stateful): xy within ``xy_tol`` (latched when stateful), then the
    yaw within ``yaw_tol``; ``reset`` on every new path (ControllerServer::setPlannerPath)."""

    def __init__(self, xy_tol: float, yaw_tol: float, stateful: bool = True):
        self.xy_tol, self.yaw_tol, self.stateful = float(xy_tol), float(yaw_tol), bool(stateful)
        self.reset()

    def reset(self) -> None:
        self.check_xy = True

    def reached(self, pose: np.ndarray, goal: np.ndarray) -> bool:
        pose, goal = np.asarray(pose, float), np.asarray(goal, float)
        if self.check_xy:
            if float(np.sum((pose[:2] - goal[:2]) ** 2)) > self.xy_tol ** 2:
                return False
            if self.stateful:
                self.check_xy = False
        return abs(math.remainder(pose[2] - goal[2], 2 * math.pi)) <= self.yaw_tol
