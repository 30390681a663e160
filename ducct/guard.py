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

import math
from dataclasses import replace

import numpy as np
import torch
from numba import njit

from ducct.messages import Detections, LaserScan, Odometry, PoseBelief, PredictionTube, SensorFrame

CHANNELS = ("odometry", "scan", "detections", "belief_mean", "belief_cov", "tube")
WIDE_ROBOT_VAR = 1.0  # [m^2, m^2, rad^2] robot covariance before any good one was seen
WIDE_SIGMA0 = 0.5  # [m] wide-disc std at t = 0
PSD_TOL = 1e-9  # relative tolerance on the smallest eigenvalue / asymmetry


def finite(*arrays) -> bool:
    """Every value of every argument (Python / numpy scalars or arrays) finite."""
    for a in arrays:
        if isinstance(a, (float, int)):  # numpy float64 included: no array round trip
            if not math.isfinite(a):
                return False
        elif not np.isfinite(np.asarray(a, dtype=float)).all():
            return False
    return True


def is_psd(cov: np.ndarray) -> bool:
    """cov (..., d, d) finite, symmetric and positive semi-definite (all matrices).

    Symmetric within ``PSD_TOL`` of the largest |entry| (at least 1), and the smallest
    eigenvalue of the symmetrised matrices >= -PSD_TOL times that scale. The finite and
    symmetry checks and a Gershgorin bound run as one compiled pass (``_psd_screen``):
    when every matrix's bound min_i (s_ii - sum_{j != i} |s_ij|) is >= 0, all eigenvalues
    are, and ``eigvalsh`` (tens of microseconds on a 3 x 3) is not needed; otherwise it
    decides as before."""
    c = np.asarray(cov, dtype=float)
    if c.size == 0:
        return True
    d = c.shape[-1]
    verdict = _psd_screen(np.ascontiguousarray(c).reshape(-1, d, d), PSD_TOL)
    if verdict != _UNDECIDED:
        return verdict == _PSD
    scale = max(1.0, float(np.abs(c).max()))
    return bool(np.linalg.eigvalsh(0.5 * (c + np.swapaxes(c, -1, -2))).min() >= -PSD_TOL * scale)


_NOT_PSD, _PSD, _UNDECIDED = 0, 1, 2


@njit(cache=True, nogil=True)
def _psd_screen(c, tol):  # pragma: no cover - compiled
    """c (M, d, d) float64: _NOT_PSD if an entry is not finite or some |c_ij - c_ji| >
    tol * scale (scale = max(1, max |c|)); _PSD if every symmetrised matrix has a
    non-negative Gershgorin lower bound; else _UNDECIDED (the eigenvalues decide)."""
    scale = 1.0
    for x in c.ravel():
        if not np.isfinite(x):
            return _NOT_PSD
        scale = max(scale, abs(x))
    M, d = c.shape[0], c.shape[1]
    asym = 0.0
    for m in range(M):
        for i in range(d):
            for j in range(d):
                asym = max(asym, abs(c[m, i, j] - c[m, j, i]))
    if asym > tol * scale:
        return _NOT_PSD
    for m in range(M):
        for i in range(d):
            r = 0.0
            for j in range(d):
                if j != i:
                    r += abs(0.5 * (c[m, i, j] + c[m, j, i]))
            if c[m, i, i] - r < 0.0:
                return _UNDECIDED
    return _PSD


def tube_ok(current: torch.Tensor, mean: torch.Tensor, cov: torch.Tensor) -> torch.Tensor:
    """Per-pedestrian validity (N,) bool: finite current (N,2), mean (N,T,2), cov
    (N,T,2,2), every 2x2 step symmetric with a, c >= 0 and ac - b^2 >= 0 (closed form).
    Checked on host copies in one compiled pass (``_tube_ok_cpu``, in the tensors' dtype:
    the arithmetic of the former numpy expression, in the same order)."""
    return torch.as_tensor(_tube_ok(current, mean, cov)[0], device=current.device)


def _tube_ok(current, mean, cov) -> tuple[np.ndarray, np.ndarray]:
    """(validity (N,) bool, the host copy of current (N, 2))."""
    cur, m, c = (x.detach().cpu().contiguous().numpy() for x in (current, mean, cov))
    ok = np.empty(cur.shape[0], dtype=np.bool_)
    _tube_ok_cpu(cur, m, c, c.dtype.type(PSD_TOL), ok)
    return ok, cur


@njit(cache=True, nogil=True)
def _tube_ok_cpu(cur, m, c, tol, ok):  # pragma: no cover - compiled
    """``tube_ok`` into ok (N,): per step tol_t = tol * max(max |c_t|, 1) and
    a >= -tol_t, d >= -tol_t, |b - b'| <= tol_t, a d - b b' >= -tol_t max(tol_t, 1)."""
    one = c.dtype.type(1.0)
    for n in range(cur.shape[0]):
        good = np.isfinite(cur[n, 0]) and np.isfinite(cur[n, 1])
        for t in range(m.shape[1]):
            good = good and np.isfinite(m[n, t, 0]) and np.isfinite(m[n, t, 1])
        for t in range(c.shape[1]):
            if not good:
                break
            a, b, b2, d = c[n, t, 0, 0], c[n, t, 0, 1], c[n, t, 1, 0], c[n, t, 1, 1]
            if not (np.isfinite(a) and np.isfinite(b) and np.isfinite(b2) and np.isfinite(d)):
                good = False
                break
            big = max(max(max(abs(a), abs(b)), max(abs(b2), abs(d))), c.dtype.type(0.0))
            tt = tol * max(big, one)
            good = a >= -tt and d >= -tt and abs(b - b2) <= tt and a * d - b * b2 >= -tt * max(tt, one)
        ok[n] = good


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
        ok_np, cur = _tube_ok(tube.current, tube.mean, tube.cov)
        ids = np.asarray(tube.ids, dtype=int)
        good = cur.astype(float)
        for i in np.flatnonzero(ok_np).tolist():
            self._ped_pos[int(ids[i])] = good[i]
        if ok_np.all():
            return tube
        ok = torch.as_tensor(ok_np, device=tube.current.device)
        bad = np.flatnonzero(~ok_np)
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
