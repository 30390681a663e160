"""Messages between the world (``sim``) and the autonomy stack (``ducct``).

``sim`` produces the sensor messages and consumes the velocity command; ``ducct``
consumes sensor messages and produces beliefs, prediction tubes and commands.
Nothing here carries ground truth: a ``ducct`` module that needs the truth is a bug.

Frames: ``map`` is the corridor frame (x along the corridor, y across, origin at the
lower-left corner, walls at y = 0 and y = corridor width). ``odom`` is the robot's
odometry frame; it coincides with ``map`` at t = 0 and drifts away from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch


@dataclass(frozen=True)
class Odometry:
    """Wheel odometry: the robot pose integrated from noisy wheel increments.

    t: time [s]; pose: (3,) x, y, yaw in the odom frame; twist: (2,) measured v, omega.
    Consumers difference consecutive poses to get increments (Nav2 AMCL does the same).
    """

    t: float
    pose: np.ndarray
    twist: np.ndarray


@dataclass(frozen=True)
class LaserScan:
    """A planar lidar scan in the robot frame (sensor at the robot centre).

    angles: (B,) beam angles [rad] relative to the robot heading; ranges: (B,) [m],
    ``range_max`` where nothing was hit (as a real driver reports max range).
    """

    t: float
    angles: np.ndarray
    ranges: np.ndarray
    range_min: float
    range_max: float


@dataclass(frozen=True)
class Detections:
    """Pedestrian detections in the map frame: true centre + Gaussian noise, by id.

    ids: (N,) int; positions: (N, 2) [m]; std: the detector's noise std [m], known to
    the tracker as its measurement noise. Only pedestrians within range are present.
    """

    t: float
    ids: np.ndarray
    positions: np.ndarray
    std: float


@dataclass(frozen=True)
class SensorFrame:
    """Everything the robot senses at one control step."""

    odometry: Odometry
    scan: LaserScan | None
    detections: Detections


@dataclass(frozen=True)
class PedestrianPrior:
    """Prior knowledge of one pedestrian's route (as a map is prior knowledge).

    The goal-directed predictor of paper Sec. IV-E walks the mean along these
    waypoints; it is not told which waypoint the pedestrian currently heads to.
    waypoints: (M, 2) map frame; cyclic: the route repeats after the last waypoint.
    """

    id: int
    waypoints: np.ndarray
    cyclic: bool = True


@dataclass(frozen=True)
class CorridorMap:
    """The static map both the world and the robot know: a closed rectangular corridor.

    walls: (W, 4) segments x0, y0, x1, y1 in the map frame.
    """

    length: float
    width: float
    walls: np.ndarray

    @staticmethod
    def rectangle(length: float, width: float) -> "CorridorMap":
        L, W = float(length), float(width)
        walls = np.array(
            [[0.0, 0.0, L, 0.0], [L, 0.0, L, W], [L, W, 0.0, W], [0.0, W, 0.0, 0.0]]
        )
        return CorridorMap(L, W, walls)


@dataclass(frozen=True)
class PoseBelief:
    """Gaussian localization belief N(mean, cov) of paper eq:gaussian_state.

    mean: (3,) x, y, yaw in the map frame; cov: (3, 3). A ground-truth localizer
    hands a zero covariance; planners must accept it.
    """

    mean: np.ndarray
    cov: np.ndarray


@dataclass(frozen=True)
class PredictionTube:
    """Gaussian prediction tubes of N pedestrians over the planning horizon.

    ids: (N,) int; mean: (N, T, 2) and cov: (N, T, 2, 2) torch float32 tensors for
    steps t = 1..T (step t is t*dt after now); current: (N, 2) torch, the tracked
    position now (t = 0). N may be 0.
    """

    ids: np.ndarray
    current: torch.Tensor
    mean: torch.Tensor
    cov: torch.Tensor

    @property
    def n(self) -> int:
        return int(self.mean.shape[0])

    @staticmethod
    def empty(T: int, device: str | torch.device = "cpu") -> "PredictionTube":
        return PredictionTube(
            ids=np.zeros(0, dtype=int),
            current=torch.zeros(0, 2, device=device),
            mean=torch.zeros(0, T, 2, device=device),
            cov=torch.zeros(0, T, 2, 2, device=device),
        )


@dataclass
class PlannerInput:
    """What the controller receives each cycle.

    belief: localization belief; obstacles_now: (N, 2) torch, the current pedestrian
    positions as the robot perceives them (Vanilla's costmap uses these); tube:
    predictions for the risk-aware controllers (None for Vanilla).
    """

    belief: PoseBelief
    obstacles_now: torch.Tensor
    tube: PredictionTube | None = None


@dataclass
class CycleRecord:
    """What one controller cycle did, for the log and the viewer.

    Tensors are detached CPU tensors. Shapes: rollouts (K, T+1, 3), weights (K,),
    rejected (K,) bool, critic_costs {name: (K,)}, nominal (T+1, 3) the rollout of
    U*, u_star (T, 2), risk (K, T) or None, robot_tube_mean (T+1, 3) and
    robot_tube_cov (T+1, 3, 3) or None, p_exec = eq:executed_step_risk (nan
    without risk), all_rejected flag, failed (every rollout in the costmap's lethal zone
    after ``retries`` resets: the command is a braking step), timings_ms {stage: ms},
    n_nonfinite_rollouts (rollouts rejected for a non-finite cost / risk / state),
    warm_start_reset (the optimum was non-finite: the command is the braking fallback,
    see ducct/guard.py).
    """

    rollouts: torch.Tensor
    weights: torch.Tensor
    rejected: torch.Tensor
    critic_costs: dict[str, torch.Tensor]
    nominal: torch.Tensor
    u_star: torch.Tensor
    risk: torch.Tensor | None = None
    robot_tube_mean: torch.Tensor | None = None
    robot_tube_cov: torch.Tensor | None = None
    p_exec: float = float("nan")
    all_rejected: bool = False
    failed: bool = False
    retries: int = 0
    timings_ms: dict[str, float] = field(default_factory=dict)
    n_nonfinite_rollouts: int = 0
    warm_start_reset: bool = False

    @staticmethod
    def plan_only(nominal: torch.Tensor, u_star: torch.Tensor, **fields) -> "CycleRecord":
        """The record of a controller without sampled rollouts (K = 0), risk or tube:
        nominal (T+1, 3) the planned trajectory from the belief mean, u_star (T, 2) its
        controls; ``fields`` sets any other field (e.g. timings_ms, failed)."""
        T1 = int(nominal.shape[0])
        nominal = torch.as_tensor(nominal, dtype=torch.float32).cpu()
        return CycleRecord(rollouts=torch.zeros(0, T1, 3), weights=torch.zeros(0), rejected=torch.zeros(0, dtype=torch.bool),
                           critic_costs={}, nominal=nominal, u_star=torch.as_tensor(u_star, dtype=torch.float32).cpu(),
                           **fields)
