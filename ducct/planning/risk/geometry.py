"""``CollisionGeometry``: the one definition of the collision region that the risk
estimators (``mc``, ``grid``, ``exact``) score and the viewer draws (issue 11 §3).

Built from a ``RiskConfig`` (``CollisionGeometry.from_config(cfg)``), it owns

* the region: ``square`` of ``side`` (risk.footprint: l, 2 l or sqrt(pi) l, l =
  l_robot + l_person) with its axes along Sigma_p's principal frame (eq:occ_closed_form;
  the map frame for an isotropic or zero Sigma_p), or the ``disk`` of radius l;
  model=paper takes it from the kernel (erf -> square, disk -> disk), model=exact from
  risk.region;
* the frame rule (``kernel_frame``): the square and the exact model use Sigma_p's
  principal frame and variances; the paper model's disk kernel (DRA) is a deterministic
  robot, variances 0 in the map frame, whatever Sigma_p is;
* the rollout box inflation (``inflate``: side/2 or r, paper Sec. IV-C; the exact model's
  relevance box uses ``extent``, the region's circumradius), the kernel's integral M
  (``area``: side^2 or pi r^2) and the normalisations of eq:collision_est (``normalise``);
* the pedestrian occupancy and P_joint (eq:joint_occ, ``joint``; clipped to [0, 1]
  unless risk.clip_density is false), the robot occupancy (``occupancy``) and the
  region's outline (``outline``) for drawing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ducct.planning.occupancy import box_occupancy, principal_frame
from ducct.planning.risk.common import PedGaussians, joint_occupancy_points


@dataclass(frozen=True)
class CollisionGeometry:
    """region ``square`` | ``disk``; side [m] (square), radius [m] (disk, and l for the
    square's presets); deterministic: the kernel ignores Sigma_p (paper model, disk);
    clip_density: P_o = min(1, N) (paper) or N (official DRA-MPPI); normalisation:
    ``paper`` | ``area`` | ``self`` (RiskConfig.normalisation)."""

    region: str
    side: float
    radius: float
    deterministic: bool = False
    clip_density: bool = True
    normalisation: str = "paper"

    @classmethod
    def from_config(cls, cfg=None) -> "CollisionGeometry":
        from ducct.planning.risk.config import RiskConfig

        if not isinstance(cfg, RiskConfig):
            cfg = RiskConfig.from_any(cfg)
        if cfg.model == "exact":
            region, det = cfg.region, False
        else:
            region = "disk" if cfg.kernel == "disk" else "square"
            det = region == "disk"
        return cls(region, float(cfg.side), float(cfg.l_combined), det, bool(cfg.clip_density), cfg.normalisation)

    # -- sizes ----------------------------------------------------------------------
    @property
    def half(self) -> float:
        """Half side L of the square."""
        return 0.5 * self.side

    @property
    def inflate(self) -> float:
        """Inflation of the rollout box B_t: L (square) or r (disk)."""
        return self.half if self.region == "square" else self.radius

    @property
    def extent(self) -> float:
        """Circumradius of the region (L sqrt 2 or r): the exact model's relevance box."""
        return self.half * math.sqrt(2.0) if self.region == "square" else self.radius

    @property
    def area(self) -> float:
        """M = the kernel's integral over the plane: side^2 or pi r^2."""
        return self.side**2 if self.region == "square" else math.pi * self.radius**2

    # -- frames ---------------------------------------------------------------------
    def kernel_frame(self, robot_cov: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """robot_cov (..., 2, 2) -> (lam (..., 2) major first, cos, sin (...,)): the robot
        variances and the region's axes. Deterministic (the disk kernel): zeros, map frame."""
        if self.deterministic:
            shp = robot_cov.shape[:-2]
            return robot_cov.new_zeros(shp + (2,)), robot_cov.new_ones(shp), robot_cov.new_zeros(shp)
        return principal_frame(robot_cov)

    # -- fields -----------------------------------------------------------------------
    @staticmethod
    def peds(mean: torch.Tensor, cov: torch.Tensor) -> PedGaussians:
        """Pedestrian Gaussians mean (N, T, 2), cov (N, T, 2, 2) in their principal frames."""
        return PedGaussians.from_tube(mean, cov)

    def joint(self, x: torch.Tensor, peds: PedGaussians) -> torch.Tensor:
        """P_joint (eq:joint_occ) at points x (T, M, 2) -> (T, M)."""
        return joint_occupancy_points(x, peds, self.clip_density)

    def joint_field(self, mean: torch.Tensor, cov: torch.Tensor, xs: torch.Tensor, ys: torch.Tensor) -> torch.Tensor:
        """P_joint of pedestrians mean (N, 2), cov (N, 2, 2) on the grid xs (W,) x ys (H,) -> (H, W)."""
        X, Y = torch.meshgrid(xs, ys, indexing="xy")  # (H, W)
        if mean.shape[0] == 0:
            return X.new_zeros(X.shape)
        pts = torch.stack((X, Y), dim=-1).reshape(1, -1, 2)
        p = self.peds(mean[:, None].to(pts), cov[:, None].to(pts))
        return self.joint(pts, p).reshape(X.shape)

    def occupancy(self, d: torch.Tensor, robot_cov: torch.Tensor) -> torch.Tensor:
        """The robot kernel k at offsets d = x - p_hat (..., 2): eq:occ_closed_form for the
        square (Sigma_p = robot_cov (2, 2)), the indicator 1[|d| <= r] for the disk."""
        if self.region == "disk":
            return ((d * d).sum(-1) <= self.radius**2).to(d.dtype)
        return box_occupancy(d, robot_cov.to(d), self.half)

    def outline(self, centre: torch.Tensor, robot_cov: torch.Tensor, n: int = 64) -> torch.Tensor:
        """The region around centre (2,) as a closed polygon: the 4 corners of the square in
        ``kernel_frame(robot_cov)`` or n points on the circle -> (4 | n, 2)."""
        centre = torch.as_tensor(centre)
        if self.region == "disk":
            a = torch.arange(n, dtype=centre.dtype) * (2.0 * math.pi / n)
            return centre + self.radius * torch.stack((torch.cos(a), torch.sin(a)), -1)
        _, c, s = self.kernel_frame(torch.as_tensor(robot_cov, dtype=centre.dtype))
        L = self.half
        xi = centre.new_tensor([[-L, -L], [L, -L], [L, L], [-L, L]])
        R = torch.stack((torch.stack((c, -s)), torch.stack((s, c))))  # columns = axes
        return centre + xi @ R.T

    # -- normalisation ----------------------------------------------------------------
    def normalise(self, I: torch.Tensor, box_area: torch.Tensor, D: torch.Tensor | None = None) -> torch.Tensor:
        """P_hat from I = int_B P_joint k (and D = int_B k for ``self``; None: D = M, every
        kernel inside B): paper M / A_t * I, area I, self M * I / D. box_area (Ta, 1)."""
        if self.normalisation == "paper":
            return self.area / box_area * I
        if self.normalisation == "area" or D is None:
            return I
        ok = D > 1e-12
        return torch.where(ok, self.area * I / torch.where(ok, D, torch.ones_like(D)), torch.zeros_like(I))
