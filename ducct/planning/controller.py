"""The three controllers as one mechanism with parameters.

``vanilla``: Nav2-like critics and a costmap of the current detections, no risk.
``dra``: the same plus the risk critic with a deterministic robot position (disk kernel).
``ducct``: the risk critic with the one-tube UT covariance of the robot position
(erf kernel). Which critics run, and with which parameters, is all in the config.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from ducct.messages import CorridorMap, CycleRecord, PlannerInput
from ducct.planning import dynamics
from ducct.planning.critics import CRITICS, RolloutBatch
from ducct.planning.mppi import Mppi, MppiConfig
from ducct.planning.risk import RiskConfig
from ducct.planning.tube import unscented_tube


@dataclass
class ControllerConfig:
    """``critics`` maps a registered critic name to its parameters (``weight`` plus
    critic-specific keys); ``risk`` configures the risk critic, which runs when
    ``use_risk``; ``robot_uncertainty`` = none (deterministic robot, DRA/Vanilla) or
    tube (one-tube UT of the localization belief, DUCCT)."""

    name: str = "vanilla"
    mppi: MppiConfig = field(default_factory=MppiConfig)
    critics: dict[str, Any] = field(default_factory=dict)
    use_risk: bool = False
    robot_uncertainty: str = "none"
    risk: RiskConfig = field(default_factory=RiskConfig)

    def __post_init__(self):
        unknown = sorted(set(self.critics) - set(CRITICS) - {"risk"})
        if unknown:
            raise ValueError(f"controller.critics: unknown critic {unknown[0]!r} (known: {', '.join(sorted(CRITICS))})")
        if self.robot_uncertainty not in ("none", "tube"):
            raise ValueError(f"controller.robot_uncertainty must be none or tube, got {self.robot_uncertainty!r}")


class Controller:
    """One MPPI controller: ``step(PlannerInput) -> (command (2,), CycleRecord)``."""

    def __init__(self, cfg: ControllerConfig, corridor: CorridorMap, goal, path,
                 device: str | torch.device = "cpu", generator: torch.Generator | None = None):
        self.cfg = cfg
        self.device = torch.device(device)
        if generator is None:
            generator = torch.Generator(device=self.device).manual_seed(0)
        self.mppi = Mppi(cfg.mppi, self.device, generator)
        self.goal = torch.as_tensor(np.asarray(goal, dtype=np.float32)[:2], device=self.device)
        path_t = torch.as_tensor(np.asarray(path, dtype=np.float32), device=self.device)
        walls = torch.as_tensor(np.asarray(corridor.walls, dtype=np.float32), device=self.device)
        self.critics = []
        for name, params in cfg.critics.items():
            params = dict(params)
            critic = CRITICS[name](**params)
            critic.path, critic.walls = path_t, walls
            self.critics.append(critic)
        if cfg.use_risk:
            self.critics.append(CRITICS["risk"](cfg.risk, generator=generator))
        self.noise_std = self.mppi.noise_std

    def reset(self) -> None:
        self.mppi.reset()

    def set_risk_threshold(self, threshold: float) -> None:
        """Set the chance-constraint rejection threshold 1 - sigma (online CDT, issue 14)."""
        for critic in self.critics:
            if critic.name == "risk":
                critic.threshold = float(threshold)

    def robot_cov(self, x0: torch.Tensor, P0: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor | None, torch.Tensor]:
        """One-tube position covariance (T+1, 2, 2) along the warm start (paper Sec. IV-A)."""
        T = self.cfg.mppi.T
        if self.cfg.robot_uncertainty == "tube":
            mean, cov = unscented_tube(x0, P0, self.mppi.u_nominal, self.cfg.mppi.dt)
            return mean, cov, cov[:, :2, :2]
        return None, None, torch.zeros(T + 1, 2, 2, device=self.device)

    @torch.no_grad()
    def step(self, inp: PlannerInput) -> tuple[np.ndarray, CycleRecord]:
        timings: dict[str, float] = {}
        t_start = time.perf_counter()
        x0 = torch.as_tensor(np.asarray(inp.belief.mean, dtype=np.float32), device=self.device)
        P0 = torch.as_tensor(np.asarray(inp.belief.cov, dtype=np.float32), device=self.device)
        tube_mean, tube_cov, robot_cov = self.robot_cov(x0, P0)
        t1 = time.perf_counter()
        timings["tube_ms"] = (t1 - t_start) * 1e3

        u, eps = self.mppi.sample()
        states = self.mppi.rollout(x0, u)
        batch = RolloutBatch(states=states, controls=u, noise=eps, nominal=self.mppi.u_nominal,
                             noise_std=self.noise_std, dt=self.cfg.mppi.dt, inp=inp, goal=self.goal,
                             robot_cov=robot_cov, reject=torch.zeros(u.shape[0], dtype=torch.bool, device=self.device))
        t2 = time.perf_counter()
        timings["rollout_ms"] = (t2 - t1) * 1e3

        costs: dict[str, torch.Tensor] = {"control": self.mppi.control_cost(eps)}
        for critic in self.critics:
            tc = time.perf_counter()
            costs[critic.name] = critic.score(batch)
            timings[f"{critic.name}_ms"] = (time.perf_counter() - tc) * 1e3
        total = torch.stack(list(costs.values())).sum(dim=0)
        t3 = time.perf_counter()

        u0, u_star, weights, all_rejected = self.mppi.update(u, total, batch.reject, batch.risk)
        nominal = dynamics.rollout(x0, u_star[None], self.cfg.mppi.dt)[0]
        p_exec = float((weights * batch.risk[:, 0]).sum()) if batch.risk is not None else float("nan")
        u0_np = u0.cpu().numpy().astype(np.float64)
        t4 = time.perf_counter()
        timings["weights_ms"] = (t4 - t3) * 1e3
        timings["cycle_ms"] = (t4 - t_start) * 1e3
        record = CycleRecord(
            rollouts=states.cpu(), weights=weights.cpu(), rejected=batch.reject.cpu(),
            critic_costs={k: v.cpu() for k, v in costs.items()}, nominal=nominal.cpu(), u_star=u_star.cpu(),
            risk=None if batch.risk is None else batch.risk.cpu(),
            robot_tube_mean=None if tube_mean is None else tube_mean.cpu(),
            robot_tube_cov=None if tube_cov is None else tube_cov.cpu(),
            p_exec=p_exec, all_rejected=all_rejected, timings_ms=timings,
        )
        return u0_np, record
