"""One-tube uncertainty propagation of the localization belief (paper Sec. IV-A).

The pose belief N(x0, P0) (paper eq:gaussian_state) is pushed through the unicycle
dynamics along the previous cycle's optimal controls U*_prev with a prediction-only
unscented transform and **no process noise**. All rollouts of the current cycle share
the resulting covariance sequence {Sigma_t}; the risk estimators use its position
block Sigma_{p,t} (correlations with the heading discarded, as the paper says).

Design decisions
----------------
* Without process noise the state at step t is a deterministic function of x0,
  x_t = F_t(x0) (the composition of the dynamics along U*_prev). By default the
  sigma points of N(x0, P0) are drawn once and rolled out through the whole horizon,
  i.e. the unscented transform of the composite map F_t at every t. That is cheaper
  (one batched rollout of 2n+1 = 7 states) and keeps more of the nonlinearity than
  re-drawing sigma points from (mean_t, cov_t) at every step, which is offered as
  ``resample=True``.
* Default scaling alpha = 1, beta = 2, kappa = 0: for n = 3 this is Julier's
  n + lambda = 3 choice, matched to the Gaussian's fourth moment, with all-positive
  weights (W0 = 0 for the mean). Small alphas (1e-3, common in filters) give
  large negative centre weights; the computation runs in float64, so they also work.
* The heading is an angle: means are circular (atan2 of the weighted sin/cos sums),
  differences are wrapped to (-pi, pi].
* The matrix square root is an eigen-decomposition with eigenvalues clamped at zero,
  so a zero (ground-truth localization) or singular P0 gives coincident sigma points
  and exactly zero covariances, never NaN.

Everything is computed in float64 numpy on the host (it is 7 states x T steps, where
torch's per-op dispatch cost several times the arithmetic) and returned in the dtype
and on the device of ``x0`` (float32 in the planner).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ducct.planning import dynamics

__all__ = ["unscented_tube", "ut_weights", "robot_tube", "robot_position_cov"]


def _wrap(a):
    return np.arctan2(np.sin(a), np.cos(a))


def ut_weights(n: int, alpha: float, beta: float, kappa: float) -> tuple[float, list[float], list[float]]:
    """Scaled unscented transform: returns (gamma, Wm, Wc) for 2n+1 sigma points,
    gamma = sqrt(n + lambda), lambda = alpha^2 (n + kappa) - n."""
    lam = alpha * alpha * (n + kappa) - n
    c = n + lam
    if c <= 0:
        raise ValueError(f"unscented_tube: n + lambda must be > 0, got {c} (alpha={alpha}, kappa={kappa})")
    wm = [lam / c] + [0.5 / c] * (2 * n)
    wc = [lam / c + (1.0 - alpha * alpha + beta)] + [0.5 / c] * (2 * n)
    return math.sqrt(c), wm, wc


def _psd_sqrt_columns(P: np.ndarray) -> np.ndarray:
    """Columns S[:, i] with S S^T = P (P symmetrised, negative eigenvalues clamped)."""
    P = 0.5 * (P + P.T)
    if not np.isfinite(P).all():
        raise ValueError("unscented_tube: P0 contains non-finite values")
    if not P.any():
        return np.zeros_like(P)
    evals, evecs = np.linalg.eigh(P)
    return evecs * np.sqrt(np.clip(evals, 0.0, None))[None, :]


def _sigma_points(mean: np.ndarray, S: np.ndarray, gamma: float) -> np.ndarray:
    """(2n+1, 3) from the square-root columns S (3, 3)."""
    G = (S * gamma).T  # row i = offset i
    return np.concatenate((mean[None], mean + G, mean - G), axis=0)


def _moments(chi: np.ndarray, wm: np.ndarray, wc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean/cov of sigma points chi (..., S, 3); yaw circular."""
    mx = chi[..., 0] @ wm
    my = chi[..., 1] @ wm
    myaw = np.arctan2(np.sin(chi[..., 2]) @ wm, np.cos(chi[..., 2]) @ wm)
    mean = np.stack((mx, my, myaw), axis=-1)
    d = chi - mean[..., None, :]
    d[..., 2] = _wrap(d[..., 2])
    cov = np.swapaxes(wc[:, None] * d, -1, -2) @ d
    cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    return mean, cov


def _to_numpy64(a) -> np.ndarray:
    if torch.is_tensor(a):
        a = a.detach().cpu().numpy()
    return np.asarray(a, dtype=np.float64)


def unscented_tube(
    x0: torch.Tensor,
    P0: torch.Tensor,
    controls: torch.Tensor,
    dt: float,
    alpha: float = 1.0,
    beta: float = 2.0,
    kappa: float = 0.0,
    resample: bool = False,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Prediction-only unscented transform of N(x0, P0) along ``controls``.

    x0: (3,) pose [x, y, yaw]; P0: (3, 3) covariance (zero / singular allowed);
    controls: (T, 2) [v, omega] (the previous cycle's U*); dt: step [s]; torch tensors
    or numpy arrays. resample: re-draw sigma points from (mean_t, cov_t) at every step
    instead of propagating one sigma set through the whole horizon (module docstring).
    Returns mean (T+1, 3) and cov (T+1, 3, 3), index 0 = the belief itself
    (P0 symmetrised and clamped PSD), in x0's dtype and on x0's device (float32 on the
    CPU for numpy inputs). The arithmetic runs in float64 numpy on the host: 7 sigma
    points x T steps, where torch's per-op dispatch cost several times the arithmetic.
    """
    if torch.is_tensor(x0):
        out_dtype = x0.dtype if x0.is_floating_point() else torch.float32
        dev = x0.device
    else:
        out_dtype, dev = torch.float32, torch.device("cpu")
    x0d = _to_numpy64(x0).reshape(3)
    P0d = _to_numpy64(P0).reshape(3, 3)
    U = _to_numpy64(controls).reshape(-1, 2)
    T = U.shape[0]
    gamma, wm, wc = ut_weights(3, alpha, beta, kappa)
    wm_a, wc_a = np.array(wm), np.array(wc)
    S0 = _psd_sqrt_columns(P0d)

    if not resample:
        chi0 = _sigma_points(x0d, S0, gamma)  # (7, 3)
        traj = dynamics.rollout(chi0, np.broadcast_to(U, (chi0.shape[0], T, 2)), dt)  # (7, T+1, 3)
        mean, cov = _moments(traj.transpose(1, 0, 2), wm_a, wc_a)  # (T+1, 3), (T+1, 3, 3)
        # step 0 is the belief itself (exact, up to the PSD clamp)
        mean[0] = x0d
    else:
        means, covs = [x0d], [np.zeros((3, 3))]
        m, S = x0d, S0
        for t in range(T):
            chi = dynamics.step(_sigma_points(m, S, gamma), np.broadcast_to(U[t], (7, 2)), dt)
            m, P = _moments(chi, wm_a, wc_a)
            S = _psd_sqrt_columns(P)
            means.append(m)
            covs.append(P)
        mean, cov = np.stack(means), np.stack(covs)
    cov[0] = S0 @ S0.T
    if not S0.any():  # exact belief: exactly zero covariances
        cov = np.zeros_like(cov)
    # keep the heading of the mean continuous with x0 (no wrap jumps along the tube)
    if mean.shape[0] > 1:
        dyaw = _wrap(np.diff(mean[:, 2]))
        mean[:, 2] = x0d[2] + np.concatenate(([0.0], np.cumsum(dyaw)))
    return (torch.from_numpy(mean).to(dev, out_dtype), torch.from_numpy(cov).to(dev, out_dtype))


def robot_tube(
    belief,
    u_prev: torch.Tensor,
    dt: float,
    **ut_params,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The one-tube of a ``PoseBelief`` along the previous U* (T, 2).

    belief.mean (3,) and belief.cov (3, 3) may be numpy or torch. Returns
    (mean (T+1, 3), cov (T+1, 3, 3)) float32 on u_prev's device — what
    ``CycleRecord.robot_tube_mean / robot_tube_cov`` hold.
    """
    dtype = u_prev.dtype if u_prev.is_floating_point() else torch.float32
    mean, cov = unscented_tube(belief.mean, belief.cov, u_prev, dt, **ut_params)  # float64 inside, either input
    return mean.to(u_prev.device, dtype), cov.to(u_prev.device, dtype)


def robot_position_cov(belief, u_prev: torch.Tensor, dt: float, **ut_params) -> torch.Tensor:
    """Sigma_{p,t}, t = 0..T: the (T+1, 2, 2) position block of ``robot_tube`` —
    what ``RolloutBatch.robot_cov`` holds for DUCCT (DRA passes zeros)."""
    return robot_tube(belief, u_prev, dt, **ut_params)[1][:, :2, :2].contiguous()
