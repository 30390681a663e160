"""Shared pieces of the risk estimators: rollout boxes, pedestrian Gaussians, joint
occupancy (paper eq:joint_occ) and the relevance test used for pruning."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ducct.planning.occupancy import principal_frame

PED_VAR_FLOOR = 1e-8  # [m^2]: a zero pedestrian covariance becomes a 0.1 mm Gaussian (paper model)


def rollout_boxes(positions: torch.Tensor, inflate: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-step box spanned by all rollouts, inflated (paper Sec. IV-C).

    positions (K, T, 2) -> lo (T, 2), hi (T, 2). (aminmax: one pass over the strided
    rollout view, half the time of amin + amax; min and max are exact either way.)"""
    lo, hi = torch.aminmax(positions, dim=0)
    return lo - inflate, hi + inflate


@dataclass
class PedGaussians:
    """Pedestrian tubes in their principal frames, for density evaluation.

    mean (N, T, 2); lam (N, T, 2) eigenvalues (floored), major first; cos/sin (N, T)
    of the major axis; norm (N, T) = 1 / (2 pi sqrt(lam1 lam2)); sd_max (N, T).
    """

    mean: torch.Tensor
    lam: torch.Tensor
    cos: torch.Tensor
    sin: torch.Tensor
    norm: torch.Tensor

    @property
    def n(self) -> int:
        return int(self.mean.shape[0])

    @property
    def sd_max(self) -> torch.Tensor:
        return self.lam[..., 0].sqrt()

    @property
    def sd_min(self) -> torch.Tensor:
        return self.lam[..., 1].sqrt()

    @staticmethod
    def from_tube(mean: torch.Tensor, cov: torch.Tensor, var_floor: float = PED_VAR_FLOOR) -> "PedGaussians":
        lam, c, s = principal_frame(cov)
        lam = lam.clamp(min=var_floor)
        norm = 1.0 / (2.0 * math.pi * torch.sqrt(lam[..., 0] * lam[..., 1]))
        return PedGaussians(mean, lam, c, s, norm)

    def select(self, o: torch.Tensor, t: torch.Tensor) -> "PedGaussians":
        """Gather (o, t) index tensors of equal shape -> fields of that shape."""
        return PedGaussians(self.mean[o, t], self.lam[o, t], self.cos[o, t], self.sin[o, t], self.norm[o, t])


def clipped_density(dx: torch.Tensor, dy: torch.Tensor, lam: torch.Tensor, c: torch.Tensor, s: torch.Tensor, norm: torch.Tensor, clip: bool = True) -> torch.Tensor:
    """min(1, N(d; 0, Sigma)) for d = (dx, dy) = x - mu, Sigma given by its principal
    frame (broadcast). The paper model's pedestrian occupancy P_o,t(x); clip=False: the
    bare density N(d; 0, Sigma) (official DRA-MPPI)."""
    xi1 = c * dx + s * dy
    xi2 = -s * dx + c * dy
    q = xi1 * xi1 / lam[..., 0] + xi2 * xi2 / lam[..., 1]
    p = norm * torch.exp(-0.5 * q)
    return p.clamp(max=1.0) if clip else p


def joint_from_log(log_one_minus: torch.Tensor) -> torch.Tensor:
    """1 - prod(1 - p) from sum log(1 - p), accurate for small p: -expm1(sum)."""
    return -torch.expm1(log_one_minus)


def joint_occupancy_points(x: torch.Tensor, peds: PedGaussians, clip: bool = True) -> torch.Tensor:
    """P_joint (eq:joint_occ) at points x (T, M, 2) from all pedestrians -> (T, M).

    clip=False: 1 - prod_o (1 - N(x; mu_o, Sigma_o)) with the bare densities (a factor
    1 - N can be negative, so the product is formed directly, not through log1p)."""
    if peds.n == 0:
        return x.new_zeros(x.shape[:-1])
    mu = peds.mean.transpose(0, 1).unsqueeze(2)  # (T, N, 1, 2)
    d = x.unsqueeze(1) - mu  # (T, N, M, 2)
    tn = lambda a: a.transpose(0, 1).unsqueeze(2)  # (N, T) -> (T, N, 1)
    lam = peds.lam.transpose(0, 1).unsqueeze(2)  # (T, N, 1, 2)
    p = clipped_density(d[..., 0], d[..., 1], lam, tn(peds.cos), tn(peds.sin), tn(peds.norm), clip)
    if not clip:
        return 1.0 - torch.prod(1.0 - p, dim=1)
    return joint_from_log(torch.log1p(-p).sum(dim=1))


def box_relevance(lo: torch.Tensor, hi: torch.Tensor, mean: torch.Tensor, sd: torch.Tensor, n_sigmas: float) -> torch.Tensor:
    """(T, N) bool: pedestrian o matters at step t if its mean (N, T, 2) is within
    n_sigmas * sd (N, T) of the box [lo, hi] (T, 2)."""
    gap = torch.maximum(lo.unsqueeze(0) - mean, mean - hi.unsqueeze(0)).clamp(min=0.0)  # (N, T, 2)
    dist = gap.norm(dim=-1)
    return (dist <= n_sigmas * sd).transpose(0, 1)
