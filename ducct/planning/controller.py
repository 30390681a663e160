"""The three controllers as one mechanism with parameters.

``vanilla``: Nav2-like critics and a costmap of the current detections, no risk.
``dra``: the same plus the risk critic with a deterministic robot position (disk kernel).
``ducct``: the risk critic with the one-tube UT covariance of the robot position
(erf kernel). Which critics run, and with which parameters, is all in the config.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from ducct.messages import CorridorMap, CycleRecord, PlannerInput
from ducct.planning.critics import CRITICS, RolloutBatch, critic_class
from ducct.planning.critics.path import LocalPath, PathConfig, PlanHandler, densify
from ducct.planning.mppi import Mppi, MppiConfig
from ducct.planning.risk import RiskConfig
from ducct.planning.tube import unscented_tube
from ducct.tensors import float32_tensor


@dataclass
class ControllerConfig:
    """``critics`` maps a registered critic name to its parameters (``weight`` plus the
    keys of that critic's ``Params`` dataclass, checked here); ``risk`` configures the risk
    critic, which runs when ``use_risk`` (so it cannot also be listed in ``critics``);
    ``path``: the plan's resolution and pruning (Nav2's PathHandler); ``robot_uncertainty``
    = none (deterministic robot, DRA/Vanilla) or tube (one-tube UT of the localization
    belief, DUCCT); ``failure_tolerance_s``: Nav2
    controller server's ``failure_tolerance`` (nav2_bringup's 0.3 s; -1 = never abort): how
    long consecutive failed cycles (every rollout in collision, see ``Controller.step``)
    may last before FollowPath fails (the navigator's behaviour tree, ducct/navigation,
    then recovers or ends the navigation as ``aborted``); ``compile``: run the critic kernels
    that measurably gain from it (costmap, path align) through torch.compile
    (``ducct.planning.kernels``: faster cycles after a one-off compile per process, the
    same results to float rounding)."""

    name: str = "vanilla"
    mppi: MppiConfig = field(default_factory=MppiConfig)
    critics: dict[str, Any] = field(default_factory=dict)
    use_risk: bool = False
    robot_uncertainty: str = "none"
    risk: RiskConfig = field(default_factory=RiskConfig)
    path: PathConfig = field(default_factory=PathConfig)
    failure_tolerance_s: float = 0.3
    compile: bool = False
    _target_: str = field(default="ducct.planning.controller.Controller", repr=False)

    def __post_init__(self):
        if "risk" in self.critics:
            raise ValueError("controller.critics.risk: the risk critic is configured by controller.risk and "
                             "enabled by controller.use_risk, not listed in controller.critics")
        if not (self.failure_tolerance_s >= 0 or self.failure_tolerance_s == -1):
            raise ValueError(f"controller.failure_tolerance_s must be >= 0 or -1, got {self.failure_tolerance_s}")
        for name, params in self.critics.items():
            cls, kwargs = critic_class(name, params)
            _named(cls(**kwargs), name)  # validates the keys and types (one-line ValueError)
        if self.robot_uncertainty not in ("none", "tube"):
            raise ValueError(f"controller.robot_uncertainty must be none or tube, got {self.robot_uncertainty!r}")


def _named(critic, name: str):
    """A critic under its config key: the key names its cost (``cost_<name>``, ``<name>_ms``)."""
    critic.name = name
    return critic


class Controller:
    """One MPPI controller: ``step(PlannerInput) -> (command (2,), CycleRecord)``
    (the interface: ``ducct.interfaces.Controller``)."""

    def __init__(self, cfg: ControllerConfig, corridor: CorridorMap, goal, path,
                 device: str | torch.device = "cpu", generator: torch.Generator | None = None):
        self.cfg = cfg
        self.device = torch.device(device)
        if generator is None:
            generator = torch.Generator(device=self.device).manual_seed(0)
        self.mppi = Mppi(cfg.mppi, self.device, generator)
        self.goal = torch.as_tensor(np.asarray(goal, dtype=np.float32)[:2], device=self.device)
        self.goal_xy = np.asarray(goal, dtype=np.float64)
        self.set_path(path)
        walls = torch.as_tensor(np.asarray(corridor.walls, dtype=np.float32), device=self.device)
        self.critics = []
        for name, params in cfg.critics.items():
            cls, kwargs = critic_class(name, params)
            critic = _named(cls(**kwargs), name)
            critic.walls = walls
            self.critics.append(critic)
        # (M, 2) a Nav2-like plan: a point every cfg.path.resolution metres; its points are
        # blocked, and it ends, as the costmap's lethal cells and rolling window say
        costmap = next((c.p for c in self.critics if c.name == "costmap"), None)
        blocked = cfg.risk.l_robot + cfg.risk.l_person if costmap is None else \
            costmap.inscribed_radius + costmap.obstacle_radius
        self.plan = PlanHandler(densify(torch.as_tensor(np.asarray(path, dtype=np.float32), device=self.device),
                                        cfg.path.resolution), cfg.path, blocked,
                                math.inf if costmap is None else costmap.window_size)
        if cfg.use_risk:
            self.critics.append(CRITICS["risk"](cfg.risk, generator=generator))
        for critic in self.critics:
            critic.compile = cfg.compile
        self.noise_std = self.mppi.noise_std

    def reset(self) -> None:
        self.mppi.reset()

    def set_path(self, path) -> None:
        """A new global plan (P, 2) (the navigator replans at 1 Hz; Nav2's setPlan): from
        the next cycle on the path critics follow it, a point every cfg.path.resolution m."""
        self.plan = PlanHandler(densify(torch.as_tensor(np.asarray(path, dtype=np.float32), device=self.device),
                                        self.cfg.path.resolution), self.cfg.path,
                                self.cfg.risk.l_robot + self.cfg.risk.l_person)
        self.goal_yaw = goal_heading(self.goal_xy, path)  # GoalAngleCritic's target (the plan's end heading)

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

    def score(self, x0: torch.Tensor, inp: PlannerInput, robot_cov: torch.Tensor, path: LocalPath,
              timings: dict[str, float]) -> tuple[RolloutBatch, dict[str, torch.Tensor]]:
        """Sample, roll out and score one batch; timings accumulate over retries."""
        t1 = time.perf_counter()
        u, eps = self.mppi.sample()
        states = self.mppi.rollout(x0, u)
        batch = RolloutBatch(states=states, controls=u, noise=eps, nominal=self.mppi.u_nominal,
                             noise_std=self.noise_std, dt=self.cfg.mppi.dt, inp=inp, goal=self.goal,
                             robot_cov=robot_cov, reject=torch.zeros(u.shape[0], dtype=torch.bool, device=self.device),
                             path=path.for_batch(), goal_yaw=self.goal_yaw)
        timings["rollout_ms"] = timings.get("rollout_ms", 0.0) + (time.perf_counter() - t1) * 1e3
        costs: dict[str, torch.Tensor] = {"control": self.mppi.control_cost(eps)}
        for critic in self.critics:
            tc = time.perf_counter()
            costs[critic.name] = critic.score(batch)
            key = f"{critic.name}_ms"
            timings[key] = timings.get(key, 0.0) + (time.perf_counter() - tc) * 1e3
        return batch, costs

    @torch.inference_mode()
    def step(self, inp: PlannerInput) -> tuple[np.ndarray, CycleRecord]:
        """One cycle. As Nav2's optimizer: when every rollout is in collision (the costmap
        critic's ``batch.failed``), reset the warm start and resample, up to
        ``mppi.retry_attempt_limit`` times; if it still fails, the command is a braking
        step (Nav2's controller server publishes zero velocity on NoValidControl) and the
        record says ``failed`` (its p_exec is NaN: no weighted rollout was executed).

        It runs under ``torch.inference_mode`` (less per-op and per-compiled-call overhead
        than ``no_grad``; the same kernels, so the same numbers): the record's tensors and
        the new warm start are inference tensors, readable anywhere but writable in place
        only inside inference mode (``Mppi.set_warm_start`` sets a warm start from outside)."""
        timings: dict[str, float] = {}
        t_start = time.perf_counter()
        x0 = float32_tensor(inp.belief.mean, self.device)
        P0 = float32_tensor(inp.belief.cov, self.device)
        tube_mean, tube_cov, robot_cov = self.robot_cov(x0, P0)
        path = self.plan.local_path(x0[:2], torch.as_tensor(inp.obstacles_now, dtype=x0.dtype,
                                                            device=self.device).reshape(-1, 2))
        timings["tube_ms"] = (time.perf_counter() - t_start) * 1e3

        for retries in range(self.cfg.mppi.retry_attempt_limit + 1):
            batch, costs = self.score(x0, inp, robot_cov, path, timings)
            if not batch.failed:
                break
            self.mppi.soft_reset()
        total = torch.stack(list(costs.values())).sum(dim=0)
        t3 = time.perf_counter()

        # a non-finite cost or risk rejects its rollout (worst risk, large finite cost)
        bad = _nonfinite_rows(total, batch.states, batch.risk)
        n_bad = 0 if bad is None else int(bad.sum())
        if n_bad:
            if batch.risk is not None:
                batch.risk = torch.nan_to_num(batch.risk, nan=1.0, posinf=1.0, neginf=0.0)
            total = torch.where(bad, torch.finfo(total.dtype).max / 4, total)
            batch.reject = batch.reject | bad
        u_prev = self.mppi.u_prev.clone()
        if batch.failed:
            u0, u_star = self.mppi.stop()
            weights, all_rejected = torch.zeros_like(total), False
        else:
            u0, u_star, weights, all_rejected = self.mppi.update(batch.controls, total, batch.reject, batch.risk,
                                                                 batch.collide)
        reset = _nonfinite_rows(u_star.reshape(1, -1), weights.reshape(1, -1)) is not None
        if reset:  # a non-finite optimum: brake from the last command and restart the warm start
            u0, u_star, weights = self.mppi.reset_to_braking(u_prev)
        nominal = self.mppi.rollout(x0, u_star[None])[0]
        p_exec = float((weights * batch.risk[:, 0]).sum()) if batch.risk is not None and not batch.failed \
            else float("nan")
        u0_np = u0.cpu().numpy().astype(np.float64)
        t4 = time.perf_counter()
        timings["weights_ms"] = (t4 - t3) * 1e3
        timings["cycle_ms"] = (t4 - t_start) * 1e3
        record = CycleRecord(
            rollouts=batch.states.cpu(), weights=weights.cpu(), rejected=batch.reject.cpu(),
            critic_costs={k: v.cpu() for k, v in costs.items()}, nominal=nominal.cpu(), u_star=u_star.cpu(),
            risk=None if batch.risk is None else batch.risk.cpu(),
            robot_tube_mean=None if tube_mean is None else tube_mean.cpu(),
            robot_tube_cov=None if tube_cov is None else tube_cov.cpu(),
            p_exec=p_exec, all_rejected=all_rejected, failed=batch.failed, retries=retries, timings_ms=timings,
            n_nonfinite_rollouts=n_bad, warm_start_reset=reset,
        )
        return u0_np, record


def goal_heading(goal, path) -> float:
    """The goal yaw GoalAngleCritic aims at: goal[2] when the goal is a pose (x, y, yaw),
    else the heading of the plan's last segment (a Nav2 plan's poses carry orientations;
    this polyline's last one is its direction of travel)."""
    g = np.asarray(goal, dtype=np.float64).reshape(-1)
    if g.size >= 3:
        return float(g[2])
    pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    d = pts[-1] - pts[-2] if pts.shape[0] >= 2 else np.zeros(2)
    return float(np.arctan2(d[1], d[0]))


def _nonfinite_rows(*arrays: torch.Tensor | None) -> torch.Tensor | None:
    """(K,) bool: rows with a non-finite entry in any of the (K, ...) arrays (None ones
    skipped), or None when every entry is finite. A finite sum proves all its terms
    finite (one reduction instead of isfinite + all per array); only an array whose sum
    is not finite, or overflows, pays the per-row check."""
    bad = None
    for x in arrays:
        if x is None or bool(torch.isfinite(x.sum())):
            continue
        rows = ~torch.isfinite(x.reshape(x.shape[0], -1)).all(1)
        bad = rows if bad is None else bad | rows
    return bad if bad is not None and bool(bad.any()) else None
