"""Goal-directed pedestrian predictor (paper Sec. IV-E, docs/design.md §4 and §6).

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

    Sigma_0 = Sigma_init (tube_start = sigma_init, the default, docs/design.md §4)  or  P (tube_start = posterior),
    Sigma_{t+1} = kappa_pred (F Sigma_t F^T + Q),

Q the continuous white-noise-acceleration noise of density ``process_noise`` over dt.
The tube carries the position block of Sigma_1..Sigma_T.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from numba import njit

from ducct.estimation.calibration import PredictionCalibration
from ducct.estimation.tracking import PedestrianTracker, cv_process_noise, cv_transition
from ducct.messages import PedestrianPrior, PredictionTube
from ducct.tensors import float32_tensor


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
    _target_: str = field(default="ducct.estimation.prediction.GoalDirectedPredictor", repr=False)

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


def infer_targets(p: np.ndarray, v: np.ndarray, wp: np.ndarray, M: np.ndarray, cyclic: np.ndarray, r_goal: float,
                  min_speed: float, align_weight: float) -> np.ndarray:
    """Index of the waypoint each pedestrian most likely heads to, (N,).

    p, v: (N, 2); wp: (N, Mmax, 2) routes padded after their M (N,) waypoints; cyclic (N,).
    Segment i runs wp[i] -> wp[(i + 1) % M] (the closing one only on a cyclic route); its
    cost is the distance to it plus align_weight (1 - cos angle(v, segment)) when
    |v| >= min_speed; the target is the cheapest segment's end, or the waypoint after it
    when p is already within r_goal of that end.
    """
    return _infer_targets(np.ascontiguousarray(p, dtype=float), np.ascontiguousarray(v, dtype=float),
                          np.ascontiguousarray(wp, dtype=float), np.ascontiguousarray(M, dtype=np.int64),
                          np.ascontiguousarray(cyclic, dtype=np.bool_), float(r_goal), float(min_speed),
                          float(align_weight))


@njit(cache=True, nogil=True)
def _infer_targets(p, v, wp, M, cyclic, r_goal, min_speed, align_weight):  # pragma: no cover - compiled
    """``infer_targets`` in compiled loops, one pedestrian and segment at a time."""
    N, Mmax = wp.shape[0], wp.shape[1]
    out = np.zeros(N, dtype=np.int64)
    cost = np.empty(Mmax)
    for i in range(N):
        m = M[i]
        if m <= 1:
            continue
        speed = np.sqrt(v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
        moving = speed >= min_speed
        n_seg = m if cyclic[i] else m - 1
        for a in range(Mmax):
            b = (a + 1) % m
            dx, dy = wp[i, b, 0] - wp[i, a, 0], wp[i, b, 1] - wp[i, a, 1]
            L2 = max(dx * dx + dy * dy, 1e-12)
            rx, ry = p[i, 0] - wp[i, a, 0], p[i, 1] - wp[i, a, 1]
            s = min(max((rx * dx + ry * dy) / L2, 0.0), 1.0)
            ex, ey = rx - s * dx, ry - s * dy
            c = np.sqrt(ex * ex + ey * ey)
            if moving:
                c = c + align_weight * (1.0 - (dx * v[i, 0] + dy * v[i, 1]) / (np.sqrt(L2) * speed))
            cost[a] = c if a < n_seg else np.inf
        # ties (e.g. beyond the end of a back-and-forth route, both directions of one segment
        # are equally near) go to the first segment, robustly to rounding; a NaN cost (as
        # numpy's min) picks segment 0
        cmin, nan = np.inf, False
        for a in range(Mmax):
            if np.isnan(cost[a]):
                nan = True
            elif cost[a] < cmin:
                cmin = cost[a]
        k = 0
        if not nan:
            while not cost[k] <= cmin + 1e-9:
                k += 1
        tgt = (k + 1) % m
        # already inside the switching radius of that waypoint: it heads to the next one
        gx, gy = wp[i, tgt, 0] - p[i, 0], wp[i, tgt, 1] - p[i, 1]
        if np.sqrt(gx * gx + gy * gy) < r_goal and (cyclic[i] or tgt < m - 1):
            tgt = (tgt + 1) % m
        out[i] = tgt
    return out


def infer_target(p: np.ndarray, v: np.ndarray, wp: np.ndarray, cyclic: bool, r_goal: float,
                 min_speed: float, align_weight: float) -> int:
    """``infer_targets`` for one pedestrian: p, v (2,), route wp (M, 2)."""
    wp = np.asarray(wp, float).reshape(-1, 2)
    return int(infer_targets(np.asarray(p, float).reshape(1, 2), np.asarray(v, float).reshape(1, 2), wp[None],
                             np.array([wp.shape[0]]), np.array([bool(cyclic)]), r_goal, min_speed, align_weight)[0])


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
        # every route padded into one array, so a cycle's lookups are one fancy index
        wps = [np.asarray(p.waypoints, dtype=float).reshape(-1, 2) for p in self.priors.values()]
        self._route_row = {pid: k for k, pid in enumerate(self.priors)}
        self._route_len = np.array([w.shape[0] for w in wps] or [1], dtype=int)
        self._route_cyclic = np.array([bool(p.cyclic) for p in self.priors.values()] or [False])
        self._routes = np.zeros((max(len(wps), 1), int(self._route_len.max()), 2))
        for k, w in enumerate(wps):
            self._routes[k, : w.shape[0]] = w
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
        """Goal-directed means (N, T, 2) for states x (N, 4): the waypoint inference and the
        leg walk, both compiled per pedestrian."""
        cfg = self.cfg
        T, dt = int(cfg.T), float(cfg.dt)
        p = x[:, :2].astype(float)
        v = x[:, 2:4].astype(float)
        speed = np.minimum(np.linalg.norm(v, axis=1), float(cfg.max_speed))
        row = np.array([self._route_row.get(int(i), -1) for i in ids], dtype=int)
        has = row >= 0
        r = np.where(has, row, 0)
        wp, M, cyc = self._routes[r], np.where(has, self._route_len[r], 1), has & self._route_cyclic[r]
        tgt = np.where(has, infer_targets(p, v, wp, M, cyc, cfg.r_goal, cfg.min_speed, cfg.align_weight), 0)
        self.last_targets.update((int(i), int(k)) for i, k in zip(ids[has], tgt[has]))
        # float64 / int64 / bool arrays as they are (the compiled walk is typed on them)
        return _walk_legs(p, v, has, wp, M, cyc, tgt, speed * dt, T, dt, float(cfg.r_goal), T + 2 * int(M.max(initial=1)))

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
        return PredictionTube(
            ids=ids.copy(),
            current=float32_tensor(x[:, :2], dev),
            mean=float32_tensor(mean, dev),
            cov=float32_tensor(cov, dev),
        )


@njit(cache=True, nogil=True)
def _walk_legs(p, v, has, wp, M, cyc, tgt, step, T, dt, r, max_legs):  # pragma: no cover - compiled
    """The goal-directed walk of T steps, (N, T, 2), one straight leg at a time.

    p, v (N, 2); has (N,) bool (a prior: else the mean walks CV); wp (N, Mmax, 2) routes,
    M (N,) their lengths, cyc (N,) cyclic; tgt (N,) the current waypoints; step (N,) the
    move per step [m]; r the switching radius; at most ``max_legs`` legs + switches.

    Step by step the mean moves min(step, dist) towards its target waypoint and switches to
    the next one at the start of a step when it is within r (at most one switch per step).
    On a leg towards a fixed target g from q (D = |g - q|) the position after k moves is
    g + (q - g) max(D - k step, 0) / D, and the switch comes before move
    k* = floor((D - r) / step) + 1: so the loop runs once per leg, not once per step.
    Each pedestrian walks on its own, in compiled loops: numpy's (N, T) form of the same
    expressions cost 0.3 ms per cycle in small-array overhead."""
    N = p.shape[0]
    out = np.empty((N, T, 2))
    for i in range(N):
        for k in range(T):  # CV everywhere first
            tk = dt * (k + 1)
            out[i, k, 0] = p[i, 0] + v[i, 0] * tk
            out[i, k, 1] = p[i, 1] + v[i, 1] * tk
        if not has[i]:
            continue
        px, py, ti, m, st = p[i, 0], p[i, 1], tgt[i], M[i], step[i]
        done, just = 0, False  # steps written so far; switched at the start of step `done`
        for _ in range(max_legs):
            if done >= T:
                break
            gx, gy = wp[i, ti, 0], wp[i, ti, 1]
            dx, dy = gx - px, gy - py
            dd = dx * dx + dy * dy
            can = m > 1 and (cyc[i] or ti < m - 1)
            if can and not just and dd < r * r:  # switch at the start of step `done`, before its move
                ti, just = (ti + 1) % m, True
                continue
            D = np.sqrt(dd)
            k_sw = np.floor((D - r) / st) + 1.0 if can and st > 0 else np.inf
            k_sw = max(k_sw, 1.0)  # at least one move on a leg
            n_mv = int(min(k_sw, float(T - done)))
            scale = 1.0 / D if D > 1e-9 else 0.0
            for k in range(1, n_mv + 1):
                j = done + k - 1
                if D > 1e-9:
                    rem = max(D - k * st, 0.0)  # distance left after k moves
                    f = rem * scale
                    out[i, j, 0], out[i, j, 1] = gx - dx * f, gy - dy * f
                else:  # at the target: stays
                    out[i, j, 0], out[i, j, 1] = px, py
            if n_mv > 0:
                px, py = out[i, done + n_mv - 1, 0], out[i, done + n_mv - 1, 1]
            switch = n_mv == k_sw and done + n_mv < T
            done += n_mv
            if switch:
                ti = (ti + 1) % m
            just = switch
    return out
