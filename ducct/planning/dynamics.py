"""Batched differential-drive (unicycle) dynamics, paper eq. x_{t+1} = F(x_t, u_t).

State x = [x, y, yaw], control u = [v, omega]. Forward Euler with the heading of the
step's start, as Nav2's MPPI motion model does. Everything is batched over leading
dimensions so rollouts (K) and sigma points (2n+1) share one implementation.
"""

from __future__ import annotations

import torch


def step(state: torch.Tensor, u: torch.Tensor, dt: float) -> torch.Tensor:
    """One step. state (..., 3), u (..., 2) -> (..., 3)."""
    yaw = state[..., 2]
    v, w = u[..., 0], u[..., 1]
    return torch.stack(
        (state[..., 0] + v * torch.cos(yaw) * dt, state[..., 1] + v * torch.sin(yaw) * dt, yaw + w * dt),
        dim=-1,
    )


def rollout(x0: torch.Tensor, controls: torch.Tensor, dt: float) -> torch.Tensor:
    """Roll out control sequences without a Python loop over time.

    x0: (3,) or (B, 3) start state(s); controls: (B, T, 2).
    Returns states (B, T+1, 3) with states[:, 0] = x0.
    """
    B, T, _ = controls.shape
    x0 = x0.expand(B, 3) if x0.dim() == 1 else x0
    v, w = controls[..., 0], controls[..., 1]
    # yaw_t for t = 0..T: cumulative sum of omega*dt
    yaw = torch.cat((x0[:, 2:3], x0[:, 2:3] + torch.cumsum(w * dt, dim=1)), dim=1)  # (B, T+1)
    dx = v * torch.cos(yaw[:, :-1]) * dt
    dy = v * torch.sin(yaw[:, :-1]) * dt
    x = torch.cat((x0[:, 0:1], x0[:, 0:1] + torch.cumsum(dx, dim=1)), dim=1)
    y = torch.cat((x0[:, 1:2], x0[:, 1:2] + torch.cumsum(dy, dim=1)), dim=1)
    return torch.stack((x, y, yaw), dim=-1)
