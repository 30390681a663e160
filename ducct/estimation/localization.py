"""AMCL-like particle-filter localization (paper Sec. III-A, docs/design.md §6).

A fixed-size particle filter in the style of Nav2 AMCL:

* motion: the odometry motion model (``motion_model.py``) with the calibration's
  alpha_1..5 times ``alpha_scale`` (a units mapping from the calibration table's alphas to
  this simulator's odometry noise, derived in conf/localization/amcl.yaml), applied to
  the odometry increment accumulated since the last filter update;
* measurement: the likelihood-field model (``likelihood_field.py``) against the known
  corridor walls, Nav2's parameters (z_hit 0.5, z_rand 0.5, sigma_hit 0.2, 60 beams);
* update only when the odometry moved more than ``update_min_d`` in x or y, or
  ``update_min_a`` in yaw since the last update (Nav2's per-axis test), plus one
  forced update on the first scan after initialisation (Nav2 does the same);
* resampling every ``resample_interval`` updates with one of filterpy's resampling
  functions (systematic by default), seeded from the localizer's own generator;
* published belief: weighted mean (circular mean for yaw) and covariance as Nav2
  publishes it: weighted xy covariance, circular variance -2 ln(R) for yaw, no
  xy-yaw terms.

Between filter updates the pose handed to the planner follows odometry from the last
estimate, as Nav2's map->odom transform does: pose = est (+) (odom_ref^-1 (+) odom_now);
the covariance stays the last published one.

Decisions: a fixed particle count (1000; no KLD adaptation -- the corridor belief is
unimodal and the along-corridor spread reaches metres, which needs the particles
throughout); no recovery (alpha_slow = alpha_fast = 0 as Nav2's defaults); the sensor
sits at the robot centre (messages.LaserScan).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from filterpy import monte_carlo

from ducct.estimation.calibration import LocalizationCalibration
from ducct.estimation.likelihood_field import beam_subset, cached_field, likelihood_field_weights
from ducct.estimation.motion_model import MOTION_MODELS, angle_diff
from ducct.messages import CorridorMap, LaserScan, Odometry, PoseBelief

RESAMPLERS = {
    "systematic": monte_carlo.systematic_resample,
    "stratified": monte_carlo.stratified_resample,
    "residual": monte_carlo.residual_resample,
    "multinomial": monte_carlo.multinomial_resample,
}


def _default_initial_cov() -> list[float]:
    return [0.0025, 0.0025, 0.0009]


def _default_alpha_scale() -> list[float]:
    return [0.05, 1e-3, 0.025, 0.005, 1e-3]


@dataclass
class AmclConfig:
    """Particle-filter settings (Nav2 AMCL names where one exists)."""

    n_particles: int = 1000
    model_type: str = "differential"  # differential | omni
    update_min_d: float = 0.25  # [m] per axis, as Nav2
    update_min_a: float = 0.2  # [rad]
    resample_interval: int = 1
    resample_method: str = "systematic"  # a filterpy.monte_carlo *_resample function
    z_hit: float = 0.5
    z_rand: float = 0.5
    sigma_hit: float = 0.2
    max_beams: int = 60
    beam_combination: str = "cube_sum"  # cube_sum (Nav2: p = 1 + sum pz^3) | product
    laser_likelihood_max_dist: float = 2.0
    laser_min_range: float = -1.0  # <= 0: use the scan's range_min
    laser_max_range: float = -1.0  # <= 0: use the scan's range_max
    field_resolution: float = 0.025  # [m] likelihood-field grid
    # diagonal of the initial particle covariance (x, y in m^2, yaw in rad^2); the filter
    # starts at the true start pose, so this is small (Nav2's 0.25 m^2 would dwarf the drift)
    initial_cov: list[float] = field(default_factory=_default_initial_cov)
    # units mapping: the motion model uses alpha_i * alpha_scale_i (conf/localization/amcl.yaml
    # derives the values from the simulator's odometry noise)
    alpha_scale: list[float] = field(default_factory=_default_alpha_scale)
    force_first_update: bool = True

    def __post_init__(self) -> None:
        if int(self.n_particles) < 1:
            raise ValueError(f"localization.amcl.n_particles = {self.n_particles} must be >= 1")
        if self.model_type not in MOTION_MODELS:
            raise ValueError(
                f"localization.amcl.model_type = {self.model_type!r}; expected one of {sorted(MOTION_MODELS)}"
            )
        if self.resample_method not in RESAMPLERS:
            raise ValueError(
                f"localization.amcl.resample_method = {self.resample_method!r}; expected one of {sorted(RESAMPLERS)}"
            )
        for k in ("update_min_d", "update_min_a", "sigma_hit", "laser_likelihood_max_dist", "field_resolution"):
            if not float(getattr(self, k)) > 0:
                raise ValueError(f"localization.amcl.{k} = {getattr(self, k)} must be > 0")
        for k in ("z_hit", "z_rand"):
            if float(getattr(self, k)) < 0:
                raise ValueError(f"localization.amcl.{k} = {getattr(self, k)} must be >= 0")
        if int(self.resample_interval) < 1:
            raise ValueError(f"localization.amcl.resample_interval = {self.resample_interval} must be >= 1")
        if int(self.max_beams) < 2:
            raise ValueError(f"localization.amcl.max_beams = {self.max_beams} must be >= 2")
        c = np.asarray(list(self.initial_cov), dtype=float)
        if c.shape != (3,) or np.any(~np.isfinite(c)) or np.any(c < 0):
            raise ValueError(
                f"localization.amcl.initial_cov = {list(self.initial_cov)} must be 3 non-negative variances"
            )
        self.initial_cov = [float(v) for v in c]
        sc = np.asarray(list(self.alpha_scale), dtype=float)
        if sc.shape != (5,) or np.any(~np.isfinite(sc)) or np.any(sc <= 0):
            raise ValueError(
                f"localization.amcl.alpha_scale = {list(self.alpha_scale)} must be 5 positive numbers"
            )
        self.alpha_scale = [float(v) for v in sc]


def se2_compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a (+) b for poses (3,)."""
    c, s = np.cos(a[2]), np.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], angle_diff(a[2] + b[2], 0.0)])


def se2_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a^-1 (+) b: pose b expressed in the frame of a."""
    c, s = np.cos(a[2]), np.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, angle_diff(b[2] - a[2], 0.0)])


def particle_stats(particles: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nav2's cluster statistics: mean (3,), cov (3, 3) with circular variance for yaw."""
    w = weights / weights.sum()
    mx, my = w @ particles[:, 0], w @ particles[:, 1]
    mc, ms = w @ np.cos(particles[:, 2]), w @ np.sin(particles[:, 2])
    dx, dy = particles[:, 0] - mx, particles[:, 1] - my
    cov = np.zeros((3, 3))
    cov[0, 0] = w @ (dx * dx)
    cov[1, 1] = w @ (dy * dy)
    cov[0, 1] = cov[1, 0] = w @ (dx * dy)
    R = min(float(np.hypot(mc, ms)), 1.0)
    cov[2, 2] = -2.0 * np.log(max(R, 1e-300))
    return np.array([mx, my, np.arctan2(ms, mc)]), cov


class AmclLocalizer:
    """Particle-filter localizer. ``update`` is called every control step."""

    def __init__(
        self,
        cfg: AmclConfig,
        calib: LocalizationCalibration,
        corridor: CorridorMap,
        initial_pose: np.ndarray,
        rng: np.random.Generator,
    ) -> None:
        cfg = getattr(cfg, "amcl", cfg)  # the localization group's config (built by the stack) holds it
        self.cfg = cfg
        self.calib = calib
        # effective motion-model coefficients: calibration alpha times the units mapping
        self.alpha = np.asarray(calib.alpha, dtype=float) * np.asarray(cfg.alpha_scale, dtype=float)
        self.rng = rng
        self.field = cached_field(corridor, cfg.field_resolution, cfg.laser_likelihood_max_dist)
        self._motion = MOTION_MODELS[cfg.model_type]
        self._resample = RESAMPLERS[cfg.resample_method]
        n = int(cfg.n_particles)
        pose0 = np.asarray(initial_pose, dtype=float).reshape(3)
        std0 = np.sqrt(np.asarray(cfg.initial_cov, dtype=float))
        self.particles = pose0 + rng.standard_normal((n, 3)) * std0
        self.particles[:, 2] = angle_diff(self.particles[:, 2], 0.0)
        self.weights = np.full(n, 1.0 / n)
        self.est_mean = pose0.copy()
        self.est_cov = np.diag(np.asarray(cfg.initial_cov, dtype=float))
        self._odom_ref: np.ndarray | None = None  # odom pose at the last filter update
        self._force = bool(cfg.force_first_update)
        self._n_updates = 0
        self._beam_idx: np.ndarray | None = None
        self.last_update_ms = 0.0  # wall time of the last filter update (motion+sensor+resample)
        self.updated = False  # whether the last call ran a filter update

    # -- public ---------------------------------------------------------------------
    @property
    def n_updates(self) -> int:
        return self._n_updates

    def update(self, odom: Odometry, scan: LaserScan | None) -> PoseBelief:
        pose = np.asarray(odom.pose, dtype=float)
        self.updated = False
        if self._odom_ref is None:
            self._odom_ref = pose.copy()
        delta = pose - self._odom_ref
        delta[2] = angle_diff(delta[2], 0.0)
        moved = (
            abs(delta[0]) > self.cfg.update_min_d
            or abs(delta[1]) > self.cfg.update_min_d
            or abs(delta[2]) > self.cfg.update_min_a
        )
        if scan is not None and (moved or self._force):
            t0 = time.perf_counter()
            if moved:
                self.particles = self._motion(self.particles, self._odom_ref, pose, self.alpha, self.rng)
            self._sensor_update(scan)
            self._n_updates += 1
            if self._n_updates % int(self.cfg.resample_interval) == 0:
                self._resample_particles()
            self.est_mean, self.est_cov = particle_stats(self.particles, self.weights)
            self._odom_ref = pose.copy()
            self._force = False
            self.updated = True
            self.last_update_ms = 1e3 * (time.perf_counter() - t0)
        return self.belief(pose)

    def belief(self, odom_pose: np.ndarray | None = None) -> PoseBelief:
        """Last estimate carried forward by odometry (map->odom o odom->base)."""
        mean = self.est_mean.copy()
        if odom_pose is not None and self._odom_ref is not None:
            mean = se2_compose(self.est_mean, se2_between(self._odom_ref, np.asarray(odom_pose, float)))
        return PoseBelief(mean=mean, cov=self.est_cov.copy())

    # -- internals ------------------------------------------------------------------
    def _sensor_update(self, scan: LaserScan) -> None:
        cfg = self.cfg
        rmax = cfg.laser_max_range if cfg.laser_max_range > 0 else float(scan.range_max)
        rmin = cfg.laser_min_range if cfg.laser_min_range > 0 else float(scan.range_min)
        angles = np.asarray(scan.angles, dtype=float)
        ranges = np.asarray(scan.ranges, dtype=float)
        idx = beam_subset(ranges.size, int(cfg.max_beams))
        a, r = angles[idx], ranges[idx]
        ok = np.isfinite(r) & (r < rmax) & (r >= rmin)
        p = likelihood_field_weights(
            self.field, self.particles, a[ok], r[ok], rmax, cfg.z_hit, cfg.z_rand, cfg.sigma_hit, cfg.beam_combination
        )
        w = self.weights * p
        s = w.sum()
        self.weights = w / s if s > 0 and np.isfinite(s) else np.full_like(w, 1.0 / w.size)

    def _resample_particles(self) -> None:
        w = self.weights / self.weights.sum()
        # filterpy draws from numpy's global generator: seed it from ours, then restore
        state = np.random.get_state()
        np.random.seed(int(self.rng.integers(2**32)))
        try:
            idx = self._resample(w)
        except IndexError:  # round-off at the top of the cumulative sum
            idx = np.minimum(np.searchsorted(np.cumsum(w), np.random.random(w.size)), w.size - 1)
        finally:
            np.random.set_state(state)
        idx = np.minimum(np.asarray(idx, dtype=np.int64), w.size - 1)
        self.particles = self.particles[idx]
        self.weights = np.full(w.size, 1.0 / w.size)
