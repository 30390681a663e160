"""How a run is scored: one evaluation setting, the same for every controller.

The collision label C_t, CR, the online calibration's near-collision event and the report
take l_combined = l_robot + l_person from ``EvaluationConfig`` (config key ``evaluation``;
the paper's 0.3 + 0.5 m, Sec. V-A), never from a controller's risk footprint: a controller
preset changes what a controller plans with, not how its run is scored.

Beside the label, two physical contacts of the robot's body (the pymunk shapes, read from
the solver's arbiters of each step, ``World.robot_contacts``):

- ``wall_contact``: the robot body touched a wall during the step;
- ``body_contact``: it touched a pedestrian's body (the bodies, 0.2 + 0.25 m, not CR's
  0.8 m between centres).

and one outcome: ``false_arrival`` — the navigator believes it has arrived (its
localization mean within ``arrival_tolerance`` of the goal, Nav2 bringup's goal checker
``xy_goal_tolerance``) while the true pose is outside the goal region
(``episode.goal_radius``): the run ends there, a failure (docs/design.md §9).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

OUTCOMES = ("success", "false_arrival", "aborted", "timeout")  # a finished run's outcome, in precedence order


@dataclass
class EvaluationConfig:
    l_robot: float = 0.3  # [m] robot footprint radius of the collision label (paper Sec. V-A)
    l_person: float = 0.5  # [m] pedestrian footprint radius of the collision label
    arrival_tolerance: float = 0.25  # [m] believed arrival: Nav2 SimpleGoalChecker xy_goal_tolerance

    def __post_init__(self):
        for key in ("l_robot", "l_person", "arrival_tolerance"):
            if not getattr(self, key) > 0:
                raise ValueError(f"evaluation.{key} must be > 0, got {getattr(self, key)}")

    @property
    def l_combined(self) -> float:
        """The label's centre distance l_robot + l_person [m]."""
        return float(self.l_robot + self.l_person)


def collision_label(min_dist: float, cfg: EvaluationConfig) -> bool:
    """C_t: the nearest pedestrian's centre is closer than l_combined to the robot's."""
    return bool(min_dist < cfg.l_combined)


def contact_flags(contacts: set) -> dict:
    """The step's contacts from ``World.robot_contacts`` (labels of what the robot body
    touched: ``"wall"`` or a pedestrian id): ``wall_contact``, ``body_contact`` (bool)."""
    return {"wall_contact": "wall" in contacts,
            "body_contact": any(not isinstance(c, str) for c in contacts)}


def believed_arrival(belief_xy, goal_xy, cfg: EvaluationConfig) -> bool:
    """The navigator's goal check on its belief: |belief - goal| <= arrival_tolerance."""
    d = np.asarray(belief_xy, float)[:2] - np.asarray(goal_xy, float)[:2]
    return bool(np.hypot(d[0], d[1]) <= cfg.arrival_tolerance)


def outcome(success: bool, false_arrival: bool, aborted: bool) -> str:
    """success (truth in the goal region) before false_arrival before aborted; else timeout."""
    return "success" if success else "false_arrival" if false_arrival else "aborted" if aborted else "timeout"


def contact_summary(wall: np.ndarray, body: np.ndarray, dt: float) -> dict:
    """episode.json's contact counts from the steps' flags (N,) bool, each step dt [s]:
    ``n_wall_contact_steps``, ``wall_contact_s``, ``wall_contact`` (any step), and the same
    for ``body_contact``."""
    out = {}
    for name, flags in (("wall_contact", wall), ("body_contact", body)):
        n = int(np.count_nonzero(np.asarray(flags, bool)))
        out[f"n_{name}_steps"], out[f"{name}_s"], out[name] = n, float(n * dt), n > 0
    return out
