"""The finite-input guard at the autonomy stack's boundary (issue 13).

Every message the stack consumes passes ``StackGuard`` first; a message with a
non-finite value, or a covariance that is not symmetric positive semi-definite, is
refused (replaced as below) and counted by channel in ``StackGuard.counts`` for the
cycle, so the planner never sees NaN/inf:

* odometry: a non-finite pose or twist -> the last good odometry (zero increment);
* lidar scan: any non-finite range or angle -> the scan is dropped (``None``, as on
  the control steps without a scan);
* detections: rows with a non-finite position are dropped; a non-finite or negative
  detector std drops the whole message;
* belief (robot pose): a non-finite mean -> the last good belief; a non-finite or
  non-PSD covariance -> the last good covariance (``WIDE_ROBOT_VAR`` I before any);
* prediction tube, per pedestrian: a non-finite current position / mean / covariance,
  or a non-PSD covariance step -> a **wide disc**: the pedestrian stays at its last
  good position (its current position when that is finite, else the last finite one
  seen for its id) with isotropic std ``WIDE_SIGMA0 + v_max t dt`` at step t, i.e.
  it may have walked anywhere at its top speed, so it is still avoided. A pedestrian
  never seen with a finite position is dropped (counted: nothing to avoid).

Counts are per cycle (``reset_counts`` each step); channels are the keys of ``CHANNELS``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from ducct.messages import Detections, LaserScan, Odometry, PoseBelief, PredictionTube, SensorFrame

CHANNELS = ("odometry", "scan", "detections", "belief_mean", "belief_cov", "tube")
WIDE_ROBOT_VAR = 1.0  # [m^2, m^2, rad^2] robot covariance before any good one was seen
WIDE_SIGMA0 = 0.5  # [m] wide-disc std at t = 0
PSD_TOL = 1e-9  # relative tolerance on the smallest eigenvalue / asymmetry


def finite(*arrays) -> bool:
    return all(bool(np.all(np.isfinite(np.asarray(a, dtype=float)))) for a in arrays)


def is_psd(cov: np.ndarray) -> bool:
    """cov (..., d, d) finite, symmetric and positive semi-definite (all matrices)."""
    c = np.asarray(cov, dtype=float)
    if c.size == 0:
        return True
    if not finite(c):
        return False
    scale = max(1.0, float(np.abs(c).max()))
    if np.abs(c - np.swapaxes(c, -1, -2)).max() > PSD_TOL * scale:
        return False
    return bool(np.linalg.eigvalsh(0.5 * (c + np.swapaxes(c, -1, -2))).min() >= -PSD_TOL * scale)


def tube_ok(current: torch.Tensor, mean: torch.Tensor, cov: torch.Tensor) -> torch.Tensor:
    """Per-pedestrian validity (N,) bool: finite current (N,2), mean (N,T,2), cov
    (N,T,2,2), every 2x2 step symmetric with a, c >= 0 and ac - b^2 >= 0 (closed form).
    Checked in numpy on host copies: a dozen ops on a few hundred numbers, where torch's
    per-op overhead cost 0.3 ms per cycle; the same arithmetic in the same dtype."""
    cur, m, c = (x.detach().cpu().numpy() for x in (current, mean, cov))
    ok = np.isfinite(cur).all(-1) & np.isfinite(m).all(axis=(1, 2)) & np.isfinite(c).all(axis=(1, 2, 3))
    a, b, b2, d = c[..., 0, 0], c[..., 0, 1], c[..., 1, 0], c[..., 1, 1]
    one = np.asarray(1.0, dtype=c.dtype)
    tol = np.asarray(PSD_TOL, dtype=c.dtype) * np.maximum(np.abs(c).max(axis=(-2, -1), initial=0), one)
    with np.errstate(invalid="ignore", over="ignore"):  # non-finite entries are already refused by ok
        psd = (a >= -tol) & (d >= -tol) & (np.abs(b - b2) <= tol) & (a * d - b * b2 >= -tol * np.maximum(tol, one))
    return torch.as_tensor(ok & psd.all(-1), device=current.device)


class StackGuard:
    """Refuses non-finite / non-PSD messages; keeps the last good ones as fallbacks.

    T, dt: the prediction horizon and step; v_max: the pedestrians' top speed [m/s]
    (the wide disc grows at it).
    """

    def __init__(self, T: int, dt: float, v_max: float = 1.5):
        self.T, self.dt, self.v_max = int(T), float(dt), float(v_max)
        self._odom: Odometry | None = None
        self._belief_mean: np.ndarray | None = None
        self._belief_cov: np.ndarray | None = None
        self._ped_pos: dict[int, np.ndarray] = {}
        self.totals = dict.fromkeys(CHANNELS, 0)
        self.reset_counts()

    def reset_counts(self) -> None:
        self.counts = dict.fromkeys(CHANNELS, 0)

    def _flag(self, channel: str, n: int = 1) -> None:
        self.counts[channel] += n
        self.totals[channel] += n

    @property
    def n_flagged(self) -> int:
        """Refused messages / rows this cycle."""
        return int(sum(self.counts.values()))

    # -- sensors --------------------------------------------------------------------
    def frame(self, frame: SensorFrame) -> SensorFrame:
        return SensorFrame(self.odometry(frame.odometry), self.scan(frame.scan), self.detections(frame.detections))

    def odometry(self, odom: Odometry) -> Odometry:
        if finite(odom.t, odom.pose, odom.twist):
            self._odom = odom
            return odom
        self._flag("odometry")
        if self._odom is None:  # nothing good yet: the origin at rest
            return Odometry(0.0 if not np.isfinite(odom.t) else odom.t, np.zeros(3), np.zeros(2))
        return replace(self._odom, t=odom.t if np.isfinite(odom.t) else self._odom.t, twist=np.zeros(2))

    def scan(self, scan: LaserScan | None) -> LaserScan | None:
        if scan is None or finite(scan.angles, scan.ranges, scan.range_min, scan.range_max):
            return scan
        self._flag("scan")
        return None

    def detections(self, det: Detections) -> Detections:
        pos = np.asarray(det.positions, dtype=float).reshape(-1, 2)
        ids = np.asarray(det.ids).reshape(-1)
        if not (np.isfinite(det.std) and det.std >= 0):
            self._flag("detections", max(len(ids), 1))
            return Detections(det.t, ids[:0], pos[:0], 0.0 if not np.isfinite(det.std) else abs(det.std))
        good = np.isfinite(pos).all(axis=1)
        if good.all():
            return det
        self._flag("detections", int((~good).sum()))
        return Detections(det.t, ids[good], pos[good], det.std)

    # -- estimates ------------------------------------------------------------------
    def belief(self, belief: PoseBelief) -> PoseBelief:
        mean = np.asarray(belief.mean, dtype=float)
        cov = np.asarray(belief.cov, dtype=float)
        if finite(mean):
            self._belief_mean = mean
        else:
            self._flag("belief_mean")
            mean = self._belief_mean if self._belief_mean is not None else np.zeros(3)
        if is_psd(cov):
            self._belief_cov = cov
        else:
            self._flag("belief_cov")
            cov = self._belief_cov if self._belief_cov is not None else WIDE_ROBOT_VAR * np.eye(3)
        return PoseBelief(mean, cov)

    def tube(self, tube: PredictionTube | None) -> PredictionTube | None:
        """Each broken pedestrian's tube -> the wide disc at its last good position."""
        if tube is None or tube.n == 0:
            return tube
        ok = tube_ok(tube.current, tube.mean, tube.cov)
        ids = np.asarray(tube.ids, dtype=int)
        cur = tube.current.detach().cpu().numpy()
        for i in np.flatnonzero(ok.cpu().numpy()):
            self._ped_pos[int(ids[i])] = cur[i].astype(float)
        if bool(ok.all()):
            return tube
        bad = np.flatnonzero(~ok.cpu().numpy())
        self._flag("tube", bad.size)
        keep = ok.clone()
        mean, cov, current = tube.mean.clone(), tube.cov.clone(), tube.current.clone()
        T = mean.shape[1]
        t = torch.arange(1, T + 1, dtype=mean.dtype, device=mean.device)
        var = (WIDE_SIGMA0 + self.v_max * t * self.dt) ** 2  # (T,)
        eye = torch.eye(2, dtype=cov.dtype, device=cov.device)
        for i in bad:
            pos = cur[i] if np.all(np.isfinite(cur[i])) else self._ped_pos.get(int(ids[i]))
            if pos is None:
                continue  # never seen where: nothing to avoid (counted above)
            p = torch.as_tensor(np.asarray(pos, dtype=np.float32), device=mean.device)
            current[i] = p
            mean[i] = p.expand(T, 2)
            cov[i] = var[:, None, None] * eye
            keep[i] = True
        k = keep.cpu().numpy()
        return PredictionTube(ids=ids[k], current=current[keep], mean=mean[keep], cov=cov[keep])
