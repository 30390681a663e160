"""Goal-directed pedestrian predictor (paper Sec. IV-E, DESIGN.md Secs. 4 and 6).

Mean: from the tracked position the mean walks the pedestrian's waypoint route at the
observed speed |v| (capped at ``max_speed``), heading straight for the current
waypoint and switching to the next one once within ``r_goal`` (cyclic routes wrap; a
non-cyclic route stops at its last waypoint).

Current waypoint: the predictor knows each pedestrian's route (``PedestrianPrior``)
but not which waypoint it heads to now. It scores every route segment
g_i -> g_{i+1} (the closing segment too on a cyclic route) by

    cost_i = dist(p, segment_i) + align_weight * (1 - cos angle(v, g_{i+1} - g_i)),

picks the cheapest and heads to its end g_{i+1} (the velocity term only counts when
|v| >= min_speed). Pedestrians without a prior, and ids the route does not explain,
fall back to a constant-velocity mean.

Covariance: the CV model of the tracker's state [x, y, vx, vy],

    Sigma_0 = Sigma_init (tube_start = sigma_init, DESIGN default)  or  P (tube_start = posterior),
    Sigma_{t+1} = kappa_pred (F Sigma_t F^T + Q),

Q the continuous white-noise-acceleration noise of density ``process_noise`` over dt.
The tube carries the position block of Sigma_1..Sigma_T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ducct.estimation.calibration import PredictionCalibration
from ducct.estimation.tracking import PedestrianTracker, cv_process_noise, cv_transition
from ducct.messages import PedestrianPrior, PredictionTube


@dataclass
class PredictorConfig:
    T: int = 40  # horizon steps
    dt: float = 0.05  # [s] step (the control period)
    r_goal: float = 0.3  # [m] waypoint switching radius (the world's pedestrians use 0.3 m)
    process_noise: float = 0.02  # CV white-acceleration density q [m^2/s^3] (conf/prediction/default.yaml)
    tube_start: str = "sigma_init"  # sigma_init | posterior
    max_speed: float = 1.5  # [m/s] cap on the observed speed (pedestrians' known cap)
    min_speed: float = 0.1  # [m/s] below it the heading does not inform the waypoint choice
    align_weight: float = 2.0  # [m] weight of the heading misalignment in the waypoint choice
    confirmed_only: bool = True  # predict confirmed tracks only (TrackerConfig.min_hits)

    def __post_init__(self) -> None:
        if int(self.T) < 1:
            raise ValueError(f"prediction.T = {self.T} must be >= 1")
        for k in ("dt", "r_goal", "max_speed"):
            if not float(getattr(self, k)) > 0:
                raise ValueError(f"prediction.{k} = {getattr(self, k)} must be > 0")
        for k in ("process_noise", "min_speed", "align_weight"):
            if not float(getattr(self, k)) >= 0:
                raise ValueError(f"prediction.{k} = {getattr(self, k)} must be >= 0")
        if self.tube_start not in ("sigma_init", "posterior"):
            raise ValueError(
                f"prediction.tube_start = {self.tube_start!r}; expected sigma_init or posterior"
            )


def _segments(wp: np.ndarray, cyclic: bool) -> tuple[np.ndarray, np.ndarray]:
    """Start and end indices of the route's segments."""
    M = wp.shape[0]
    if M == 1:
        return np.zeros(1, dtype=int), np.zeros(1, dtype=int)
    a = np.arange(M if cyclic else M - 1)
    return a, (a + 1) % M


def infer_target(p: np.ndarray, v: np.ndarray, wp: np.ndarray, cyclic: bool, r_goal: float,
                 min_speed: float, align_weight: float) -> int:
    """Index of the waypoint the pedestrian at p with velocity v most likely heads to."""
    M = wp.shape[0]
    if M == 1:
        return 0
    ia, ib = _segments(wp, cyclic)
    A, B = wp[ia], wp[ib]
    d = B - A
    L2 = np.maximum(np.sum(d * d, axis=1), 1e-12)
    s = np.clip(np.sum((p - A) * d, axis=1) / L2, 0.0, 1.0)
    dist = np.linalg.norm(p - (A + s[:, None] * d), axis=1)
    cost = dist.copy()
    speed = float(np.linalg.norm(v))
    if speed >= min_speed:
        cosang = np.sum(d * v, axis=1) / (np.sqrt(L2) * speed)
        cost = cost + align_weight * (1.0 - cosang)
    k = int(np.argmin(cost))
    tgt = int(ib[k])
    # already inside the switching radius of that waypoint: it heads to the next one
    if np.linalg.norm(wp[tgt] - p) < r_goal and (cyclic or tgt < M - 1):
        tgt = (tgt + 1) % M
    return tgt


class GoalDirectedPredictor:
    """Predicts a Gaussian tube per tracked pedestrian; ``predict(tracker)`` each cycle."""

    def __init__(
        self,
        cfg: PredictorConfig,
        calib: PredictionCalibration,
        priors: list[PedestrianPrior],
        device: str | torch.device = "cpu",
    ) -> None:
        self.cfg = cfg
        self.calib = calib
        self.device = torch.device(device)
        self.priors = {int(p.id): p for p in priors}
        self._wp = {pid: np.asarray(p.waypoints, dtype=float).reshape(-1, 2) for pid, p in self.priors.items()}
        T, dt = int(cfg.T), float(cfg.dt)
        self.F = cv_transition(dt)
        self.Q = cv_process_noise(dt, float(cfg.process_noise))
        self.kappa = float(calib.kappa_pred)
        self.sigma_init = calib.sigma_init_matrix(4)
        # tube covariance from Sigma_init is the same for every pedestrian: precompute
        self._cov_init = self.propagate_cov(self.sigma_init[None])[0]  # (T, 4, 4)
        self.last_targets: dict[int, int] = {}
        self.cov_scale: np.ndarray | None = None  # (T,) online calibration's s_h (issue 14)

    def set_cov_scale(self, scale: np.ndarray | None) -> None:
        """Multiply the tube's step-h position covariance by scale[h - 1] (T,) from now on
        (ducct.estimation.online_calibration); None restores the unscaled tube."""
        self.cov_scale = None if scale is None else np.asarray(scale, dtype=float).reshape(int(self.cfg.T))

    # -- covariance -----------------------------------------------------------------
    def propagate_cov(self, S0: np.ndarray) -> np.ndarray:
        """S0 (N, 4, 4) -> Sigma_1..Sigma_T (N, T, 4, 4) by Sigma' = kappa (F S F^T + Q)."""
        T = int(self.cfg.T)
        out = np.empty((S0.shape[0], T, 4, 4))
        S = S0
        for t in range(T):
            S = self.kappa * (self.F @ S @ self.F.T + self.Q)
            out[:, t] = S
        return out

    # -- mean -----------------------------------------------------------------------
    def propagate_mean(self, ids: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Goal-directed means (N, T, 2) for states x (N, 4); vectorised over pedestrians."""
        cfg = self.cfg
        T, dt = int(cfg.T), float(cfg.dt)
        N = x.shape[0]
        p = x[:, :2].astype(float).copy()
        v = x[:, 2:4].astype(float)
        speed = np.minimum(np.linalg.norm(v, axis=1), float(cfg.max_speed))
        has = np.array([int(i) in self._wp for i in ids], dtype=bool)
        Mmax = max([self._wp[int(i)].shape[0] for i in ids if int(i) in self._wp] or [1])
        wp = np.zeros((N, Mmax, 2))
        M = np.ones(N, dtype=int)
        cyc = np.zeros(N, dtype=bool)
        tgt = np.zeros(N, dtype=int)
        for n in np.flatnonzero(has):
            pid = int(ids[n])
            w = self._wp[pid]
            wp[n, : w.shape[0]] = w
            M[n] = w.shape[0]
            cyc[n] = bool(self.priors[pid].cyclic)
            tgt[n] = infer_target(p[n], v[n], w, cyc[n], cfg.r_goal, cfg.min_speed, cfg.align_weight)
            self.last_targets[pid] = int(tgt[n])
        step = speed * dt
        r2 = float(cfg.r_goal) ** 2
        rows = np.arange(N)
        can_switch_static = cyc | (M > 1)
        out = np.empty((N, T, 2))
        for t in range(T):
            g = wp[rows, tgt]
            dv = g - p
            dd = np.einsum("ni,ni->n", dv, dv)
            sw = has & (dd < r2) & can_switch_static & (cyc | (tgt < M - 1))
            if sw.any():
                tgt = np.where(sw, (tgt + 1) % M, tgt)
                g = wp[rows, tgt]
                dv = g - p
                dd = np.einsum("ni,ni->n", dv, dv)
            dist = np.sqrt(dd)
            frac = np.where(dist > 1e-9, np.minimum(step, dist) / np.maximum(dist, 1e-9), 0.0)
            p_goal = p + dv * frac[:, None]
            p_cv = p + v * dt
            p = np.where(has[:, None], p_goal, p_cv)
            out[:, t] = p
        return out

    # -- public -----------------------------------------------------------------------
    def predict_arrays(self, ids: np.ndarray, x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """means (N, T, 2), position covariances (N, T, 2, 2) as float64 numpy."""
        N, T = x.shape[0], int(self.cfg.T)
        if N == 0:
            return np.zeros((0, T, 2)), np.zeros((0, T, 2, 2))
        mean = self.propagate_mean(ids, x)
        if self.cfg.tube_start == "posterior":
            cov = self.propagate_cov(P)[:, :, :2, :2]
        else:
            cov = np.broadcast_to(self._cov_init[None, :, :2, :2], (N, T, 2, 2))
        if self.cov_scale is not None:
            cov = cov * self.cov_scale[None, :, None, None]
        return mean, cov

    def predict(self, tracker: PedestrianTracker, device: str | torch.device | None = None) -> PredictionTube:
        dev = self.device if device is None else torch.device(device)
        ids, x, P = tracker.arrays(confirmed_only=bool(self.cfg.confirmed_only))
        T = int(self.cfg.T)
        if ids.size == 0:
            return PredictionTube.empty(T, dev)
        mean, cov = self.predict_arrays(ids, x, P)
        f32 = torch.float32
        return PredictionTube(
            ids=ids.copy(),
            current=torch.as_tensor(x[:, :2], dtype=f32).to(dev),
            mean=torch.as_tensor(mean, dtype=f32).to(dev),
            cov=torch.as_tensor(np.ascontiguousarray(cov), dtype=f32).to(dev),
        )
