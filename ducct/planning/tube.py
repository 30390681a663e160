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

Everything is computed in float64 on the inputs' device (it is 7 states x T steps)
and returned in the dtype of ``x0`` (float32 in the planner).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ducct.planning import dynamics

__all__ = ["unscented_tube", "ut_weights", "robot_tube", "robot_position_cov"]


def _wrap(a: torch.Tensor) -> torch.Tensor:
    return torch.atan2(torch.sin(a), torch.cos(a))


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


def _psd_sqrt_columns(P: torch.Tensor) -> torch.Tensor:
    """Columns S[:, i] with S S^T = P (P symmetrised, negative eigenvalues clamped)."""
    P = 0.5 * (P + P.transpose(-1, -2))
    if not torch.isfinite(P).all():
        raise ValueError("unscented_tube: P0 contains non-finite values")
    if torch.count_nonzero(P) == 0:
        return torch.zeros_like(P)
    evals, evecs = torch.linalg.eigh(P)
    return evecs * evals.clamp(min=0.0).sqrt().unsqueeze(-2)


def _sigma_points(mean: torch.Tensor, P: torch.Tensor, gamma: float) -> torch.Tensor:
    S = _psd_sqrt_columns(P) * gamma  # (3, 3), column i = offset i
    return torch.cat((mean.unsqueeze(0), mean + S.T, mean - S.T), dim=0)  # (2n+1, 3)


def _moments(chi: torch.Tensor, wm: torch.Tensor, wc: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Weighted mean/cov of sigma points chi (..., S, 3); yaw circular."""
    wm_ = wm.view(*([1] * (chi.dim() - 2)), -1)
    mx = (wm_ * chi[..., 0]).sum(-1)
    my = (wm_ * chi[..., 1]).sum(-1)
    myaw = torch.atan2((wm_ * torch.sin(chi[..., 2])).sum(-1), (wm_ * torch.cos(chi[..., 2])).sum(-1))
    mean = torch.stack((mx, my, myaw), dim=-1)
    d = chi - mean.unsqueeze(-2)
    d = torch.cat((d[..., :2], _wrap(d[..., 2:3])), dim=-1)
    wc_ = wc.view(*([1] * (chi.dim() - 2)), -1, 1)
    cov = (wc_ * d).transpose(-1, -2) @ d
    cov = 0.5 * (cov + cov.transpose(-1, -2))
    return mean, cov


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
    controls: (T, 2) [v, omega] (the previous cycle's U*); dt: step [s].
    resample: re-draw sigma points from (mean_t, cov_t) at every step instead of
    propagating one sigma set through the whole horizon (module docstring).
    Returns mean (T+1, 3) and cov (T+1, 3, 3), index 0 = the belief itself
    (P0 symmetrised and clamped PSD), in x0's dtype and on x0's device.
    """
    out_dtype = x0.dtype if x0.is_floating_point() else torch.float32
    dev = x0.device
    x0d = x0.to(dev, torch.float64).reshape(3)
    P0d = torch.as_tensor(P0).to(dev, torch.float64).reshape(3, 3)
    U = torch.as_tensor(controls).to(dev, torch.float64).reshape(-1, 2)
    T = U.shape[0]
    gamma, wm, wc = ut_weights(3, alpha, beta, kappa)
    wm_t = torch.tensor(wm, dtype=torch.float64, device=dev)
    wc_t = torch.tensor(wc, dtype=torch.float64, device=dev)

    if not resample:
        chi0 = _sigma_points(x0d, P0d, gamma)  # (7, 3)
        traj = dynamics.rollout(chi0, U.unsqueeze(0).expand(chi0.shape[0], T, 2), dt)  # (7, T+1, 3)
        mean, cov = _moments(traj.transpose(0, 1), wm_t, wc_t)  # (T+1, 3), (T+1, 3, 3)
        # step 0 is the belief itself (exact, up to the PSD clamp)
        mean[0] = x0d
    else:
        means, covs = [x0d], [None]
        m, P = x0d, P0d
        for t in range(T):
            chi = _sigma_points(m, P, gamma)
            chi = dynamics.step(chi, U[t].expand(chi.shape[0], 2), dt)
            m, P = _moments(chi, wm_t, wc_t)
            means.append(m)
            covs.append(P)
        mean = torch.stack(means)
        cov = torch.stack([torch.zeros(3, 3, dtype=torch.float64, device=dev)] + covs[1:])
    S0 = _psd_sqrt_columns(P0d)
    cov[0] = S0 @ S0.T
    if torch.count_nonzero(S0) == 0:  # exact belief: exactly zero covariances
        cov = torch.zeros_like(cov)
    # keep the heading of the mean continuous with x0 (no wrap jumps along the tube)
    if mean.shape[0] > 1:
        dyaw = _wrap(torch.diff(mean[:, 2]))
        mean[:, 2] = x0d[2] + torch.cat((mean.new_zeros(1), torch.cumsum(dyaw, 0)))
    return mean.to(out_dtype), cov.to(out_dtype)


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
    dev = u_prev.device
    dtype = u_prev.dtype if u_prev.is_floating_point() else torch.float32
    x0 = torch.as_tensor(np.asarray(belief.mean, dtype=np.float64) if not torch.is_tensor(belief.mean) else belief.mean)
    P0 = torch.as_tensor(np.asarray(belief.cov, dtype=np.float64) if not torch.is_tensor(belief.cov) else belief.cov)
    mean, cov = unscented_tube(x0.to(dev, torch.float64), P0.to(dev, torch.float64), u_prev, dt, **ut_params)
    return mean.to(dtype), cov.to(dtype)


def robot_position_cov(belief, u_prev: torch.Tensor, dt: float, **ut_params) -> torch.Tensor:
    """Sigma_{p,t}, t = 0..T: the (T+1, 2, 2) position block of ``robot_tube`` —
    what ``RolloutBatch.robot_cov`` holds for DUCCT (DRA passes zeros)."""
    return robot_tube(belief, u_prev, dt, **ut_params)[1][:, :2, :2].contiguous()
