"""Synthetic world for the estimation tests (no sim dependency).

A robot driving the 40 x 6 m corridor, wheel odometry with a known noise model, an
analytic lidar of the rectangle, and waypoint-following pedestrians with white-noise
acceleration. Everything seeded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ducct.estimation.motion_model import angle_diff
from ducct.messages import CorridorMap, Detections, LaserScan, Odometry


def rect_ranges(pose, angles, L=40.0, W=6.0):
    """Exact ray-rectangle ranges from inside the rectangle [0,L]x[0,W]."""
    x, y, th = pose
    a = th + np.asarray(angles)
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(c > 1e-12, (L - x) / c, np.where(c < -1e-12, -x / c, np.inf))
        ty = np.where(s > 1e-12, (W - y) / s, np.where(s < -1e-12, -y / s, np.inf))
    return np.minimum(tx, ty)


@dataclass
class SynthOdomNoise:
    """Per control step: trans noise var = k_trans*|d|, yaw noise var = k_rot_trans*|d| +
    k_rot_rot*|dyaw| (random walks in distance travelled)."""

    k_trans: float = 0.056
    k_rot_trans: float = 0.002
    k_rot_rot: float = 0.01


class SynthRobotWorld:
    def __init__(self, rng, v=0.8, dt=0.05, noise=SynthOdomNoise(), lidar_std=0.01,
                 n_beams=360, range_min=0.12, range_max=3.5, weave=0.0):
        self.rng, self.v, self.dt, self.noise = rng, v, dt, noise
        self.lidar_std, self.range_min, self.range_max = lidar_std, range_min, range_max
        self.angles = np.linspace(-np.pi, np.pi, n_beams, endpoint=False)
        self.map = CorridorMap.rectangle(40.0, 6.0)
        self.pose = np.array([2.0, 3.0, 0.0])
        self.odom = self.pose.copy()
        self.t = 0.0
        self.weave = weave

    def scan(self):
        r = rect_ranges(self.pose, self.angles) + self.lidar_std * self.rng.standard_normal(self.angles.size)
        r = np.where((r > self.range_max) | (r < self.range_min), self.range_max, r)
        return LaserScan(self.t, self.angles, r, self.range_min, self.range_max)

    def frame(self):
        return Odometry(self.t, self.odom.copy(), np.array([self.v, 0.0])), self.scan()

    def step(self):
        w = self.weave * np.sin(0.5 * self.t)
        d, dyaw = self.v * self.dt, w * self.dt
        th = self.pose[2]
        self.pose = self.pose + np.array([d * np.cos(th), d * np.sin(th), dyaw])
        n = self.noise
        dn = d + np.sqrt(n.k_trans * abs(d)) * self.rng.standard_normal()
        dyn = dyaw + np.sqrt(n.k_rot_trans * abs(d) + n.k_rot_rot * abs(dyaw)) * self.rng.standard_normal()
        tho = self.odom[2]
        self.odom = self.odom + np.array([dn * np.cos(tho), dn * np.sin(tho), 0.0])
        self.odom[2] = angle_diff(self.odom[2] + dyn, 0.0)
        self.t += self.dt
        return self.frame()
