"""Ground-truth episode metrics of paper Sec. V-B-3 / V-C-1 and docs/design.md §9.

All functions take plain numpy arrays of the logged steps so the report can recompute
them from steps.parquet.
"""

from __future__ import annotations

import numpy as np

LOG_CLIP = 1e-6  # P-hat is clipped to [1e-6, 1 - 1e-6] before the log loss


def travel_metrics(t: np.ndarray, speed: np.ndarray, success: bool, t_end: float) -> dict:
    """TD = time to reach the goal region (the episode length when it failed);
    AV = mean true forward speed |v| over the episode's steps."""
    return {"td_s": float(t_end), "av_mps": float(np.mean(np.abs(speed))) if len(speed) else 0.0}


def collision_rate(min_dist: np.ndarray, l_combined: float) -> float:
    """CR [%]: share of steps whose robot-pedestrian centre distance is below l_combined."""
    return float(100.0 * np.mean(min_dist < l_combined)) if len(min_dist) else 0.0


def calibration_scores(p_hat: np.ndarray, c: np.ndarray) -> dict:
    """APR [%] (mean predicted executed-step risk), Brier score and log loss of P-hat_t
    against the labels C_t. Steps without a prediction (NaN, e.g. Vanilla) are skipped;
    with none left, every score is NaN."""
    ok = np.isfinite(p_hat)
    if not ok.any():
        return {"apr": float("nan"), "brier": float("nan"), "log_loss": float("nan")}
    p, y = np.asarray(p_hat[ok], float), np.asarray(c[ok], float)
    pc = np.clip(p, LOG_CLIP, 1.0 - LOG_CLIP)
    return {
        "apr": float(100.0 * p.mean()),
        "brier": float(np.mean((p - y) ** 2)),
        "log_loss": float(-np.mean(y * np.log(pc) + (1.0 - y) * np.log(1.0 - pc))),
    }


def sample_indices(t: np.ndarray, hz: float) -> np.ndarray:
    """Indices of the steps closest after each 1/hz tick (the evaluator's sampling)."""
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    ticks = np.arange(t[0], t[-1] + 1e-9, 1.0 / hz)
    return np.unique(np.searchsorted(t, ticks - 1e-9))


STOP_V, STOP_W, REVERSE_V = 0.05, 0.05, -0.05  # [m/s], [rad/s], [m/s] (issue 11 §2)


def motion_metrics(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, v: np.ndarray, w: np.ndarray,
                   goal, dt: float) -> dict:
    """Motion realism over the logged steps, each step lasting ``dt`` [s]:

    - ``reverse_s``: time driving backwards, v < -0.05 m/s;
    - ``facing_away_s``: time with cos(yaw - bearing to the goal) < 0;
    - ``stopped_s``: time with |v| < 0.05 m/s and |w| < 0.05 rad/s;
    - ``heading_change_rad``: sum of |wrap(yaw_{i+1} - yaw_i)| over consecutive steps,
      and ``heading_change_turns`` = that / 2 pi.

    x, y, yaw, v, w: (N,) true pose and twist after each step; goal: (2,).
    """
    x, y, yaw, v, w = (np.asarray(a, float) for a in (x, y, yaw, v, w))
    bearing = np.arctan2(goal[1] - y, goal[0] - x)
    dyaw = np.angle(np.exp(1j * np.diff(yaw)))  # wrapped to (-pi, pi]
    turn = float(np.abs(dyaw).sum())
    return {
        "reverse_s": float(dt * np.count_nonzero(v < REVERSE_V)),
        "facing_away_s": float(dt * np.count_nonzero(np.cos(yaw - bearing) < 0.0)),
        "stopped_s": float(dt * np.count_nonzero((np.abs(v) < STOP_V) & (np.abs(w) < STOP_W))),
        "heading_change_rad": turn,
        "heading_change_turns": turn / (2.0 * np.pi),
    }
