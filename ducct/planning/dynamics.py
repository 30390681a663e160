"""Batched differential-drive (unicycle) dynamics, paper eq. x_{t+1} = F(x_t, u_t).

State x = [x, y, yaw], control u = [v, omega]. Forward Euler with the heading of the
step's start, as Nav2's MPPI motion model does. Everything is batched over leading
dimensions so rollouts (K) and sigma points (2n+1) share one implementation.
"""

from __future__ import annotations

import numpy as np
import torch


def _ops(a):
    """(cat, cumsum, cos, sin, stack, empty) of a's array library, numpy or torch
    (positional axis arguments mean the same in both; ``empty(shape, like)`` takes like's
    dtype and device)."""
    if isinstance(a, np.ndarray):
        return np.concatenate, np.cumsum, np.cos, np.sin, np.stack, lambda shape, like: np.empty(shape, like.dtype)
    return torch.cat, torch.cumsum, torch.cos, torch.sin, torch.stack, \
        lambda shape, like: torch.empty(shape, dtype=like.dtype, device=like.device)


def step(state, u, dt: float):
    """One step. state (..., 3), u (..., 2) -> (..., 3); torch or numpy."""
    _, _, cos, sin, stack, _ = _ops(u)
    yaw = state[..., 2]
    v, w = u[..., 0], u[..., 1]
    return stack((state[..., 0] + v * cos(yaw) * dt, state[..., 1] + v * sin(yaw) * dt, yaw + w * dt), -1)


def rollout(x0, controls, dt: float):
    """Roll out control sequences without a Python loop over time.

    x0: (3,) or (B, 3) start state(s); controls: (B, T, 2), torch tensors or numpy
    arrays (the one-tube's 7 sigma points run in numpy: less per-op overhead).
    Returns states (B, T+1, 3) with states[:, 0] = x0.
    """
    B, T, _ = controls.shape
    cat, cumsum, cos, sin, _, empty = _ops(controls)
    if x0.ndim == 1:
        x0 = np.broadcast_to(x0, (B, 3)) if isinstance(x0, np.ndarray) else x0.expand(B, 3)
    v, w = controls[..., 0], controls[..., 1]
    # yaw_t for t = 0..T: cumulative sum of omega*dt
    yaw = cat((x0[:, 2:3], x0[:, 2:3] + cumsum(w * dt, 1)), 1)  # (B, T+1)
    # cos/sin of the whole contiguous yaw, its last column unused: torch's kernel on the
    # strided yaw[:, :-1] ran at half speed (the same values either way)
    dx = v * cos(yaw)[:, :-1] * dt
    dy = v * sin(yaw)[:, :-1] * dt
    out = empty((B, T + 1, 3), yaw)  # written per channel: stacking along the last axis cost more
    out[..., 0] = cat((x0[:, 0:1], x0[:, 0:1] + cumsum(dx, 1)), 1)
    out[..., 1] = cat((x0[:, 1:2], x0[:, 1:2] + cumsum(dy, 1)), 1)
    out[..., 2] = yaw
    return out
