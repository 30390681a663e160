"""The critic interface: each cost term is a small object with one ``score`` method.

As in Nav2's MPPI controller, critics are composed by name from the controller config
(``controller.critics.<name>``) and each critic's weighted cost per rollout is kept
for the log, so every contribution to the MPPI weights stays visible.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from ducct.messages import PlannerInput


@dataclass
class RolloutBatch:
    """Everything a critic may look at in one cycle.

    states: (K, T+1, 3) rollout states, states[:, 0] is the current pose estimate;
    controls: (K, T, 2) sampled controls U_k (after clamping); noise: (K, T, 2)
    applied perturbations (controls - nominal); nominal: (T, 2) the warm start;
    noise_std: (2,); dt: step [s]; inp: the planner input (belief, obstacles, tube);
    goal: (2,) map frame; robot_cov: (T+1, 2, 2) one-tube position covariance, zeros
    when the robot position is treated as deterministic.

    Critics may write: ``reject`` (K,) bool, rollouts violating a hard constraint;
    ``risk`` (K, T) per-rollout, per-step collision probability, for t = 1..T;
    ``failed``: every rollout is in collision (Nav2's ``fail_flag``, set by the costmap
    critic), which makes the controller reset and retry, then stop.
    """

    states: torch.Tensor
    controls: torch.Tensor
    noise: torch.Tensor
    nominal: torch.Tensor
    noise_std: torch.Tensor
    dt: float
    inp: PlannerInput
    goal: torch.Tensor
    robot_cov: torch.Tensor
    reject: torch.Tensor
    risk: torch.Tensor | None = None
    failed: bool = False
    extras: dict = field(default_factory=dict)

    @property
    def K(self) -> int:
        return int(self.states.shape[0])

    @property
    def T(self) -> int:
        return int(self.controls.shape[1])


class Critic:
    """Base class. Subclasses set ``name`` and implement ``score``.

    ``score`` returns the *weighted* cost per rollout, shape (K,).
    """

    name: str = "critic"

    def __init__(self, weight: float = 1.0, **params):
        if weight < 0:
            raise ValueError(f"critic {self.name}: weight must be >= 0, got {weight}")
        self.weight = float(weight)
        self.params = params

    def score(self, batch: RolloutBatch) -> torch.Tensor:  # pragma: no cover - interface
        raise NotImplementedError


CRITICS: dict[str, type[Critic]] = {}


def register(cls: type[Critic]) -> type[Critic]:
    """Class decorator: make a critic available by its ``name`` in configs."""
    CRITICS[cls.name] = cls
    return cls
