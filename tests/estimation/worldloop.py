"""Closed-loop drivers for the estimation tests: the sim World under a fixed command,
and the estimation stack on its SensorFrames (no planner, no episode harness).

The command does not depend on the estimates, so one recorded run (``record``) can be
replayed through several calibrations (``replay_localization``, ``replay_prediction``)
with common random numbers: the same truth and sensor noise for every setup.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ducct.estimation.calibration import LocalizationCalibration, PredictionCalibration
from ducct.estimation.consistency import ConsistencyAccumulator
from ducct.estimation.localization import AmclConfig, AmclLocalizer
from ducct.estimation.prediction import GoalDirectedPredictor, PredictorConfig
from ducct.estimation.tracking import PedestrianTracker, TrackerConfig

ROOT = Path(__file__).resolve().parents[2]


def load_scenario(name: str):
    from sim.world.scenario import load_scenario as _load

    return _load(ROOT / "conf" / "scenario" / f"{name}.yaml")


def world_config(overrides: dict | None = None):
    """WorldConfig with dotted overrides, e.g. {"odometry.a_vv": 1.2, "dt": 0.05}."""
    from sim.world.world import WorldConfig

    wcfg = WorldConfig()
    for k, val in (overrides or {}).items():
        sub, _, key = k.partition(".")
        if key:
            setattr(wcfg, sub, dataclasses.replace(getattr(wcfg, sub), **{key: val}))
        else:
            setattr(wcfg, sub, val)
    return wcfg


@dataclass
class Recording:
    frames: list  # SensorFrame per step
    truths: list  # Truth per step (the truth at the frame's time)
    map: object
    priors: list
    start_pose: np.ndarray


def record(scenario: str = "empty", seed: int = 0, world_overrides: dict | None = None,
           v: float = 0.8, w: float = 0.0, x_stop: float = 38.0, max_steps: int = 1200) -> Recording:
    """Drive the World with the constant command (v, w) until x >= x_stop or max_steps."""
    from sim.world.world import World

    seeds = np.random.SeedSequence(seed).spawn(3)
    world = World(world_config(world_overrides), load_scenario(scenario), np.random.default_rng(seeds[0]))
    frame = world.reset()
    frames, truths = [], []
    cmd = np.array([v, w])
    for _ in range(max_steps):
        truth = world.truth
        frames.append(frame)
        truths.append(truth)
        if truth.robot_pose[0] >= x_stop:
            break
        frame = world.step(cmd)
    return Recording(frames, truths, world.map, world.priors, truths[0].robot_pose.copy())


@dataclass
class LocResult:
    acc: ConsistencyAccumulator
    true_pose: np.ndarray  # (S, 3)
    est_mean: np.ndarray  # (S, 3)
    est_cov: np.ndarray  # (S, 3, 3)
    update_ms: list = field(default_factory=list)
    n_updates: int = 0


def replay_localization(rec: Recording, calib: LocalizationCalibration, amcl: AmclConfig | None = None,
                        seed: int = 0) -> LocResult:
    loc = AmclLocalizer(amcl or AmclConfig(), calib, rec.map, rec.start_pose.copy(),
                        np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[1]))
    acc = ConsistencyAccumulator()
    tp, em, ec, ms = [], [], [], []
    for frame, truth in zip(rec.frames, rec.truths):
        b = loc.update(frame.odometry, frame.scan)
        if loc.updated:
            ms.append(loc.last_update_ms)
        acc.add_localization(truth.t, b, truth.robot_pose)
        tp.append(truth.robot_pose)
        em.append(b.mean)
        ec.append(b.cov)
    return LocResult(acc, np.array(tp), np.array(em), np.array(ec), ms, loc.n_updates)


@dataclass
class PredResult:
    acc: ConsistencyAccumulator
    cycle_ms: list
    vel_err: np.ndarray  # (n, 2) tracked minus true velocity of confirmed tracks
    tracker: PedestrianTracker


def replay_prediction(rec: Recording, calib: PredictionCalibration | dict, tracker: TrackerConfig | None = None,
                      predictor: PredictorConfig | None = None):
    """Tracker + predictor + prediction NEES over the recording. ``calib`` may be a dict
    {name: PredictionCalibration}: one tracker pass feeds a predictor per calibration
    (the tracker does not depend on it) and a dict {name: PredResult} is returned."""
    calibs = calib if isinstance(calib, dict) else {None: calib}
    trk = PedestrianTracker(tracker or TrackerConfig())
    pcfg = predictor or PredictorConfig()
    preds = {k: GoalDirectedPredictor(pcfg, c, rec.priors) for k, c in calibs.items()}
    accs = {k: ConsistencyAccumulator(pcfg.T, pcfg.dt) for k in calibs}
    ms, verr = [], []
    for frame, truth in zip(rec.frames, rec.truths):
        t0 = time.perf_counter()
        trk.update(frame.detections)
        tubes = {k: p.predict(trk) for k, p in preds.items()}
        ms.append(1e3 * (time.perf_counter() - t0) / len(preds))
        for k, tube in tubes.items():
            accs[k].add(truth, None, tube)
        ids, x, _ = trk.arrays(confirmed_only=True)
        if ids.size:
            lut = {int(i): k for k, i in enumerate(truth.ped_ids)}
            for i, xi in zip(ids, x):
                if int(i) in lut:
                    verr.append(xi[2:4] - truth.ped_vel[lut[int(i)]])
    verr = np.array(verr).reshape(-1, 2)
    out = {k: PredResult(accs[k], ms, verr, trk) for k in calibs}
    return out if isinstance(calib, dict) else out[None]
