"""Pedestrian tracking: one filterpy ``KalmanFilter`` per detected pedestrian.

Constant-velocity state x = [px, py, vx, vy] in the map frame, position measurements
z = [px, py] with R = measurement_std^2 I (the detector's ``Detections.std`` unless
overridden), continuous white-noise-acceleration process noise of spectral density
``process_noise`` [m^2/s^3] (filterpy ``Q_continuous_white_noise``).

Association is by detection id (the detector provides ids, docs/design.md §5). A track
starts at the first detection of an id (velocity 0 with std ``init_velocity_std``),
is *confirmed* after ``min_hits`` updates, coasts (predict only) while its pedestrian
is not detected, and is dropped ``drop_timeout`` seconds after its last detection --
tracks begin and end as pedestrians enter and leave detection range.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from ducct.messages import Detections


@dataclass
class TrackerConfig:
    process_noise: float = 0.2  # white-acceleration spectral density q [m^2/s^3] (conf/tracking/default.yaml)
    measurement_std: float | None = None  # [m]; None: use Detections.std
    init_velocity_std: float = 1.0  # [m/s] velocity std of a new track
    drop_timeout: float = 0.5  # [s] drop a track this long after its last detection
    min_hits: int = 3  # updates before a track counts as confirmed
    _target_: str = field(default="ducct.estimation.tracking.PedestrianTracker", repr=False)

    def __post_init__(self) -> None:
        if not float(self.process_noise) >= 0:
            raise ValueError(f"tracking.process_noise = {self.process_noise} must be >= 0")
        if self.measurement_std is not None and not float(self.measurement_std) > 0:
            raise ValueError(f"tracking.measurement_std = {self.measurement_std} must be > 0 or null")
        if not float(self.init_velocity_std) > 0:
            raise ValueError(f"tracking.init_velocity_std = {self.init_velocity_std} must be > 0")
        if not float(self.drop_timeout) >= 0:
            raise ValueError(f"tracking.drop_timeout = {self.drop_timeout} must be >= 0")
        if int(self.min_hits) < 1:
            raise ValueError(f"tracking.min_hits = {self.min_hits} must be >= 1")


def cv_transition(dt: float) -> np.ndarray:
    """Constant-velocity F for [x, y, vx, vy]."""
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def cv_process_noise(dt: float, q: float) -> np.ndarray:
    """Continuous white-noise-acceleration Q for [x, y, vx, vy] over dt."""
    return Q_continuous_white_noise(dim=2, dt=dt, spectral_density=q, block_size=2, order_by_dim=False)


@dataclass
class Track:
    """One pedestrian track: the filterpy state x (4,) and covariance P (4, 4)."""

    id: int
    kf: KalmanFilter
    t: float  # time the state refers to
    last_seen: float
    hits: int

    @property
    def x(self) -> np.ndarray:
        return np.asarray(self.kf.x, dtype=float).reshape(4)

    @property
    def P(self) -> np.ndarray:
        return np.asarray(self.kf.P, dtype=float)

    @property
    def confirmed(self) -> bool:
        return self._min_hits <= self.hits

    _min_hits: int = 1


class PedestrianTracker:
    """Kalman tracks by id. Call ``update`` once per control step with the detections."""

    def __init__(self, cfg: TrackerConfig | None = None) -> None:
        self.cfg = cfg or TrackerConfig()
        self._tracks: dict[int, Track] = {}
        self.t: float | None = None
        self._H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
        self._fq_cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def _fq(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        key = round(dt, 9)
        if key not in self._fq_cache:
            if len(self._fq_cache) > 64:
                self._fq_cache.clear()
            self._fq_cache[key] = (cv_transition(dt), cv_process_noise(dt, float(self.cfg.process_noise)))
        return self._fq_cache[key]

    def _new_track(self, pid: int, z: np.ndarray, t: float, R: np.ndarray) -> Track:
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.array([z[0], z[1], 0.0, 0.0])
        v0 = float(self.cfg.init_velocity_std) ** 2
        kf.P = np.diag([R[0, 0], R[1, 1], v0, v0])
        kf.H = self._H.copy()
        kf.R = R.copy()
        tr = Track(id=pid, kf=kf, t=t, last_seen=t, hits=1)
        tr._min_hits = int(self.cfg.min_hits)
        return tr

    def update(self, det: Detections) -> None:
        t = float(det.t)
        std = float(self.cfg.measurement_std) if self.cfg.measurement_std is not None else float(det.std)
        R = (std * std) * np.eye(2)
        # time update of every track to now
        for tr in self._tracks.values():
            dt = t - tr.t
            if dt > 0:
                F, Q = self._fq(dt)
                tr.kf.predict(F=F, Q=Q)
                tr.t = t
        # measurement update / track birth, association by id
        ids = np.asarray(det.ids, dtype=int).reshape(-1)
        pos = np.asarray(det.positions, dtype=float).reshape(-1, 2)
        for pid, z in zip(ids.tolist(), pos):
            tr = self._tracks.get(pid)
            if tr is None:
                self._tracks[pid] = self._new_track(pid, z, t, R)
            else:
                tr.kf.update(z, R=R, H=self._H)  # H given: filterpy skips reshaping z (already (2,))
                tr.last_seen = t
                tr.hits += 1
        # track death
        timeout = float(self.cfg.drop_timeout)
        for pid in [p for p, tr in self._tracks.items() if t - tr.last_seen > timeout]:
            del self._tracks[pid]
        self.t = t

    def tracks(self, confirmed_only: bool = False) -> dict[int, Track]:
        """Current tracks by id (state at ``self.t``)."""
        if not confirmed_only:
            return dict(self._tracks)
        return {p: tr for p, tr in self._tracks.items() if tr.confirmed}

    def arrays(self, confirmed_only: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """ids (N,), x (N, 4), P (N, 4, 4) of the (confirmed) tracks, sorted by id."""
        trs = sorted(self.tracks(confirmed_only).values(), key=lambda tr: tr.id)
        if not trs:
            return np.zeros(0, dtype=int), np.zeros((0, 4)), np.zeros((0, 4, 4))
        # one array per field from the filters' own (4,) / (4, 4) arrays (Track.x / .P per
        # track cost a conversion each); np.array makes the float64 copies
        return (
            np.array([tr.id for tr in trs], dtype=int),
            np.array([tr.kf.x for tr in trs], dtype=float).reshape(-1, 4),
            np.array([tr.kf.P for tr in trs], dtype=float),
        )
