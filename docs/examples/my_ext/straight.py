"""A controller of the user's: drive straight at the goal at a constant speed.

No rollouts, no critics, no risk: it returns ``CycleRecord.plan_only`` (K = 0), and the
log and the viewer show its planned trajectory and nothing else.
"""

from dataclasses import dataclass

import numpy as np
import torch

from ducct.messages import CycleRecord, PlannerInput
from ducct.planning.controller import ControllerConfig


@dataclass
class StraightConfig(ControllerConfig):
    """Our controller keys (the platform reads the horizon controller.mppi.T / dt and the
    collision distances controller.risk.l_robot / l_person from them) plus this one's."""

    speed: float = 0.8  # [m/s] cruise speed
    heading_gain: float = 2.0  # [1/s] w = gain * heading error

    def __post_init__(self):
        super().__post_init__()
        if not self.speed > 0:
            raise ValueError(f"controller.speed must be > 0, got {self.speed}")


class StraightToGoal:
    Config = StraightConfig  # the schema of the controller group when this class is its _target_

    def __init__(self, cfg: StraightConfig, goal, device):
        self.cfg, self.goal, self.device = cfg, np.asarray(goal, float)[:2], device
        self.critics = []  # no cost terms

    def command(self, pose: np.ndarray) -> np.ndarray:
        """(v, w) towards the goal from pose (x, y, yaw), within the robot's limits."""
        dx, dy = self.goal - pose[:2]
        err = np.arctan2(np.sin(np.arctan2(dy, dx) - pose[2]), np.cos(np.arctan2(dy, dx) - pose[2]))
        m = self.cfg.mppi
        v = min(self.cfg.speed, m.v_max) * max(np.cos(err), 0.0)
        w = float(np.clip(self.cfg.heading_gain * err, -m.w_max, m.w_max))
        return np.array([v, w])

    def step(self, inp: PlannerInput):
        T, dt = self.cfg.mppi.T, self.cfg.mppi.dt
        states, controls = [np.asarray(inp.belief.mean, float)], []
        for _ in range(T):  # the plan: this command law rolled out on the unicycle
            x = states[-1]
            u = self.command(x)
            controls.append(u)
            states.append(x + dt * np.array([u[0] * np.cos(x[2]), u[0] * np.sin(x[2]), u[1]]))
        record = CycleRecord.plan_only(torch.as_tensor(np.array(states)), torch.as_tensor(np.array(controls)))
        return controls[0].astype(np.float64), record

    def reset(self):
        pass

    def set_path(self, path):
        pass  # straight to the goal: the navigator's plan is not followed

    def set_risk_threshold(self, threshold):
        pass  # no chance constraint
