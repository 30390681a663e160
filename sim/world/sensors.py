"""Sensors: wheel odometry with the TRUE noise model, a 2-D lidar, pedestrian detections.

Odometry noise model (fixed; the localization filter is tuned against it, never this)
-------------------------------------------------------------------------------------
Once per control step k (period dt), with the *true* wheel motion of that step

    v_k = (forward distance rolled during the step) / dt     [m/s]
          (mean over the physics sub-steps of <body velocity, heading>; lateral motion
          from contacts is not seen by the wheels)
    w_k = (true yaw change during the step) / dt             [rad/s]

the measured twist is

    v_m = v_k + eps_v,   eps_v ~ N(0, sigma_v^2),  sigma_v = a_vv |v_k| + a_vw |w_k| + sigma_v_floor
    w_m = w_k + eps_w,   eps_w ~ N(0, sigma_w^2),  sigma_w = a_wv |v_k| + a_ww |w_k| + sigma_w_floor

with eps_v, eps_w independent of each other and white across steps (stds, not variances;
units: a_vv [-], a_vw [m/rad], a_wv [rad/m], a_ww [-], floors [m/s], [rad/s]). The odometry
pose integrates the measured twist with the midpoint rule, starting at the true start pose
(odom == map at t = 0):

    x += v_m dt cos(th + w_m dt / 2),  y += v_m dt sin(th + w_m dt / 2),  th += w_m dt

and ``Odometry.twist`` is (v_m, w_m). Per step, the translation increment has std
sigma_v dt and the rotation increment sigma_w dt. Defaults: a_vv 0.25, a_vw 0, a_wv 0.05,
a_ww 0.2, floors 0.002 — driving straight at 1 m/s for 36 s accumulates an along-track
std of 0.25 * 1 * sqrt(36 * 0.05) ~= 0.34 m and a heading std of 0.05 * sqrt(36 * 0.05) ~= 0.067 rad.

Lidar: ``beams`` rays from the robot centre, angles ``angle_min + i * 2 pi / beams``
relative to the heading (default angle_min = -pi), cast against the walls and the
pedestrian circles in one batch (the geometry pymunk's ``segment_query_first`` sees;
the robot's own body excluded). A hit
at r in [range_min, range_max) is reported as r + N(0, range_std^2), clipped to
[range_min, range_max]; no hit, or a hit closer than range_min, reads range_max.
Computed every ``round(1 / (rate_hz dt))`` control steps (from step 0); None otherwise.

Detections: every pedestrian whose true centre is within ``range`` of the true robot centre
(no occlusion) is reported at its true centre + N(0, std^2 I), with its id. Published every
``round(1 / (rate_hz dt))`` control steps; in between, an empty Detections (N = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ducct.messages import Detections, LaserScan, Odometry
from ducct.nanops import tmin  # NaN-propagating, as np.minimum


@dataclass
class OdometryConfig:
    a_vv: float = 0.25  # sigma_v per |v|
    a_vw: float = 0.0  # sigma_v per |w| [m/rad]
    a_wv: float = 0.05  # sigma_w per |v| [rad/m]
    a_ww: float = 0.2  # sigma_w per |w|
    sigma_v_floor: float = 0.002  # [m/s]
    sigma_w_floor: float = 0.002  # [rad/s]


@dataclass
class LidarConfig:
    beams: int = 360
    range_min: float = 0.12  # [m]
    range_max: float = 3.5  # [m]
    angle_min: float = -math.pi  # first beam, relative to the heading [rad]
    rate_hz: float = 10.0
    range_std: float = 0.01  # [m]


@dataclass
class DetectionConfig:
    std: float = 0.05  # [m] per axis
    range: float = 8.0  # [m]
    rate_hz: float = 20.0


def rate_period_steps(rate_hz: float, dt: float) -> int:
    """Control steps between two publications of a sensor at rate_hz (>= 1)."""
    if rate_hz <= 0:
        raise ValueError("rate_hz must be > 0")
    return max(1, int(round(1.0 / (rate_hz * dt))))


class WheelOdometry:
    """Integrates the noisy measured twist; see the module docstring for the model."""

    def __init__(self, cfg: OdometryConfig, start_pose: np.ndarray, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.pose = np.asarray(start_pose, dtype=float).copy()
        self.twist = np.zeros(2)

    def sigmas(self, v: float, w: float) -> tuple[float, float]:
        c = self.cfg
        sv = c.a_vv * abs(v) + c.a_vw * abs(w) + c.sigma_v_floor
        sw = c.a_wv * abs(v) + c.a_ww * abs(w) + c.sigma_w_floor
        return sv, sw

    def update(self, v_true: float, w_true: float, dt: float) -> None:
        sv, sw = self.sigmas(v_true, w_true)
        e = self.rng.normal(0.0, 1.0, 2)
        v = v_true + sv * e[0]
        w = w_true + sw * e[1]
        th = self.pose[2]
        mid = th + 0.5 * w * dt
        self.pose = np.array(
            [self.pose[0] + v * dt * math.cos(mid), self.pose[1] + v * dt * math.sin(mid), math.atan2(math.sin(th + w * dt), math.cos(th + w * dt))]
        )
        self.twist = np.array([v, w])

    def message(self, t: float) -> Odometry:
        return Odometry(t=t, pose=self.pose.copy(), twist=self.twist.copy())


class Lidar:
    """Planar lidar: batched ray casts against the map's wall segments and the
    pedestrian circles (the robot's own body is not seen).

    The walls' pymunk shapes are thick segments whose inner faces are exactly the map
    segments, and pedestrians are pymunk circles, so this is the geometry a pymunk
    ``segment_query_first`` with the lidar's filter sees (tests/world/test_sensors.py
    checks the two agree): a hit is the first crossing of a wall segment or the entry
    into a circle within [0, range_max]; a beam starting inside a circle does not see
    that circle (chipmunk's circle query reports entries only).
    """

    def __init__(self, cfg: LidarConfig, walls: np.ndarray, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.angles = cfg.angle_min + np.arange(cfg.beams) * (2.0 * math.pi / cfg.beams)
        w = np.asarray(walls, dtype=float).reshape(-1, 4)
        self._wa = w[:, :2]  # (W, 2) segment starts
        self._we = w[:, 2:] - w[:, :2]  # (W, 2) segment directions

    def true_ranges(self, pose: np.ndarray, circles: np.ndarray, radius: float) -> np.ndarray:
        """Noise-free ranges (range_max for no hit / too close), (B,).

        pose: (3,) sensor pose (map); circles: (N, 2) pedestrian centres; radius: theirs.
        """
        c = self.cfg
        a = self.angles + float(pose[2])
        dx, dy = np.cos(a), np.sin(a)  # (B,) unit beam directions
        px, py = float(pose[0]), float(pose[1])
        circles = np.ascontiguousarray(np.asarray(circles, dtype=float).reshape(-1, 2))
        r = np.empty_like(dx)
        _ray_ranges(dx, dy, px, py, self._wa, self._we, circles, float(radius), float(c.range_min), float(c.range_max), r)
        return r

    def _true_ranges_numpy(self, pose: np.ndarray, circles: np.ndarray, radius: float) -> np.ndarray:
        """``true_ranges`` as numpy array operations (the reference of ``_ray_ranges``)."""
        c = self.cfg
        a = self.angles + float(pose[2])
        dx, dy = np.cos(a), np.sin(a)  # (B,) unit beam directions
        px, py = float(pose[0]), float(pose[1])
        # walls: p + t d = a_w + s e_w, 0 <= s <= 1, t >= 0 (cross-product form)
        rx, ry = self._wa[:, 0] - px, self._wa[:, 1] - py  # (W,)
        ex, ey = self._we[:, 0], self._we[:, 1]
        den = dx[:, None] * ey - dy[:, None] * ex  # (B, W)
        safe = np.where(den != 0.0, den, 1.0)
        t = (rx * ey - ry * ex) / safe
        u = (rx * dy[:, None] - ry * dx[:, None]) / safe
        t = np.where((den != 0.0) & (u >= 0.0) & (u <= 1.0) & (t >= 0.0), t, np.inf)
        r = t.min(axis=1)
        circles = np.asarray(circles, dtype=float).reshape(-1, 2)
        if circles.shape[0]:
            fx, fy = px - circles[:, 0], py - circles[:, 1]  # (N,) centre -> sensor
            b = dx[:, None] * fx + dy[:, None] * fy  # (B, N)
            cc = fx * fx + fy * fy - radius * radius  # (N,) > 0 outside the circle
            disc = b * b - cc
            tc = -b - np.sqrt(np.maximum(disc, 0.0))  # entry point
            tc = np.where((disc >= 0.0) & (tc >= 0.0), tc, np.inf)
            r = np.minimum(r, tc.min(axis=1))
        r = np.minimum(r, c.range_max)
        r[r < c.range_min] = c.range_max
        return r

    def scan(self, pose: np.ndarray, t: float, circles: np.ndarray, radius: float) -> LaserScan:
        c = self.cfg
        r = self.true_ranges(pose, circles, radius)
        hit = r < c.range_max
        noise = self.rng.normal(0.0, c.range_std, r.shape)
        r = np.where(hit, np.clip(r + noise, c.range_min, c.range_max), c.range_max)
        return LaserScan(t=t, angles=self.angles.copy(), ranges=r, range_min=c.range_min, range_max=c.range_max)


@njit(cache=True, nogil=True, error_model="numpy")  # x / 0 -> inf / nan, as numpy and torch
def _ray_ranges(dx, dy, px, py, wa, we, circles, radius, range_min, range_max, r):  # pragma: no cover - compiled
    """``Lidar.true_ranges`` beam by beam into r (B,), the float64 operations of its numpy
    form in the same order (the beam directions dx, dy come from numpy's cos / sin):
    the first wall crossing (cross-product form) and circle entry, capped at range_max,
    range_max below range_min."""
    inf = np.inf
    rr = radius * radius
    for i in range(dx.shape[0]):
        best = inf
        for w in range(wa.shape[0]):
            rx, ry = wa[w, 0] - px, wa[w, 1] - py
            ex, ey = we[w, 0], we[w, 1]
            den = dx[i] * ey - dy[i] * ex
            safe = den if den != 0.0 else 1.0
            t = (rx * ey - ry * ex) / safe
            u = (rx * dy[i] - ry * dx[i]) / safe
            if not (den != 0.0 and u >= 0.0 and u <= 1.0 and t >= 0.0):
                t = inf
            best = t if w == 0 else tmin(best, t)
        if circles.shape[0]:
            first = inf
            for j in range(circles.shape[0]):
                fx, fy = px - circles[j, 0], py - circles[j, 1]
                b = dx[i] * fx + dy[i] * fy
                cc = fx * fx + fy * fy - rr
                disc = b * b - cc
                tc = -b - math.sqrt(max(disc, 0.0))
                if not (disc >= 0.0 and tc >= 0.0):
                    tc = inf
                first = tc if j == 0 else tmin(first, tc)
            best = tmin(best, first)
        best = tmin(best, range_max)
        r[i] = range_max if best < range_min else best


class PedestrianDetector:
    """True centre + Gaussian noise, range-gated, associated by id."""

    def __init__(self, cfg: DetectionConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng

    def detect(self, robot_xy: np.ndarray, ids: np.ndarray, pos: np.ndarray, t: float) -> Detections:
        pos = np.asarray(pos, dtype=float).reshape(-1, 2)
        ids = np.asarray(ids, dtype=int).reshape(-1)
        d = np.sqrt(np.sum((pos - np.asarray(robot_xy, float).reshape(1, 2)) ** 2, axis=1))
        keep = d <= self.cfg.range
        noise = self.rng.normal(0.0, self.cfg.std, (int(keep.sum()), 2))
        return Detections(t=t, ids=ids[keep].copy(), positions=pos[keep] + noise, std=self.cfg.std)

    def empty(self, t: float) -> Detections:
        return Detections(t=t, ids=np.zeros(0, dtype=int), positions=np.zeros((0, 2)), std=self.cfg.std)
