"""Online calibration of the prediction tube (issue 14): adaptive conformal inference
per horizon step, from detections only (never the truth), plus (``aci_cdt``) the CDT control of the
chance-constraint level in :mod:`ducct.planning.risk.cdt`.

Score (no ground truth). The tube made at step k for pedestrian i says its position at
step k + h is N(mu_h, S_h), S_h = s_h(k) Sigma_h the scaled covariance the planner was
given. When the pedestrian is *detected again* at step k + h, the outcome is compared with
it (``outcome``):

* ``detection`` (default): the raw detection z = x + v, v ~ N(0, R) with the detector's
  R = std^2 I the tracker also uses. v is fresh noise, independent of everything the
  prediction was made from, so under a consistent tube z - mu_h ~ N(0, Sigma_h + R):

      d2 = (z - mu_h)^T (S_h + R)^-1 (z - mu_h),   miss = 1[d2 > chi2_2.ppf(1 - alpha)];

* ``track``: the tracker's posterior N(m, P) of a track updated this step, with
  S_h + P_pos. This is *not* a consistent score: the track at k + h and the prediction
  from the track at k share the filter's error (by orthogonality Cov(m_{k+h} -
  F^h m_k) = P_{k+h|k} - P_{k+h|k+h}, a difference, not a sum), so at small h the
  track-vs-prediction difference understates the true error and ACI shrinks the tube
  (measured: c3p3 seed 100, 30 s, h = 1: s_1 -> 0.02-0.06 in every setup and the
  truth coverage at h = 1 of pred=over fell from 0.25 to 0.10). Kept for comparison.

A score is formed only once its outcome exists: the tube of step k is scored at
h = 1..T at steps k + 1..k + T (never at h = 0, never beyond T), per pedestrian id,
each (k, h, id) once.

ACI update (Gibbs & Candes 2021, per horizon step and lagged as Dixit et al. 2023): one
covariance scale per horizon step, updated at every step by all of that step's scores,

    log s_h <- clip(log s_h + eta (m_h - alpha n_h), log scale_min, log scale_max),

n_h the number of step-h scores this step and m_h their misses (a sequential ACI over
the observations, applied in one batch). The miss that drives the update is judged with
the *current* scale, S_h = s_h(now) Sigma_h (the stored tube's covariance times
s_h(now) / s_h(k)): with the scale the tube was planned with, the misses of the T tubes
already made keep arriving for T steps after s_h has risen, and the scale overshoots
(measured: c3p3 standard seed 100, 30 s, s_40 ran to the 1e4 clip and ended at 1108).
The coverage of the tubes as planned is counted beside it (``online_planned_coverage*``).
s_h starts at 1, i.e. at whatever ``calibration/prediction`` gives (standard, under,
over), and the predictor multiplies Sigma_h by s_h before the planner sees it.

Guarantee. Summing the update, while no clip is active,

    miss rate over all n step-h scores - alpha = (log s_h,end - log s_h,start) / (eta n),

so |coverage_h - (1 - alpha)| <= log(scale_max / scale_min) / (eta n) -> 0 for any
sequence of scores (no exchangeability; Gibbs & Candes' bound, in log-scale form).
It is a long-run *frequency* guarantee for the scored observations; it says nothing
about a single step, and it fails when no scale in the range gives coverage (the scale
then sits on a clip, counted in ``online_clip_low`` /
``online_clip_high``). The scored outcome is the detection, not the truth: its coverage
is what the robot can observe; the truth-based NEES_pred (ConsistencyAccumulator) checks
that the calibrated tube is also consistent with the truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ducct.estimation.consistency import nees
from ducct.estimation.tracking import PedestrianTracker
from ducct.messages import Detections, PoseBelief, PredictionTube
from ducct.planning.risk.cdt import ThresholdCdt, near_collision

MODES = ("none", "aci", "aci_cdt")
OUTCOMES = ("detection", "track")
LOG_HORIZONS = (1, 10, 40)  # horizon steps whose scale and running coverage go to steps.parquet


@dataclass
class OnlineCalibrationConfig:
    """``calibration/online``: none | aci | aci_cdt (conf/calibration/online/*.yaml)."""

    mode: str = "none"  # none | aci (tube scales) | aci_cdt (tube scales and the risk threshold)
    alpha: float = 0.05  # target miscoverage of the (1 - alpha) chi2_2 ellipse, per horizon step
    step_size: float = 0.2  # eta of the ACI update of log s_h (per scored observation; tuned on seed 101)
    scale_min: float = 1e-6  # bounds of each horizon step's covariance scale s_h
    scale_max: float = 1e4  # upper bound of each horizon step's covariance scale s_h
    outcome: str = "detection"  # detection (z, S_h + R) | track (posterior m, S_h + P_pos; biased, see above)
    epsilon: float = 0.01  # CDT target rate of observed near-collision steps
    cdt_step_size: float = 0.2  # eta of the CDT update of log(1 - sigma)
    threshold_min: float = 1e-9  # bounds of the rejection threshold 1 - sigma
    threshold_max: float = 0.5  # upper bound of the rejection threshold 1 - sigma
    _target_: str = field(default="ducct.estimation.online_calibration.OnlineCalibration", repr=False)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"calibration.online.mode must be one of {'|'.join(MODES)}, got {self.mode!r}")
        for key in ("alpha", "epsilon"):
            v = float(getattr(self, key))
            if not 0.0 < v < 1.0:
                raise ValueError(f"calibration.online.{key} = {v} must be in (0, 1)")
        for key in ("step_size", "cdt_step_size", "scale_min"):
            v = float(getattr(self, key))
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"calibration.online.{key} = {v} must be > 0")
        if self.outcome not in OUTCOMES:
            raise ValueError(f"calibration.online.outcome must be one of {'|'.join(OUTCOMES)}, got {self.outcome!r}")
        if not self.scale_min < self.scale_max:
            raise ValueError(f"calibration.online.scale_min ({self.scale_min}) must be < scale_max ({self.scale_max})")
        if not 0.0 < self.threshold_min < self.threshold_max < 1.0:
            raise ValueError(f"calibration.online: need 0 < threshold_min ({self.threshold_min}) < threshold_max "
                             f"({self.threshold_max}) < 1")


class TubeAci:
    """Per-horizon-step ACI of the tube covariance scale; ``scales`` (T,) for the predictor.

    Kept per pedestrian id: a ring of the last T + 1 tubes, mean (R, T, 2) and the scaled
    cov (R, T, 2, 2), with the step index each ring slot was made at (-1: none).
    """

    def __init__(self, T: int, dt: float, alpha: float = 0.05, step_size: float = 0.05,
                 scale_min: float = 1e-6, scale_max: float = 1e4) -> None:
        OnlineCalibrationConfig(mode="aci", alpha=alpha, step_size=step_size, scale_min=scale_min,
                                scale_max=scale_max)  # validates
        self.T, self.dt, self.R = int(T), float(dt), int(T) + 1
        self.alpha, self.eta = float(alpha), float(step_size)
        self.log_min, self.log_max = math.log(scale_min), math.log(scale_max)
        self.q = -2.0 * math.log(self.alpha)  # chi2(2).ppf(1 - alpha), closed form
        self.log_s = np.zeros(self.T)
        self.n_obs = np.zeros(self.T, dtype=np.int64)
        self.n_miss = np.zeros(self.T, dtype=np.int64)
        self.n_miss_planned = np.zeros(self.T, dtype=np.int64)
        self.clip_low = np.zeros(self.T, dtype=np.int64)
        self.clip_high = np.zeros(self.T, dtype=np.int64)
        self._row: dict[int, int] = {}
        self._mean = np.zeros((0, self.R, self.T, 2))
        self._cov = np.zeros((0, self.R, self.T, 2, 2))
        self._made = np.zeros((0, self.R), dtype=np.int64)
        self._s_made = np.ones((0, self.R, self.T))  # s_h the stored tube was scaled with
        self._h = np.arange(1, self.T + 1)

    @property
    def scales(self) -> np.ndarray:
        """s_h, h = 1..T, (T,)."""
        return np.exp(self.log_s)

    def step_of(self, t: float) -> int:
        return int(round(float(t) / self.dt))

    def _rows(self, ids: np.ndarray) -> np.ndarray:
        new = [int(i) for i in ids if int(i) not in self._row]
        if new:
            n0 = self._made.shape[0]
            for j, pid in enumerate(new):
                self._row[pid] = n0 + j
            m = len(new)
            self._mean = np.concatenate([self._mean, np.zeros((m, self.R, self.T, 2))])
            self._cov = np.concatenate([self._cov, np.zeros((m, self.R, self.T, 2, 2))])
            self._made = np.concatenate([self._made, np.full((m, self.R), -1, dtype=np.int64)])
            self._s_made = np.concatenate([self._s_made, np.ones((m, self.R, self.T))])
        return np.array([self._row[int(i)] for i in ids], dtype=np.int64)

    def record(self, t: float, tube: PredictionTube) -> None:
        """Keep the tube made at time t, as the planner got it: scaled by the current s_h."""
        k = self.step_of(t)
        slot = k % self.R
        self._made[:, slot] = -1  # whatever was made R steps ago is out of the horizon now
        if tube is None or tube.n == 0:
            return
        rows = self._rows(np.asarray(tube.ids))
        self._mean[rows, slot] = tube.mean.detach().cpu().numpy()
        self._cov[rows, slot] = tube.cov.detach().cpu().numpy()
        self._made[rows, slot] = k
        self._s_made[rows, slot] = self.scales

    def observe(self, t: float, ids: np.ndarray, pos: np.ndarray, pos_cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Score every stored prediction whose outcome is observed now, then update s_h.

        ids (M,), pos (M, 2) the observed positions (detections or re-detected tracks'
        posteriors), pos_cov (M, 2, 2) their noise covariances (R or P_pos), added to the
        tube's. Returns (n_h, m_h) (T,) scores and misses this step."""
        n_h = np.zeros(self.T, dtype=np.int64)
        m_h = np.zeros(self.T, dtype=np.int64)
        known = np.array([int(i) in self._row for i in np.asarray(ids).reshape(-1)], dtype=bool)
        if known.any():
            k = self.step_of(t)
            rows = self._rows(np.asarray(ids)[known])
            made_at = k - self._h  # (T,)
            slots = made_at % self.R
            valid = (self._made[rows[:, None], slots[None, :]] == made_at[None, :]) & (made_at[None, :] >= 0)  # (M, T)
            if valid.any():
                r, j = np.nonzero(valid)
                mu = self._mean[rows[r], slots[j], j]  # (n, 2)
                S = self._cov[rows[r], slots[j], j]  # (n, 2, 2) as planned
                ratio = self.scales[j] / self._s_made[rows[r], slots[j], j]
                Pz = np.asarray(pos_cov, dtype=float)[known][r]
                e = np.asarray(pos, dtype=float)[known][r] - mu
                d2 = nees(e, S * ratio[:, None, None] + Pz)
                n_h = np.bincount(j, minlength=self.T)
                m_h = np.bincount(j, weights=(d2 > self.q).astype(float), minlength=self.T).astype(np.int64)
                d2_planned = nees(e, S + Pz)
                self.n_miss_planned += np.bincount(j, weights=(d2_planned > self.q).astype(float),
                                                   minlength=self.T).astype(np.int64)
        self.n_obs += n_h
        self.n_miss += m_h
        raw = self.log_s + self.eta * (m_h - self.alpha * n_h)
        self.clip_low += raw < self.log_min
        self.clip_high += raw > self.log_max
        self.log_s = np.clip(raw, self.log_min, self.log_max)
        return n_h, m_h

    def coverage(self, planned: bool = False) -> np.ndarray:
        """Running coverage 1 - misses / scores per h (T,), NaN before the first score; the
        misses that drive ACI (current scale) or, ``planned``, those of the tubes as planned."""
        miss = self.n_miss_planned if planned else self.n_miss
        return np.where(self.n_obs > 0, 1.0 - miss / np.maximum(self.n_obs, 1), np.nan)


def observed_tracks(tracker: PedestrianTracker) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tracks updated by a detection at the tracker's current time (not coasting):
    ids (M,), posterior positions (M, 2), position covariances (M, 2, 2)."""
    trs = [tr for tr in tracker.tracks().values() if tracker.t is not None and tr.last_seen == tracker.t]
    if not trs:
        return np.zeros(0, dtype=int), np.zeros((0, 2)), np.zeros((0, 2, 2))
    trs.sort(key=lambda tr: tr.id)
    return (np.array([tr.id for tr in trs], dtype=int), np.stack([tr.x[:2] for tr in trs]),
            np.stack([tr.P[:2, :2] for tr in trs]))


class OnlineCalibration:
    """The stack's online calibration: ACI of the tube, optionally CDT of the threshold.

    Per control step, from sensor-side messages only:
      ``before_prediction(tracker, detections, belief)`` scores the outcomes observed now
      and updates s_h (and the threshold); the caller then gives ``scales`` to the
      predictor and ``threshold`` to the controller; ``after_prediction(t, tube)`` keeps
      the tube the planner got.
    """

    def __init__(self, cfg: OnlineCalibrationConfig, T: int, dt: float, threshold0: float,
                 l_combined: float) -> None:
        if cfg.mode == "none":
            raise ValueError("OnlineCalibration needs calibration.online.mode aci or aci_cdt")
        self.cfg = cfg
        self.aci = TubeAci(T, dt, cfg.alpha, cfg.step_size, cfg.scale_min, cfg.scale_max)
        self.cdt = ThresholdCdt(threshold0, cfg.epsilon, cfg.cdt_step_size, cfg.threshold_min,
                                cfg.threshold_max) if cfg.mode == "aci_cdt" else None
        self.l_combined = float(l_combined)
        self.log_h = tuple(h for h in LOG_HORIZONS if h <= int(T))
        self._scale_hist: list[np.ndarray] = []
        self._event = False

    @property
    def scales(self) -> np.ndarray:
        return self.aci.scales

    @property
    def threshold(self) -> float | None:
        return None if self.cdt is None else self.cdt.threshold

    def before_prediction(self, tracker: PedestrianTracker, det: Detections, belief: PoseBelief) -> None:
        if self.cfg.outcome == "track":
            ids, pos, P = observed_tracks(tracker)
        else:  # the detection with the noise the tracker assumes for it
            std = float(tracker.cfg.measurement_std) if tracker.cfg.measurement_std is not None else float(det.std)
            ids = np.asarray(det.ids, dtype=int).reshape(-1)
            pos = np.asarray(det.positions, dtype=float).reshape(-1, 2)
            P = np.broadcast_to(std * std * np.eye(2), (ids.size, 2, 2))
        self.aci.observe(float(det.t), ids, pos, P)
        self._scale_hist.append(self.aci.log_s[[h - 1 for h in self.log_h]].copy())
        if self.cdt is not None:
            self._event = near_collision(det, belief, self.l_combined)
            self.cdt.update(self._event)

    def after_prediction(self, t: float, tube: PredictionTube) -> None:
        self.aci.record(t, tube)

    def row(self) -> dict:
        """steps.parquet columns of this step."""
        s, cov = self.aci.scales, self.aci.coverage()
        out = {}
        for h in self.log_h:
            out[f"online_scale_h{h}"] = float(s[h - 1])
            out[f"online_cov_h{h}"] = float(cov[h - 1])
        if self.cdt is not None:
            out["online_threshold"] = self.cdt.threshold
            out["online_event"] = self._event
        return out

    def summary(self) -> dict:
        """episode.json entries: final coverage per h, the scale trajectory, the CDT result."""
        aci = self.aci
        n = int(aci.n_obs.sum())
        out = {
            "online_mode": self.cfg.mode,
            "online_coverage_by_h": [None if not np.isfinite(c) else float(c) for c in aci.coverage()],
            "online_n_by_h": [int(v) for v in aci.n_obs],
            "online_coverage": float(1.0 - aci.n_miss.sum() / n) if n else float("nan"),
            "online_planned_coverage_by_h": [None if not np.isfinite(c) else float(c)
                                             for c in aci.coverage(planned=True)],
            "online_planned_coverage": float(1.0 - aci.n_miss_planned.sum() / n) if n else float("nan"),
            "online_n_scores": n,
            "online_scale_final_by_h": [float(v) for v in aci.scales],
            "online_clip_low": int(aci.clip_low.sum()), "online_clip_high": int(aci.clip_high.sum()),
        }
        hist = np.exp(np.array(self._scale_hist)) if self._scale_hist else np.ones((1, len(self.log_h)))
        for i, h in enumerate(self.log_h):
            out[f"online_coverage_h{h}"] = out["online_coverage_by_h"][h - 1]
            out[f"online_planned_coverage_h{h}"] = out["online_planned_coverage_by_h"][h - 1]
            col = hist[:, i]
            out[f"online_scale_h{h}_min"] = float(col.min())
            out[f"online_scale_h{h}_median"] = float(np.median(col))
            out[f"online_scale_h{h}_max"] = float(col.max())
            out[f"online_scale_h{h}_final"] = float(col[-1])
        if self.cdt is not None:
            out.update(self.cdt.summary())
        return out
