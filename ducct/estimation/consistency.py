"""Consistency checks: NEES against chi^2 and the L2 divergence of Tsuei et al.

NEES of a Gaussian estimate N(mu, Sigma) against the truth x: e^T Sigma^-1 e, e = mu - x,
chi^2(d)-distributed when the estimate is consistent (mean d).

L2 divergence (docs/design.md §10, Tsuei et al.): on the grid x = 0, 0.01, ...,
max(max NEES, chi2_dof.ppf(0.9999)), compare the chi^2_dof pdf with the histogram
density p_hat of the NEES samples,

    D = sqrt( trapezoid( (chi2.pdf(x) - p_hat(x))^2, x ) ),

p_hat piecewise constant on histogram bins of width ``bin_width`` (default 0.25, a
fixed width so D is comparable across runs; bins start at 0 and cover the grid).

``ConsistencyAccumulator`` is fed once per control step by the episode:

* localization: the belief's position block (x, y) against the true robot position
  (skipped when the covariance is singular, e.g. a ground-truth localizer);
* prediction: the tube made at time t is kept for T steps; at time t + h dt the
  realised position of each pedestrian still in the truth is compared, by id, with the
  tube's step h (h = 1..T); the samples are pooled over h and also kept per h.

Per-sample frame (``samples``, written by the harness as the run folder's
``nees.parquet``, sim/harness/runfolder.py): one row per NEES sample with columns
``kind`` ('loc' | 'pred'), ``t`` (time of the estimate: the belief's time for 'loc', the
time the tube was made for 'pred'), ``h`` (horizon step, 0 for 'loc'), ``id`` (pedestrian
id, -1 for 'loc'), ``value`` (the NEES, dof 2).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy import stats


@njit(inline="always")
def _nees2(e0, e1, p00, p01, p10, p11):  # pragma: no cover - compiled
    """The 2-D NEES by the closed-form inverse of the 2x2 covariance (off-diagonal
    symmetrised): the one formula of ``nees`` and of the NEES matching below."""
    a, b, c = p00, 0.5 * (p01 + p10), p11
    return (c * e0 * e0 - 2.0 * b * e0 * e1 + a * e1 * e1) / (a * c - b * b)


@njit(cache=True, nogil=True, error_model="numpy")  # x / 0 -> inf / nan, as numpy
def _nees2_rows(err, cov):  # pragma: no cover - compiled
    """``_nees2`` of each row of err (n, 2) under cov (n, 2, 2): (n,)."""
    out = np.empty(err.shape[0])
    for i in range(err.shape[0]):
        out[i] = _nees2(err[i, 0], err[i, 1], cov[i, 0, 0], cov[i, 0, 1], cov[i, 1, 0], cov[i, 1, 1])
    return out


def _singular_2x2(P: np.ndarray) -> bool:
    """P (2, 2) non-finite, or det P <= 1e-18 max(1, tr P)^2 (e.g. a ground-truth
    localizer's zero covariance): its NEES is skipped. The closed-form determinant decides
    unless it lies within rounding of the threshold; there LAPACK's (np.linalg.det)
    decides, so the decisions are np.linalg.det's."""
    a, b, c, d = P[0, 0], P[0, 1], P[1, 0], P[1, 1]
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c) and math.isfinite(d)):
        return True
    tol = 1e-18 * max(1.0, float(a + d) ** 2)
    det = a * d - b * c
    if abs(det - tol) <= 1e-12 * (abs(a * d) + abs(b * c)):
        det = np.linalg.det(P)
    return bool(det <= tol)


def nees(err: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """NEES (n,) of errors (n, d) under covariances (n, d, d) (leading dims broadcast)."""
    err = np.asarray(err, dtype=float)
    cov = np.asarray(cov, dtype=float)
    if err.ndim == 1:
        err, cov = err[None], cov[None]
    if err.shape[-1] == 2:  # closed-form 2x2 inverse (the hot path: every tube step, every cycle)
        if err.shape[0] != cov.shape[0]:  # broadcast a single row of either
            n = max(err.shape[0], cov.shape[0])
            err, cov = np.broadcast_to(err, (n, 2)), np.broadcast_to(cov, (n, 2, 2))
        return _nees2_rows(err, cov)
    sol = np.linalg.solve(cov, err[..., None])[..., 0]
    return np.einsum("ni,ni->n", err, sol)


@njit(cache=True, nogil=True, error_model="numpy")  # x / 0 -> inf / nan, as numpy and torch
def _match_rows(s, hs, t0, tube_ids, mean, cov, ids_sorted, sid, pos):  # pragma: no cover - compiled
    """For the live ring slots s (S',) at horizon steps hs: each pedestrian of the slot's
    tube (tube_ids (S, Nmax), -1 padded) found among the truth's ids (sorted, with sid the
    sort order into pos (N, 2)) gives a row (t0, h, id, NEES of mean[slot, n, h - 1] -
    pos under cov[slot, n, h - 1]) by ``_nees2``, ``nees``'s own formula.
    Returns (rows (M, 4), n (M,) the pedestrian's index in its tube)."""
    Nmax = tube_ids.shape[1]
    rows = np.empty((s.shape[0] * Nmax, 4))
    nis = np.empty(s.shape[0] * Nmax, np.int64)
    m = 0
    last = ids_sorted.shape[0] - 1
    for a in range(s.shape[0]):
        slot, h = s[a], hs[a]
        for n in range(Nmax):
            tid = tube_ids[slot, n]
            k = min(np.searchsorted(ids_sorted, tid), last)
            if tid < 0 or ids_sorted[k] != tid:
                continue
            j = sid[k]
            e0 = mean[slot, n, h - 1, 0] - pos[j, 0]
            e1 = mean[slot, n, h - 1, 1] - pos[j, 1]
            P = cov[slot, n, h - 1]
            rows[m, 0], rows[m, 1], rows[m, 2] = t0[slot], h, tid
            rows[m, 3] = _nees2(e0, e1, P[0, 0], P[0, 1], P[1, 0], P[1, 1])
            nis[m] = n
            m += 1
    return rows[:m], nis[:m]


def l2_divergence(nees_samples, dof: int = 2, bin_width: float = 0.25, grid_step: float = 0.01,
                  x_cap: float = 1500.0) -> float:
    """L2 distance between the NEES histogram density and the chi^2(dof) pdf (module
    docstring) of the finite, non-negative samples; see :func:`l2_from_bin_counts`."""
    x = np.asarray(nees_samples, dtype=float).ravel()
    x = x[np.isfinite(x) & (x >= 0)]
    if x.size == 0:
        return float("nan")
    bins, counts = np.unique(np.floor(x / bin_width), return_counts=True)  # float: no int overflow
    return l2_from_bin_counts(bins, counts, float(x.max()), dof, bin_width, grid_step, x_cap)


def l2_from_bin_counts(bins, counts, vmax: float, dof: int = 2, bin_width: float = 0.25,
                       grid_step: float = 0.01, x_cap: float = 1500.0) -> float:
    """The L2 divergence from sparse histogram counts: ``bins`` (B,) the bin indices
    floor(x / bin_width) (float, x >= 0), ``counts`` (B,) the samples in each, ``vmax`` the
    largest sample. The one implementation for an episode's samples (``l2_divergence``)
    and the report's pooled histograms.

    Bounded memory, the dense definition's value: up to ``x_cap`` the grid is evaluated
    point by point; beyond it the chi^2 pdf is below 1e-200 (zero in the square), so each
    grid point contributes p_hat^2 of its bin and the trapezoid sum counts the grid points
    per occupied bin. Memory O(B + x_cap / grid_step), whatever vmax is."""
    bins = np.asarray(bins, dtype=float)
    order = np.argsort(bins)
    bins = bins[order]
    n = float(np.sum(counts))
    if n == 0:
        return float("nan")
    dens = np.asarray(counts, dtype=float)[order] / (n * bin_width)
    xmax = max(float(vmax), float(stats.chi2.ppf(0.9999, dof)))
    n_grid = np.ceil((xmax + grid_step) / grid_step)  # len(np.arange(0, xmax + step, step))

    def p_hat(b: np.ndarray) -> np.ndarray:
        pos = np.clip(np.searchsorted(bins, b), 0, len(bins) - 1)
        return np.where(bins[pos] == b, dens[pos], 0.0)

    nd = int(min(n_grid, np.ceil(x_cap / grid_step) + 1))
    grid = np.arange(nd) * grid_step
    edges = np.arange(int(np.ceil(grid[-1] / bin_width)) + 2) * bin_width
    f = (stats.chi2.pdf(grid, dof) - p_hat(np.searchsorted(edges, grid, side="right") - 1.0)) ** 2
    total = float(f.sum())
    f_last = float(f[-1])
    if n_grid > nd:  # beyond: pdf = 0, f = p_hat^2 on the grid points of each occupied bin
        ratio = bin_width / grid_step
        j_lo = np.maximum(np.ceil(bins * ratio - 1e-9), nd)
        j_hi = np.minimum(np.ceil((bins + 1) * ratio - 1e-9) - 1, n_grid - 1)
        total += float(np.sum(dens ** 2 * np.clip(j_hi - j_lo + 1, 0, None)))
        f_last = float(p_hat(np.array([np.floor((n_grid - 1) * grid_step / bin_width + 1e-9)]))[0] ** 2)
    return float(np.sqrt(max(grid_step * (total - 0.5 * (f[0] + f_last)), 0.0)))


def _stats(v: np.ndarray, dof: int) -> tuple[float, float]:
    if v.size == 0:
        return float("nan"), float("nan")
    return float(np.mean(v)), l2_divergence(v, dof)


class _TubeRing:
    """The last T + 1 prediction tubes in preallocated arrays, one slot per tube (oldest
    overwritten), so matching the truth against every kept tube is one vectorised pass.

    t0 (S,) tube times (NaN: empty slot); ids (S, Nmax) -1 padded; mean (S, Nmax, T', 2);
    cov (S, Nmax, T', 2, 2), float64. Nmax grows with the largest tube seen.
    """

    def __init__(self, T: int) -> None:
        self.S = int(T) + 1
        self.t0: np.ndarray | None = None
        self.next = 0
        self.T_tube = 0

    def add(self, t0: float, ids: np.ndarray, mean: np.ndarray, cov: np.ndarray) -> None:
        n, T = mean.shape[:2]
        if self.t0 is None or n > self.ids.shape[1] or T != self.T_tube:
            self._grow(max(n, 0 if self.t0 is None else self.ids.shape[1]), T)
        k = self.next
        self.next = (k + 1) % self.S
        self.t0[k] = t0
        self.ids[k] = -1
        self.ids[k, :n] = ids
        self.mean[k, :n] = mean
        self.cov[k, :n] = cov

    def _grow(self, nmax: int, T: int) -> None:
        old = None if self.t0 is None else (self.t0, self.ids, self.mean, self.cov)
        self.T_tube = T
        self.t0 = np.full(self.S, np.nan)
        self.ids = np.full((self.S, nmax), -1, dtype=int)
        self.mean = np.zeros((self.S, nmax, T, 2))
        self.cov = np.tile(np.eye(2), (self.S, nmax, T, 1, 1))
        if old is not None and old[2].shape[2] == T:
            n0 = old[1].shape[1]
            self.t0[:], self.ids[:, :n0], self.mean[:, :n0], self.cov[:, :n0] = old


class ConsistencyAccumulator:
    """Collects localization and prediction NEES samples over one episode."""

    def __init__(self, T: int = 40, dt: float = 0.05, dof: int = 2) -> None:
        self.T, self.dt, self.dof = int(T), float(dt), int(dof)
        self._tubes = _TubeRing(self.T)
        self._loc: list[tuple[float, float]] = []  # (t, value)
        self._pred: list[np.ndarray] = []  # rows (t0, h, id, value)
        self.n_nonfinite_loc = 0

    # -- feeding --------------------------------------------------------------------
    def add(self, truth, belief=None, tube=None) -> None:
        """One control step: ``truth`` has t, robot_pose, ped_ids, ped_pos (sim Truth);
        belief and tube are what the stack produced from that step's sensor frame."""
        t = float(truth.t)
        if belief is not None:
            self.add_localization(t, belief, truth.robot_pose)
        self.add_truth(t, truth.ped_ids, truth.ped_pos)
        if tube is not None:
            self.add_tube(t, tube)

    def add_localization(self, t: float, belief, true_pose) -> float:
        P = np.asarray(belief.cov, dtype=float)[:2, :2]
        e = np.asarray(belief.mean, dtype=float)[:2] - np.asarray(true_pose, dtype=float)[:2]
        if _singular_2x2(P):
            return float("nan")
        val = float(nees(e, P)[0])
        if not np.isfinite(val):  # counted, never averaged
            self.n_nonfinite_loc += 1
            return val
        self._loc.append((t, val))
        return val

    def add_tube(self, t: float, tube) -> None:
        if tube is None or tube.n == 0:
            return
        self._tubes.add(float(t), np.asarray(tube.ids, dtype=int), tube.mean.detach().cpu().numpy(),
                        tube.cov.detach().cpu().numpy())

    def add_truth(self, t: float, ids, pos) -> None:
        """Compare the realised positions at time t with every kept tube's matching step."""
        ids = np.asarray(ids, dtype=int).reshape(-1)
        pos = np.asarray(pos, dtype=float).reshape(-1, 2)
        ring = self._tubes
        if ids.size == 0 or ring.t0 is None:
            return
        hf = (t - ring.t0) / self.dt  # (S,) horizon step of each kept tube now (NaN: empty slot)
        hf = np.where(np.isfinite(hf), hf, -1.0)
        h = np.rint(hf).astype(int)
        live = (h >= 1) & (h <= min(self.T, ring.T_tube)) & (np.abs(hf - h) <= 0.25)
        if not live.any():
            return
        s = np.flatnonzero(live)
        sid = np.argsort(ids, kind="stable")
        # every (kept tube, its pedestrian still in the truth) pair: one compiled pass, the
        # rows (t0, h, id, NEES) in (tube slot, pedestrian) order, as np.nonzero gives them
        rows, ni = _match_rows(s, h[s], ring.t0, ring.ids, ring.mean, ring.cov, ids[sid], sid, pos)
        if rows.shape[0] == 0:
            return
        # rows ordered by tube age (oldest first), then by the tube's pedestrian order
        self._pred.append(rows[np.lexsort((ni, rows[:, 0]))])

    # -- results --------------------------------------------------------------------
    def loc_values(self) -> np.ndarray:
        return np.array([v for _, v in self._loc], dtype=float)

    def _all_pred_rows(self) -> np.ndarray:
        return np.concatenate(self._pred) if self._pred else np.zeros((0, 4))

    def pred_rows(self) -> np.ndarray:
        """(n, 4) rows t0, h, id, value with a finite value (non-finite ones are only
        counted: ``n_nonfinite_pred``)."""
        rows = self._all_pred_rows()
        return rows[np.isfinite(rows[:, 3])]

    @property
    def n_nonfinite_pred(self) -> int:
        rows = self._all_pred_rows()
        return int((~np.isfinite(rows[:, 3])).sum())

    def summary(self) -> dict:
        """The episode.json numbers: NEES means and L2 (nan where no samples) over the
        finite samples, and the counts of non-finite samples left out."""
        m_loc, l2_loc = _stats(self.loc_values(), self.dof)
        m_pred, l2_pred = _stats(self.pred_rows()[:, 3], self.dof)
        return {"nees_loc_mean": m_loc, "l2_loc": l2_loc, "nees_pred_mean": m_pred, "l2_pred": l2_pred,
                "n_nonfinite_nees_loc": int(self.n_nonfinite_loc), "n_nonfinite_nees_pred": self.n_nonfinite_pred}

    def details(self) -> dict:
        """Sample counts and the prediction NEES mean per horizon step (index h - 1)."""
        rows = self.pred_rows()
        by_h = [float(np.mean(rows[rows[:, 1] == h, 3])) if np.any(rows[:, 1] == h) else float("nan")
                for h in range(1, self.T + 1)]
        return {"n_loc": int(len(self._loc)), "n_pred": int(rows.shape[0]), "nees_pred_mean_by_h": by_h}

    def samples(self):
        """All samples as a pandas DataFrame with columns kind, t, h, id, value."""
        import pandas as pd

        loc = np.array(self._loc, dtype=float).reshape(-1, 2)
        rows = self.pred_rows()
        df_loc = pd.DataFrame({"kind": "loc", "t": loc[:, 0], "h": 0, "id": -1, "value": loc[:, 1]})
        df_pred = pd.DataFrame({"kind": "pred", "t": rows[:, 0], "h": rows[:, 1].astype(int),
                                "id": rows[:, 2].astype(int), "value": rows[:, 3]})
        df = pd.concat([df_loc, df_pred], ignore_index=True)
        return df.astype({"kind": str, "t": float, "h": int, "id": int, "value": float})
