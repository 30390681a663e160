"""The differential-drive robot as a pymunk body.

Drive model (applied before every physics sub-step of length h):

* the command (v, omega) is clipped to ``[v_min, v_max]`` x ``[-w_max, w_max]``;
* the current forward speed is read from the body *after* the previous sub-step's
  contacts, ``v_cur = <body.velocity, u>`` with u the heading at which that sub-step's
  velocity was set (so free driving loses nothing to the in-step rotation), and moved towards the command by at
  most ``lin_accel * h``; the yaw rate likewise by at most ``ang_accel * h``;
* the body velocity is then set to ``v_new * heading`` — the wheels allow no sideways
  slip, so any lateral velocity a contact left is removed by the wheels at the next
  sub-step (the *displacement* the contact caused stays: nothing is teleported back).

Contacts are solved by pymunk inside the sub-step: driving into a wall or a pedestrian
stops (or deflects) the body, and the next sub-step's ramp starts from that stopped speed.
Friction is zero on all shapes, so contacts on the circular body exert no torque.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk


@dataclass
class RobotConfig:
    v_max: float = 1.0  # [m/s]
    v_min: float = -1.0  # [m/s] (hardware limit; planners impose their own)
    w_max: float = 1.8  # [rad/s]
    lin_accel: float = 2.5  # [m/s^2]
    ang_accel: float = 3.2  # [rad/s^2]
    radius: float = 0.2  # physical body radius [m] (planning uses l_robot = 0.3)
    mass: float = 20.0  # [kg]; pedestrians are 70 kg


class DiffDriveRobot:
    """A circular dynamic pymunk body driven by velocity commands within acceleration limits."""

    def __init__(
        self,
        space: pymunk.Space,
        cfg: RobotConfig,
        pose: np.ndarray,
        shape_filter: pymunk.ShapeFilter | None = None,
    ) -> None:
        self.cfg = cfg
        moment = pymunk.moment_for_circle(cfg.mass, 0.0, cfg.radius)
        self.body = pymunk.Body(cfg.mass, moment)
        self.body.position = (float(pose[0]), float(pose[1]))
        self.body.angle = float(pose[2])
        self.shape = pymunk.Circle(self.body, cfg.radius)
        self.shape.friction = 0.0
        self.shape.elasticity = 0.0
        if shape_filter is not None:
            self.shape.filter = shape_filter
        space.add(self.body, self.shape)
        self.cmd = np.zeros(2)
        # the heading along which the body velocity was last set (the wheels' direction
        # during the last sub-step; the body rotates by omega*h within the sub-step)
        self._drive_dir = self.heading

    def set_command(self, cmd: np.ndarray) -> None:
        c = np.asarray(cmd, dtype=float).reshape(2)
        if not np.all(np.isfinite(c)):
            c = np.zeros(2)  # a NaN command is treated as "stop"
        self.cmd = np.array(
            [np.clip(c[0], self.cfg.v_min, self.cfg.v_max), np.clip(c[1], -self.cfg.w_max, self.cfg.w_max)]
        )

    @property
    def heading(self) -> tuple[float, float]:
        a = self.body.angle
        return math.cos(a), math.sin(a)

    def forward_speed(self) -> float:
        """Body velocity along the wheels' direction of the last sub-step [m/s]."""
        c, s = self._drive_dir
        vx, vy = self.body.velocity
        return vx * c + vy * s

    def apply_drive(self, h: float) -> None:
        """Ramp the body velocity towards the command for one sub-step of length h."""
        vx, vy, w = self.drive(h, self.body.velocity, self.body.angle, self.body.angular_velocity)
        self.body.velocity = (vx, vy)
        self.body.angular_velocity = w

    def drive(self, h: float, velocity, angle: float, angular_velocity: float) -> tuple[float, float, float]:
        """The body velocity (vx, vy, omega) after one sub-step of length h of ramping
        towards the command, from the body state (velocity (2,), angle, omega); the
        caller writes it into the body (``apply_drive``, or the world's batched write)."""
        c, s = self._drive_dir
        v_cur = velocity[0] * c + velocity[1] * s  # forward speed along the last sub-step's wheels
        dv = self.cfg.lin_accel * h
        dw = self.cfg.ang_accel * h
        v = v_cur + min(max(self.cmd[0] - v_cur, -dv), dv)
        w = angular_velocity + min(max(self.cmd[1] - angular_velocity, -dw), dw)
        c, s = math.cos(angle), math.sin(angle)
        self._drive_dir = (c, s)
        return v * c, v * s, w

    @property
    def pose(self) -> np.ndarray:
        x, y = self.body.position
        a = math.atan2(math.sin(self.body.angle), math.cos(self.body.angle))
        return np.array([x, y, a])

    @property
    def twist(self) -> np.ndarray:
        """True (forward speed, yaw rate) of the body now."""
        return np.array([self.forward_speed(), self.body.angular_velocity])
