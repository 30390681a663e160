"""The interfaces of the autonomy stack's components, written once.

The episode (sim/harness/episode.py), the run-folder writer, the report and the viewer
rely only on these. A component of the user's is any class with these methods, named by
``_target_`` in its config group and built by ``sim.harness.stack.build_stack`` as::

    Target(cfg, **context)

``cfg`` is the group's config, validated: an instance of the class's ``Config`` dataclass
when it has one (ours: ``Controller.Config is ControllerConfig`` and so on; a user's class
subclasses ours to keep the platform's keys), else the group's keys as an OmegaConf node.
``context`` holds the keyword arguments of the role (the ``CONTEXT`` line of each protocol
below) that the constructor's signature names; a constructor that needs anything else is
refused before the episode starts. docs/design.md ("Components") and docs/extending.md.

Frames and units everywhere: the map frame (x along the corridor, y across) in metres,
angles in radians, times in seconds, velocities in m/s and rad/s; tensors are torch
float32 on the stack's device unless stated.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ducct.messages import CycleRecord, Detections, LaserScan, Odometry, PlannerInput, PoseBelief, PredictionTube


@runtime_checkable
class Localizer(Protocol):
    """Estimates the robot pose from odometry and lidar, once per control step.

    CONTEXT: calib (LocalizationCalibration: the setup's motion-noise alphas), corridor
    (CorridorMap: the static map), initial_pose ((3,) the known start pose), rng
    (numpy Generator, seeded from the episode seed), world (the simulator: only the
    ground-truth localizer may read it; an estimator that does is a bug).
    """

    def update(self, odom: Odometry, scan: LaserScan | None) -> PoseBelief:
        """odom: wheel odometry (odom frame); scan: lidar or None between scans.
        Returns the belief N(mean (3,), cov (3, 3)) in the map frame; a zero covariance
        (a localizer without uncertainty) is allowed."""
        ...


@runtime_checkable
class Tracker(Protocol):
    """Tracks detected pedestrians by id. CONTEXT: none.

    ``t``: time [s] of the last update (None before the first). ``arrays`` is what the
    predictor reads: ids (N,) int, states x (N, 4) [x, y, vx, vy] and covariances
    P (N, 4, 4) of the tracks (confirmed ones only when asked)."""

    t: float | None

    def update(self, det: Detections) -> None:
        """Incorporate this step's detections (map frame, with their noise std)."""
        ...

    def arrays(self, confirmed_only: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ...


@runtime_checkable
class Predictor(Protocol):
    """Predicts each tracked pedestrian's Gaussian tube over the planning horizon.

    CONTEXT: calib (PredictionCalibration: Sigma_init, kappa_pred), priors
    (list[PedestrianPrior]: the pedestrians' known routes), device (torch.device).
    """

    def predict(self, tracker: Tracker) -> PredictionTube:
        """ids (N,), current (N, 2), mean (N, T, 2), cov (N, T, 2, 2) for steps t = 1..T
        (step t is t * dt after now); T = prediction.T, N may be 0."""
        ...

    def set_cov_scale(self, scale: np.ndarray | None) -> None:
        """Scale the step-h position covariance by scale[h - 1] ((T,)) from now on (the
        online calibrator's s_h); None restores the unscaled tube."""
        ...


@runtime_checkable
class Controller(Protocol):
    """Plans one velocity command per control step.

    CONTEXT: corridor (CorridorMap), goal ((2,) map frame), path ((n, 2) a first plan: the
    straight start-goal line until the navigator's first plan arrives through
    ``set_path``), device (torch.device), generator (torch.Generator seeded
    from the episode seed: the controller's only source of randomness).

    ``critics``: the cost terms it evaluates (a list, empty for a controller without
    critics; each has ``name``; ``set_risk_threshold`` talks to the one named "risk").
    """

    critics: list

    def step(self, inp: PlannerInput) -> tuple[np.ndarray, CycleRecord]:
        """inp: the belief, the current detections (N, 2) and the pedestrian tube (None
        unless ``controller.use_risk``). Returns the command u*_0 = (v [m/s], w [rad/s])
        as a float64 (2,) array and the cycle's record.

        What every record holds (``ducct.messages.CycleRecord``): ``nominal`` (T+1, 3)
        the planned trajectory from the belief mean (state 0) and ``u_star`` (T, 2) its
        controls. A controller without sampled rollouts returns K = 0: ``rollouts``
        (0, T+1, 3), ``weights`` (0,), ``rejected`` (0,) bool, ``critic_costs`` {} (see
        ``CycleRecord.plan_only``). Without risk: ``risk`` None and ``p_exec`` NaN (the
        log's p_hat columns are NaN and calibration metrics skip the run). Without a
        robot tube: ``robot_tube_mean`` / ``robot_tube_cov`` None. ``timings_ms`` may be
        empty (the episode then times the whole call as ``cycle_ms``). The log and the
        viewer show what exists and leave out the rest."""
        ...

    def reset(self) -> None:
        """Forget the warm start (a new navigation attempt)."""
        ...

    def set_path(self, path: np.ndarray) -> None:
        """A new global plan (n, 2) [m], map frame (the navigator replans at 1 Hz, Nav2's
        setPlan); a controller that does not follow a path ignores it."""
        ...

    def set_risk_threshold(self, threshold: float) -> None:
        """Set the chance-constraint rejection threshold 1 - sigma (online CDT); a
        controller without a chance constraint ignores it."""
        ...


@runtime_checkable
class OnlineCalibrator(Protocol):
    """Recalibrates the tube (and the threshold) from what the robot observes, per step.

    CONTEXT: T, dt (the prediction horizon [steps] and period [s]), threshold0 (the
    configured 1 - sigma), l_combined ([m] the robot + person collision distance).
    Built only when ``calibration.online.mode`` is not ``none``."""

    @property
    def scales(self) -> np.ndarray:
        """(T,) covariance scale s_h per horizon step, for ``Predictor.set_cov_scale``."""
        ...

    @property
    def threshold(self) -> float | None:
        """The rejection threshold to apply (None: leave the controller's)."""
        ...

    def before_prediction(self, tracker: Tracker, det: Detections, belief: PoseBelief) -> None:
        ...

    def after_prediction(self, t: float, tube: PredictionTube) -> None:
        ...

    def row(self) -> dict:
        """This step's columns for steps.parquet (``online_*``)."""
        ...

    def summary(self) -> dict:
        """Keys for episode.json at the end of the episode."""
        ...


@runtime_checkable
class Navigator(Protocol):
    """What drives the controller inside an episode (ours: Nav2's BT navigator, ducct/navigation).

    CONTEXT: corridor (CorridorMap), goal ((2,) or (3,) pose), controller (the episode's
    Controller, which the navigator calls and re-plans for through ``set_path``),
    failure_tolerance_s (controller_server's, [s]).

    ``tick(t, belief, frame, inp) -> (2,) command [v m/s, w rad/s]``, once per control step:
    after it, ``record`` is the controller's CycleRecord of this step or None (a recovery or
    the end commanded: the episode then runs the controller for the log only),
    ``controller_ms`` that cycle's wall time [ms], ``mode`` who commanded ("follow_path",
    "spin", "wait", "backup", "none"), ``step_events`` this step's finished actions as
    "kind:outcome(reason)" strings, ``plan_ms`` / ``costmap_ms`` the planner's and the
    global costmap's time this step [ms], and ``result`` None while navigating, then
    "succeeded" or "failed" (the episode ends as aborted). ``plan_log()``: the global plans
    for navigator.npz (sim/harness/runfolder.py NAVIGATOR_ARRAYS_DOC); ``summary()``: keys for
    episode.json."""

    record: CycleRecord | None
    result: str | None

    def tick(self, t: float, belief: PoseBelief, frame, inp: PlannerInput) -> np.ndarray:
        ...

    def plan_log(self) -> dict[str, np.ndarray]:
        ...

    def summary(self) -> dict:
        ...


@runtime_checkable
class EpisodeHook(Protocol):
    """Called by the episode loop once per step (the live viewer is one).

    ``hook({"row": the step's row dict, "episode": the Episode})``; ``finish(keep_serving)``
    after a finished episode, ``close()`` after a crashed one."""

    def __call__(self, info: dict) -> None:
        ...

    def finish(self, keep_serving: bool = False) -> None:
        ...

    def close(self) -> None:
        ...


def locate(target: str, where: str):
    """The object a dotted ``_target_`` names (Hydra's own lookup, as instantiate does it,
    without its error log); ValueError ``<where>: cannot import ...`` in one line."""
    from hydra._internal.utils import _locate

    if not isinstance(target, str) or not target:
        raise ValueError(f"{where} must be a dotted class name, got {target!r}")
    try:
        return _locate(target)
    except Exception as exc:  # ImportError / AttributeError, wrapped by hydra
        cause = exc.__cause__ or exc
        first = next((ln.strip() for ln in str(cause).splitlines() if ln.strip()), type(cause).__name__)
        raise ValueError(f"{where}: cannot import {target!r} ({type(cause).__name__}: {first})") from None


# the methods a class must have to serve in a role (checked on the class, before it is built)
ROLE_METHODS: dict[type, tuple[str, ...]] = {
    Localizer: ("update",),
    Tracker: ("update", "arrays"),
    Predictor: ("predict", "set_cov_scale"),
    Controller: ("step", "reset", "set_path", "set_risk_threshold"),
    OnlineCalibrator: ("before_prediction", "after_prediction", "row", "summary"),
    Navigator: ("tick", "plan_log", "summary"),
}
