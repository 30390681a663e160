"""The critic interface: each cost term is a small object with one ``score`` method.

As in Nav2's MPPI controller, critics are composed by name from the controller config
(``controller.critics.<name>``) and each critic's weighted cost per rollout is kept
for the log, so every contribution to the MPPI weights stays visible.
"""

from __future__ import annotations

import difflib
import math
import typing
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields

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
    when the robot position is treated as deterministic; path: the cycle's pruned
    ``LocalPath`` (ducct.planning.critics.path), or None.

    Critics may write: ``reject`` (K,) bool, rollouts violating a hard constraint;
    ``risk`` (K, T) per-rollout, per-step collision probability, for t = 1..T;
    ``failed``: every rollout is in collision (Nav2's ``fail_flag``, set by the costmap
    critic), which makes the controller reset and retry, then stop; ``collide`` (K,) bool,
    the rollouts that touch a lethal cell (set by the costmap critic).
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
    collide: torch.Tensor | None = None
    path: typing.Any = None  # critics.path.LocalPath of this cycle (None: no path critics)
    goal_yaw: float | None = None  # the plan's final heading [rad] (Nav2's path.yaws[-1]; GoalAngleCritic)
    extras: dict = field(default_factory=dict)

    @property
    def K(self) -> int:
        return int(self.states.shape[0])

    @property
    def T(self) -> int:
        return int(self.controls.shape[1])


@dataclass
class CriticParams:
    """A critic's parameters; each critic subclasses this once, with types and Nav2's
    defaults, and reads them as ``self.p.<name>``. ``weight``: Nav2's ``cost_weight``."""

    weight: float = 1.0


def _typed(value, kind, key: str):
    """``value`` as ``kind`` (bool, int, float, str), or a one-line ValueError."""
    ok = {bool: isinstance(value, bool),
          int: isinstance(value, int) and not isinstance(value, bool),
          float: isinstance(value, (int, float)) and not isinstance(value, bool),
          str: isinstance(value, str)}.get(kind)
    if ok is None:
        return value
    if not ok:
        raise ValueError(f"{key} must be {kind.__name__}, got {value!r}")
    if kind is float:
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{key} must be a finite number, got {value}")
    return value


def make_params(cls: type[CriticParams], values: Mapping, where: str) -> CriticParams:
    """Build ``cls`` from a config mapping: an unknown key or a wrong type is a one-line
    ValueError naming the valid keys (and the closest one)."""
    hints = typing.get_type_hints(cls)
    valid = [f.name for f in fields(cls)]
    out = {}
    for key, value in dict(values).items():
        if key not in hints:
            close = difflib.get_close_matches(str(key), valid, n=1)
            hint = f"; did you mean {close[0]!r}" if close else ""
            raise ValueError(f"{where}.{key}: unknown key (valid: {', '.join(valid)}){hint}")
        out[key] = _typed(value, hints[key], f"{where}.{key}")
    params = cls(**out)
    if params.weight < 0:
        raise ValueError(f"{where}.weight must be >= 0, got {params.weight}")
    return params


class Critic:
    """Base class. Subclasses set ``name`` and ``Params`` and implement ``score``.

    ``score`` returns the *weighted* cost per rollout, shape (K,). ``params`` is the
    typed ``p`` as a mapping (read-only view for code that indexes by key).
    """

    name: str = "critic"
    Params: type[CriticParams] = CriticParams
    compile: bool = False  # run its kernels compiled (ducct.planning.kernels; set by the Controller)

    def __init__(self, **params):
        self.p = make_params(self.Params, params, f"controller.critics.{self.name}")
        self.weight = float(self.p.weight)
        self.params = asdict(self.p)

    def score(self, batch: RolloutBatch) -> torch.Tensor:  # pragma: no cover - interface
        raise NotImplementedError


CRITICS: dict[str, type[Critic]] = {}


def register(cls: type[Critic]) -> type[Critic]:
    """Class decorator: make a critic available by its ``name`` in configs."""
    CRITICS[cls.name] = cls
    return cls


def critic_class(name: str, params: Mapping | None) -> tuple[type[Critic], dict]:
    """The class of ``controller.critics.<name>`` and its parameters without ``_target_``.

    A critic with a ``_target_`` (a dotted class name: one of the user's, from outside the
    package; nothing to register or import here) is that class, which must subclass
    :class:`Critic`; otherwise the registered critic ``name``. One-line ValueError for an
    unknown name, an import failure or a class that is not a Critic."""
    params = dict(params or {})
    target = params.pop("_target_", None)
    where = f"controller.critics.{name}"
    if target is None:
        if name == "risk" or name not in CRITICS:
            known = sorted(set(CRITICS) - {"risk"})
            raise ValueError(f"controller.critics: unknown critic {name!r} (known: {', '.join(known)}; "
                             f"or give its class as {where}._target_)")
        return CRITICS[name], params
    from ducct.interfaces import locate

    cls = locate(target, f"{where}._target_")
    if not (isinstance(cls, type) and issubclass(cls, Critic)):
        raise ValueError(f"{where}._target_: {target} is not a critic (subclass "
                         "ducct.planning.critics.Critic and implement score(batch) -> (K,))")
    return cls, params
