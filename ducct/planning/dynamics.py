"""Batched differential-drive (unicycle) dynamics, paper eq. x_{t+1} = F(x_t, u_t).

State x = [x, y, yaw], control u = [v, omega]. Forward Euler with the heading of the
step's start, as Nav2's MPPI motion model does. Everything is batched over leading
dimensions so rollouts (K) and sigma points (2n+1) share one implementation.
"""

from __future__ import annotations

import numpy as np
import torch
from numba import njit

from ducct.planning.kernels import cpu_pass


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

    On a CPU in float32 the cumulative sums and products run as two compiled passes
    around torch's cos and sin (``_yaw_cpu``, ``_positions_cpu``: the same float32
    operations, and torch's float64 accumulation of a float32 cumsum, so identical
    results without a dozen (B, T) temporaries); elsewhere torch or numpy ops.
    """
    B, T, _ = controls.shape
    if isinstance(controls, torch.Tensor) and cpu_pass(controls):
        u = controls.detach().contiguous()
        x0 = x0.detach().to(u).expand(B, 3).contiguous()
        dt32 = np.float32(dt)  # as torch rounds a Python scalar operand of a float32 op
        yaw = u.new_empty(B, T + 1)
        _yaw_cpu(x0.numpy(), u.numpy(), dt32, yaw.numpy())
        out = u.new_empty(B, T + 1, 3)
        _positions_cpu(x0.numpy(), u.numpy(), torch.cos(yaw).numpy(), torch.sin(yaw).numpy(), yaw.numpy(), dt32,
                       out.numpy())
        return out
    return _rollout_ops(x0, controls, dt)


def _rollout_ops(x0, controls, dt: float):
    """``rollout`` as torch or numpy ops (the reference of the CPU passes)."""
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


@njit(cache=True, nogil=True)
def _yaw_cpu(x0, u, dt, yaw):  # pragma: no cover - compiled
    """yaw (B, T+1) = x0 yaw + cumsum(omega dt) from x0 (B, 3), u (B, T, 2) float32: each
    product rounded to float32, the sum accumulated in float64 and rounded per step (as
    torch's CPU cumsum of a float32 tensor), then added to the start yaw in float32."""
    for b in range(u.shape[0]):
        y0 = x0[b, 2]
        yaw[b, 0] = y0
        acc = 0.0
        for t in range(u.shape[1]):
            acc += np.float64(u[b, t, 1] * dt)
            yaw[b, t + 1] = y0 + np.float32(acc)


@njit(cache=True, nogil=True)
def _positions_cpu(x0, u, c, s, yaw, dt, out):  # pragma: no cover - compiled
    """out (B, T+1, 3): positions x0 + cumsum(v cos(yaw_t) dt) (and sin), yaw copied;
    c, s (B, T+1) torch's cos and sin of yaw; float32 products (v c) dt, float64 sums."""
    for b in range(u.shape[0]):
        px, py = x0[b, 0], x0[b, 1]
        out[b, 0, 0], out[b, 0, 1], out[b, 0, 2] = px, py, yaw[b, 0]
        ax, ay = 0.0, 0.0
        for t in range(u.shape[1]):
            v = u[b, t, 0]
            ax += np.float64(v * c[b, t] * dt)
            ay += np.float64(v * s[b, t] * dt)
            out[b, t + 1, 0] = px + np.float32(ax)
            out[b, t + 1, 1] = py + np.float32(ay)
            out[b, t + 1, 2] = yaw[b, t + 1]
