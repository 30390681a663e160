"""Collision-risk estimation for the risk-aware controllers (paper Sec. IV-B..D,
docs/design.md §4 and §11): one mechanism, configured for DUCCT-MPPI or DRA-MPPI.

Entry point::

    res = estimate_risk(cfg, positions, robot_cov, tube, generator)
    res.p       # (K, T) P_hat_{k,t}, t = 1..T
    res.stderr  # (K, T) MC standard error (estimator=mc), else None

What is estimated (model=paper). With P_joint (eq:joint_occ) built from the pedestrian
occupancies P_o,t = min(1, N(x; mu_o,t, Sigma_o,t)) (the Gaussian density of the
centre clipped to [0, 1] as the paper states; ``clip_density=false`` keeps the bare
density, as the official DRA-MPPI code does) and the robot kernel k (erf: eq:occ_closed_form with
Sigma_p,t; disk: 1[|x - p| <= r], r = l_robot + l_person), both estimators target

    paper: (M / A_t) int_{B_t} P_joint(x) k(x - p_k,t) dx      (eq:collision_est)
    area:            int_{B_t} P_joint(x) k(x - p_k,t) dx
    self:  M int_{B_t} P_joint k / int_{B_t} k                (DRA's mean in the footprint)

with B_t the rollout box of Sec. IV-C (inflated by L = side/2, or r), A_t its area
and M = int k (side^2, or pi r^2). ``mc`` samples it (the paper), ``grid`` integrates
it deterministically (``grid.py``). The estimates are not clipped to 1 (the disk
kernel's can exceed 1 with several overlapping pedestrians); the exact model is a
probability by construction.

model=exact (issue 7, ``exact.py``): P_o = P(x_o - p in region) with both
uncertainties, P_hat = 1 - prod_o (1 - P_o); estimator/kernel/normalisation unused.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from ducct.planning.risk.common import PedGaussians, rollout_boxes
from ducct.planning.risk.config import RiskConfig
from ducct.planning.risk.exact import exact_risk, ncx2_cdf_2dof
from ducct.planning.risk.geometry import CollisionGeometry
from ducct.planning.risk.grid import grid_risk
from ducct.planning.risk.mc import mc_risk

__all__ = [
    "CollisionGeometry",
    "RiskConfig",
    "RiskResult",
    "estimate_risk",
    "joint_occupancy_field",
    "ncx2_cdf_2dof",
    "rollout_boxes",
]


@dataclass
class RiskResult:
    """p (K, T): P_hat_{k,t} for t = 1..T; stderr (K, T) for estimator=mc, else None;
    info: diagnostics (grid geometry per step, number of pedestrian-step pairs)."""

    p: torch.Tensor
    stderr: torch.Tensor | None = None
    info: dict = field(default_factory=dict)


def _tube_tensors(tube, T: int, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    if tube is None or tube.n == 0:
        return like.new_zeros(0, T, 2), like.new_zeros(0, T, 2, 2)
    mean = tube.mean.to(like.device, like.dtype)
    cov = tube.cov.to(like.device, like.dtype)
    if mean.shape[1] < T:
        raise ValueError(f"risk: prediction tube has {mean.shape[1]} steps, rollouts need {T}")
    return mean[:, :T], cov[:, :T]


def estimate_risk(
    cfg: RiskConfig,
    positions: torch.Tensor,
    robot_cov: torch.Tensor | None,
    tube,
    generator: torch.Generator | None = None,
) -> RiskResult:
    """P_hat_{k,t} for all rollouts and steps.

    cfg: RiskConfig (or a mapping accepted by RiskConfig.from_any);
    positions: (K, T, 2) rollout positions at t = 1..T (``states[:, 1:, :2]``);
    robot_cov: (T, 2, 2) one-tube position covariance Sigma_p,t at t = 1..T
        (``robot_cov[1:]``), or None / zeros for a deterministic robot;
    tube: ``PredictionTube`` (mean (N, T', 2), cov (N, T', 2, 2), T' >= T; the first T
        steps are used) or None; generator: torch.Generator on positions' device,
        required by estimator=mc (the only random part).
    Runs on positions' device and dtype. No pedestrians -> zeros.
    """
    if not isinstance(cfg, RiskConfig):
        cfg = RiskConfig.from_any(cfg)
    if positions.dim() != 3 or positions.shape[-1] != 2:
        raise ValueError(f"risk: positions must be (K, T, 2), got {tuple(positions.shape)}")
    K, T, _ = positions.shape
    if robot_cov is None:
        robot_cov = positions.new_zeros(T, 2, 2)
    robot_cov = robot_cov.to(positions.device, positions.dtype)
    if tuple(robot_cov.shape) != (T, 2, 2):
        raise ValueError(f"risk: robot_cov must be (T, 2, 2) = ({T}, 2, 2) for steps 1..T, got {tuple(robot_cov.shape)}")
    mean, cov = _tube_tensors(tube, T, positions)
    info: dict = {}
    if mean.shape[0] == 0:
        zeros = positions.new_zeros(K, T)
        return RiskResult(zeros, zeros.clone() if (cfg.model == "paper" and cfg.estimator == "mc") else None, info)
    if cfg.model == "exact":
        return RiskResult(exact_risk(cfg, positions, robot_cov, mean, cov, info), None, info)
    peds = PedGaussians.from_tube(mean, cov)
    if cfg.estimator == "mc":
        if generator is None:
            raise ValueError("risk: estimator=mc needs a torch.Generator (no global RNG)")
        p, se = mc_risk(cfg, positions, robot_cov, peds, generator)
        return RiskResult(p, se, info)
    return RiskResult(grid_risk(cfg, positions, robot_cov, peds, info), None, info)


def joint_occupancy_field(tube, t: int, xs: torch.Tensor, ys: torch.Tensor, cfg=None) -> torch.Tensor:
    """P_joint of the paper model at step index t (0-based, i.e. time (t+1) dt) on the
    grid xs (W,) x ys (H,) -> (H, W): the occupancy field the viewer draws, from
    ``CollisionGeometry.from_config(cfg)`` (cfg: the run's controller.risk; None: defaults)."""
    ys = torch.as_tensor(ys)
    xs = torch.as_tensor(xs, dtype=ys.dtype, device=ys.device)
    if tube is None or tube.n == 0:
        return ys.new_zeros(len(ys), len(xs))
    return CollisionGeometry.from_config(cfg).joint_field(tube.mean[:, t], tube.cov[:, t], xs, ys)
