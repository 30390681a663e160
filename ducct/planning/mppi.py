"""The MPPI core of paper Sec. II-D (eq:mppi_update), batched in torch.

One iteration per control cycle, with Nav2's sampling semantics (nav2_mppi_controller
Jazzy, docs/nav2-mppi.md): perturb the warm start with Gaussian noise, bound the samples
by the acceleration limits only (``DiffDriveMotionModel::predict``: not by v_max, the
ConstraintCritic penalises the excess), roll out, score with the critics (the control
cost gamma u^T Sigma^-1 eps on the *bounded* noise eps = u - u_nominal, as
``Optimizer::updateControlSequence``), drop rejected rollouts, weight with the softmin of
temperature beta, average, and clip the averaged sequence to the velocity and
acceleration limits (``Optimizer::applyControlSequenceConstraints``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import torch
from numba import njit

from ducct.planning import dynamics


@dataclass
class MppiConfig:
    """Sampling and limits (paper Sec. V-B-2; Nav2 MPPI for what the paper leaves out).

    noise_std: (v, omega) std of the control perturbation; gamma: Nav2's control-cost
    factor gamma * u^T Sigma^-1 eps; accel limits act between consecutive steps and
    between the last applied command and the first step.
    """

    K: int = 400
    T: int = 40
    dt: float = 0.05
    temperature: float = 0.25
    noise_std: list[float] = field(default_factory=lambda: [0.2, 0.4])
    v_min: float = -0.3
    v_max: float = 1.0
    w_max: float = 1.8
    a_max: float = 2.5
    alpha_max: float = 3.2
    gamma: float = 0.015
    all_rejected: str = "least_risk"  # least_risk | brake
    fallback_keep: int = 10
    # the chance constraint's survivors all in the costmap's lethal zone while clear rollouts
    # exist: fallback (treat as all rejected: the least-risk clear rollouts) | keep (weight
    # the survivors); docs/results/colliding-survivors-dra-s105-114: 1 vs 9 DRA aborts
    colliding_survivors: str = "fallback"
    retry_attempt_limit: int = 1  # Nav2's: resets + resamples when every rollout collides

    def __post_init__(self):
        if self.retry_attempt_limit < 0:
            raise ValueError(f"controller.mppi.retry_attempt_limit must be >= 0, got {self.retry_attempt_limit}")
        for key in ("K", "T", "fallback_keep"):
            if getattr(self, key) <= 0:
                raise ValueError(f"controller.mppi.{key} must be a positive integer, got {getattr(self, key)}")
        for key in ("dt", "temperature", "v_max", "w_max", "a_max", "alpha_max"):
            if not getattr(self, key) > 0:
                raise ValueError(f"controller.mppi.{key} must be > 0, got {getattr(self, key)}")
        if len(self.noise_std) != 2 or min(self.noise_std) < 0:
            raise ValueError(f"controller.mppi.noise_std must be two non-negative numbers, got {list(self.noise_std)}")
        if self.v_min > self.v_max:
            raise ValueError(f"controller.mppi.v_min ({self.v_min}) must be <= v_max ({self.v_max})")
        if self.all_rejected not in ("least_risk", "brake"):
            raise ValueError(f"controller.mppi.all_rejected must be least_risk or brake, got {self.all_rejected!r}")
        if self.colliding_survivors not in ("keep", "fallback"):
            raise ValueError(f"controller.mppi.colliding_survivors must be keep or fallback, got {self.colliding_survivors!r}")


def clamp_sequences(u: torch.Tensor, u_prev: torch.Tensor, cfg: MppiConfig, velocity: bool = True) -> torch.Tensor:
    """Clamp control sequences to the acceleration (and velocity) limits, step by step.

    u: (B, T, 2); u_prev: (2,) the last applied command. Returns (B, T, 2):
    u'_t = clip(clip(u_t, u'_{t-1} - du, u'_{t-1} + du), lo, hi), u'_{-1} = u_prev, as
    Nav2's motion model applies its acceleration limits, sequentially in t.
    ``velocity=False``: lo, hi = -inf, inf, the acceleration bound alone (Nav2's sampled
    controls); True: also [v_min, v_max] x [-w_max, w_max] (Nav2's averaged sequence: for
    intersecting intervals clipping to one then the other is the projection onto both, so
    the order of Nav2's two clips does not matter).
    On a CPU the recurrence runs compiled (``_clamp_cpu``; per-op dispatch of 40 small
    torch steps costs more than the arithmetic); elsewhere as torch steps. Both give
    identical results (tests/planning/test_mppi.py).
    """
    lo, hi = ((cfg.v_min, -cfg.w_max), (cfg.v_max, cfg.w_max)) if velocity else ((-math.inf,) * 2, (math.inf,) * 2)
    du = (cfg.a_max * cfg.dt, cfg.alpha_max * cfg.dt)
    if u.device.type == "cpu" and u.dtype in (torch.float32, torch.float64):
        un = u.detach().contiguous().numpy()
        out = torch.empty_like(u)
        _clamp_cpu(un, u_prev.detach().to(u).numpy(), *_bounds(lo, hi, du, un.dtype), out.numpy())
        return out
    return _clamp_torch(u, u_prev, lo, hi, du)


@functools.cache
def _bounds(lo, hi, du, dtype) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lo, hi, du) as read-only arrays of ``dtype`` (the same for every cycle)."""
    out = tuple(np.array(x, dtype=dtype) for x in (lo, hi, du))
    for a in out:
        a.flags.writeable = False
    return out


def _clamp_torch(u: torch.Tensor, u_prev: torch.Tensor, lo, hi, du) -> torch.Tensor:
    lo = torch.tensor(lo, dtype=u.dtype, device=u.device)
    hi = torch.tensor(hi, dtype=u.dtype, device=u.device)
    du = torch.tensor(du, dtype=u.dtype, device=u.device)
    out = torch.empty_like(u)
    prev = u_prev.to(u).expand(u.shape[0], 2)
    for t in range(u.shape[1]):
        prev = torch.clamp(torch.clamp(u[:, t], prev - du, prev + du), lo, hi)
        out[:, t] = prev
    return out


@njit(cache=True, nogil=True)
def _clamp_cpu(u, u_prev, lo, hi, du, out):  # pragma: no cover - compiled
    """The recurrence of ``clamp_sequences`` on arrays u, out (B, T, 2); u_prev, lo, hi,
    du (2,), all of u's dtype (the torch path's bound tensors are rounded the same way).
    Both channels in one pass: two independent chains per step, memory read once."""
    lo0, lo1, hi0, hi1, du0, du1 = lo[0], lo[1], hi[0], hi[1], du[0], du[1]
    for b in range(u.shape[0]):
        p0, p1 = u_prev[0], u_prev[1]
        for t in range(u.shape[1]):
            x0 = min(max(u[b, t, 0], p0 - du0), p0 + du0)
            x1 = min(max(u[b, t, 1], p1 - du1), p1 + du1)
            p0 = min(max(x0, lo0), hi0)
            p1 = min(max(x1, lo1), hi1)
            out[b, t, 0] = p0
            out[b, t, 1] = p1


def softmin_weights(cost: torch.Tensor, valid: torch.Tensor, temperature: float) -> torch.Tensor:
    """eq:mppi_update: w_k = exp(-(S_k - rho)/beta) / eta over the valid rollouts.

    cost: (K,); valid: (K,) bool with at least one True. Returns (K,) summing to 1.
    """
    masked = torch.where(valid, cost, torch.full_like(cost, float("inf")))
    rho = masked.min()
    return torch.softmax(-(masked - rho) / temperature, dim=0)


def braking_sequence(u_prev: torch.Tensor, cfg: MppiConfig) -> torch.Tensor:
    """Decelerate to standstill as fast as the limits allow. (T, 2)."""
    du = torch.tensor([cfg.a_max * cfg.dt, cfg.alpha_max * cfg.dt], dtype=u_prev.dtype, device=u_prev.device)
    steps = torch.arange(1, cfg.T + 1, dtype=u_prev.dtype, device=u_prev.device)[:, None]
    mag = torch.clamp(u_prev.abs()[None, :] - steps * du, min=0.0)
    return torch.sign(u_prev)[None, :] * mag


class Mppi:
    """Sampling, clamping and weighting; owns the warm start and the last command.

    The caller supplies a ``score`` callback that turns rollouts into
    (total cost (K,), reject (K,) bool, risk (K,T) or None).
    """

    def __init__(self, cfg: MppiConfig, device: str | torch.device, generator: torch.Generator):
        self.cfg = cfg
        self.device = torch.device(device)
        self.gen = generator
        self.noise_std = torch.tensor(cfg.noise_std, dtype=torch.float32, device=self.device)
        # (T, 2) copies: broadcasting a (2,) vector over (K, T, 2) runs torch's CPU kernels two
        # elements at a time; a (T, 2) operand coalesces with the rows (the same products)
        self._std_rows = self.noise_std.expand(cfg.T, 2).contiguous()
        self._var_rows = torch.clamp(self._std_rows**2, min=1e-9)
        self.reset()

    def reset(self) -> None:
        self.u_nominal = torch.zeros(self.cfg.T, 2, device=self.device)
        self.u_prev = torch.zeros(2, device=self.device)

    def set_warm_start(self, u_nominal: torch.Tensor, u_prev: torch.Tensor) -> None:
        """Warm start := u_nominal (T, 2), last command := u_prev (2,), as copies (the
        controller's own are inference tensors after a step, not writable in place)."""
        self.u_nominal = u_nominal.to(self.u_nominal).expand(self.cfg.T, 2).clone()
        self.u_prev = u_prev.to(self.u_prev).reshape(2).clone()

    def soft_reset(self) -> None:
        """Nav2's fallback reset: drop the warm start (zero sequence). The last command
        stays, as it is the robot's speed the acceleration limits act from."""
        self.u_nominal = torch.zeros(self.cfg.T, 2, device=self.device)

    def stop(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Nav2's NoValidControl: the controller server commands zero velocity; here the
        fastest braking step within the acceleration limits. Returns (u0 (2,), U (T, 2))
        and restarts from a zero warm start."""
        u_star = braking_sequence(self.u_prev, self.cfg)
        self.u_prev = u_star[0].clone()
        self.u_nominal = torch.zeros(self.cfg.T, 2, device=self.device)
        return self.u_prev.clone(), u_star

    def sample(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Sampled sequences (K, T, 2), bounded by the acceleration limits only (Nav2's
        ``DiffDriveMotionModel::predict`` bounds cvx, cwz in place; they may exceed v_max,
        w_max), and the bounded noise u - u_nominal (K, T, 2) (Nav2's ``bounded_noises``)."""
        cfg = self.cfg
        eps = torch.randn(cfg.K, cfg.T, 2, generator=self.gen, device=self.device) * self._std_rows
        eps[0] = 0.0  # keep the warm start itself among the samples
        u = clamp_sequences(self.u_nominal + eps, self.u_prev, cfg, velocity=False)
        return u, u - self.u_nominal

    def control_cost(self, eps: torch.Tensor) -> torch.Tensor:
        """Nav2's gamma * sum_t u_nom^T Sigma^-1 eps on the bounded noise eps (K, T, 2). (K,)."""
        return self.cfg.gamma * (self.u_nominal[None] * eps / self._var_rows).sum(dim=(1, 2))

    def update(self, u: torch.Tensor, cost: torch.Tensor, reject: torch.Tensor,
               risk: torch.Tensor | None, collide: torch.Tensor | None = None
               ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, bool]:
        """Weight, average and shift. Returns (u*_0 (2,), U* (T,2), weights (K,), all_rejected).

        All rejected (``least_risk``): the ``fallback_keep`` rollouts of least worst-step
        risk among those clear of the costmap's lethal cells (``collide`` (K,) bool, from
        the costmap critic), then the colliding ones. As in Nav2, where a colliding
        rollout's collision cost keeps it out of the average while any other exists, the
        fallback never drives into a wall or a detected pedestrian when it has a choice.
        With ``colliding_survivors: fallback`` the same fallback also takes over when every
        rollout the constraint kept collides while a clear one exists (then all_rejected
        is returned True)."""
        cfg = self.cfg
        valid = ~reject
        all_rejected = not bool(valid.any())
        if (not all_rejected and cfg.colliding_survivors == "fallback" and collide is not None
                and not bool((valid & ~collide).any()) and not bool(collide.all())):
            all_rejected = True  # every survivor collides, a clear rollout exists: the fallback picks among the clear
        if all_rejected and cfg.all_rejected == "brake":
            u_star = braking_sequence(self.u_prev, cfg)
            weights = torch.zeros_like(cost)
        else:
            if all_rejected:
                # keep the least-risk rollouts (by their worst step) and weight those by cost
                worst = risk.max(dim=1).values if risk is not None else cost
                if collide is not None:  # risk is in [0, 1]: + 2 puts every colliding rollout last
                    worst = worst + 2.0 * collide.to(worst.dtype) if risk is not None else \
                        torch.where(collide, torch.full_like(worst, float("inf")), worst)
                keep = min(cfg.fallback_keep, u.shape[0])
                valid = torch.zeros_like(reject)
                valid[torch.topk(worst, keep, largest=False).indices] = True
            weights = softmin_weights(cost, valid, cfg.temperature)
            # Nav2's applyControlSequenceConstraints: only the average is clipped to the limits
            u_star = clamp_sequences((weights[:, None, None] * u).sum(dim=0, keepdim=True), self.u_prev, cfg)[0]
        u0 = u_star[0].clone()
        self.u_prev = u0
        self.u_nominal = torch.cat((u_star[1:], u_star[-1:]), dim=0)
        return u0, u_star, weights, all_rejected

    def reset_to_braking(self, u_prev: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Warm start := braking from u_prev (2,) (zero if non-finite). Returns (u0, U*, weights=0)."""
        u_prev = torch.where(torch.isfinite(u_prev), u_prev, torch.zeros_like(u_prev))
        u_star = braking_sequence(u_prev, self.cfg)
        self.u_prev, self.u_nominal = u_star[0].clone(), torch.cat((u_star[1:], u_star[-1:]), dim=0)
        return u_star[0].clone(), u_star, torch.zeros(self.cfg.K, device=self.device)

    def rollout(self, x0: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """(B, T, 2) controls from pose x0 (3,) -> (B, T+1, 3)."""
        return dynamics.rollout(x0, u, self.cfg.dt)
