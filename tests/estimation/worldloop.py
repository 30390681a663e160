"""Closed-loop driver for the estimation tests: the sim World, a fixed command, and the
estimation stack on its SensorFrames (no planner, no episode harness)."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from ducct.estimation.calibration import LocalizationCalibration, PredictionCalibration
from ducct.estimation.consistency import ConsistencyAccumulator
from ducct.estimation.localization import AmclConfig, AmclLocalizer
from ducct.estimation.prediction import GoalDirectedPredictor, PredictorConfig
from ducct.estimation.tracking import PedestrianTracker, TrackerConfig


@dataclass
class LoopResult:
    acc: ConsistencyAccumulator
    true_pose: np.ndarray  # (S, 3)
    est_mean: np.ndarray  # (S, 3)
    est_cov: np.ndarray  # (S, 3, 3)
    loc_update_ms: list = field(default_factory=list)
    track_pred_ms: list = field(default_factory=list)


def load_scenario(name: str):
    from pathlib import Path

    from sim.world.scenario import load_scenario as _load

    return _load(Path(__file__).resolve().parents[2] / "conf" / "scenario" / f"{name}.yaml")


def run_loop(
    scenario: str = "empty",
    seed: int = 0,
    loc_calib: LocalizationCalibration | None = None,
    pred_calib: PredictionCalibration | None = None,
    amcl: AmclConfig | None = None,
    tracker: TrackerConfig | None = None,
    predictor: PredictorConfig | None = None,
    world_overrides: dict | None = None,
    v: float = 0.8,
    w: float = 0.0,
    x_stop: float = 38.0,
    max_steps: int = 1200,
    localize: bool = True,
    predict: bool = True,
) -> LoopResult:
    from sim.world.world import World, WorldConfig

    wcfg = WorldConfig()
    for k, val in (world_overrides or {}).items():
        sub, _, key = k.partition(".")
        if key:
            setattr(wcfg, sub, dataclasses.replace(getattr(wcfg, sub), **{key: val}))
        else:
            setattr(wcfg, sub, val)
    seeds = np.random.SeedSequence(seed).spawn(3)
    world = World(wcfg, load_scenario(scenario), np.random.default_rng(seeds[0]))
    frame = world.reset()
    truth = world.truth
    loc = None
    if localize:
        loc = AmclLocalizer(amcl or AmclConfig(), loc_calib or LocalizationCalibration(), world.map,
                            truth.robot_pose.copy(), np.random.default_rng(seeds[1]))
    trk = PedestrianTracker(tracker or TrackerConfig())
    pcfg = predictor or PredictorConfig()
    pred = GoalDirectedPredictor(pcfg, pred_calib or PredictionCalibration(), world.priors) if predict else None
    acc = ConsistencyAccumulator(pcfg.T, pcfg.dt)
    tp, em, ec = [], [], []
    res = LoopResult(acc, None, None, None)
    cmd = np.array([v, w])
    for _ in range(max_steps):
        truth = world.truth
        belief = None
        if loc is not None:
            belief = loc.update(frame.odometry, frame.scan)
            if loc.updated:
                res.loc_update_ms.append(loc.last_update_ms)
            tp.append(truth.robot_pose.copy())
            em.append(belief.mean.copy())
            ec.append(belief.cov.copy())
        tube = None
        if pred is not None:
            t0 = time.perf_counter()
            trk.update(frame.detections)
            tube = pred.predict(trk)
            res.track_pred_ms.append(1e3 * (time.perf_counter() - t0))
        acc.add(truth, belief, tube)
        if truth.robot_pose[0] >= x_stop:
            break
        frame = world.step(cmd)
    if tp:
        res.true_pose, res.est_mean, res.est_cov = np.array(tp), np.array(em), np.array(ec)
    return res
