"""The autonomy stack of one episode, built from the config in one place.

Each component's config group carries a ``_target_`` (the class to build; default: ours,
see ``sim.harness.schema.COMPONENTS``). :func:`build_stack` builds every component of an
episode, :func:`build_controller` the controller alone (``ducct-bench`` uses it), both
through ``hydra.utils.instantiate`` as ``Target(cfg, **context)``: the group's validated
config object and the keyword arguments of the role that the constructor names
(``ducct/interfaces.py`` lists them per role). Whether a ``_target_`` imports, has the
role's methods and a constructor the context can satisfy is checked when the config is
built (``sim.harness.schema.to_config``), before anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from hydra.utils import instantiate

from ducct.interfaces import Controller, EpisodeHook, Localizer, Navigator, OnlineCalibrator, Predictor, Tracker
from ducct.messages import PoseBelief
from sim.harness.schema import COMPONENTS, Config, component_cfg, constructor_kwargs


def corridor_path(start, goal, n: int = 2) -> np.ndarray:
    """The straight line from start to goal, (n, 2): the controller's path until the
    navigator's first plan replaces it (before the first cycle), and ``ducct-bench``'s plan."""
    return np.linspace(np.asarray(start[:2], float), np.asarray(goal[:2], float), n)


class GroundTruthLocalizer:
    """``localization=ground_truth``: the true pose with a zero covariance. The one
    deliberate use of the truth by the stack, chosen by config (it reads the world)."""

    def __init__(self, cfg, world):
        self.world = world

    def update(self, odom, scan) -> PoseBelief:
        return PoseBelief(self.world.truth.robot_pose.copy(), np.zeros((3, 3)))


@dataclass
class Stack:
    """The components of one episode (ducct/interfaces.py). ``online`` is None without
    online calibration; the navigator (Nav2's BT navigator by default, ducct/navigation)
    plans the global path and calls the controller."""

    localizer: Localizer
    tracker: Tracker
    predictor: Predictor
    controller: Controller
    navigator: Navigator
    online: OnlineCalibrator | None = None


def build(group: str, cfg: Config, **context):
    """Build the component of config group ``group`` (dotted) through hydra's instantiate. As a
    partial: instantiate would turn dataclass arguments (the config, the map) into
    OmegaConf nodes, and the components take them as they are."""
    node = component_cfg(cfg, group)
    cls = COMPONENTS[group].resolve(node._target_)
    return instantiate({"_target_": node._target_, "_partial_": True})(node, **constructor_kwargs(cls, context))


def build_controller(cfg: Config, corridor, goal, path, device, generator: torch.Generator) -> Controller:
    """The controller of ``cfg`` (what the episode and ``ducct-bench`` run)."""
    return build("controller", cfg, corridor=corridor, goal=np.asarray(goal, float), path=path,
                 device=torch.device(device), generator=generator)


def build_stack(cfg: Config, world, device: torch.device, loc_rng: np.random.Generator,
                generator: torch.Generator) -> Stack:
    """Every component of an episode in ``world`` (already reset): the localizer (with
    ``loc_rng``), tracker, predictor, controller (with the torch ``generator``) and the
    online calibrator when ``calibration.online.mode`` is not ``none``, and the navigator
    around the controller."""
    start, goal = np.asarray(cfg.world.robot_start, float), np.asarray(cfg.world.goal, float)
    localizer = build("localization", cfg, calib=cfg.calibration.localization, corridor=world.map,
                      initial_pose=world.truth.robot_pose.copy(), rng=loc_rng, world=world)
    tracker = build("tracking", cfg)
    predictor = build("prediction", cfg, calib=cfg.calibration.prediction, priors=world.priors, device=device)
    controller = build_controller(cfg, world.map, goal, corridor_path(start, goal), device, generator)
    oc = cfg.calibration.online
    online = None if oc.mode == "none" else build(
        "calibration.online", cfg, T=cfg.prediction.T, dt=cfg.prediction.dt, threshold0=cfg.controller.risk.threshold,
        l_combined=cfg.evaluation.l_combined)  # the evaluation's label (sim/harness/evaluation.py)
    navigator = build("navigator", cfg, corridor=world.map, goal=goal, controller=controller,
                      failure_tolerance_s=cfg.controller.failure_tolerance_s)
    return Stack(localizer, tracker, predictor, controller, navigator, online)


def build_live_hook(cfg: Config) -> EpisodeHook | None:
    """The live viewer's episode hook (``viewer.live=true``), built from ``viewer._target_``
    so the harness does not import the viewer; None when live viewing is off."""
    if not cfg.viewer.live:
        return None
    return instantiate({"_target_": cfg.viewer._target_, "_partial_": True})(cfg)
