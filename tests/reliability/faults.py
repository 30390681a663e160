"""Fault injection for the closed loop: replace one input channel's values by NaN /
inf / huge / singular / negative-definite ones on a window of control cycles.

``inject(episode, channel, kind, steps)`` wraps the episode's sources (the world's
sensor frame, the localizer's belief, the predictor's tube) in place; the stack's
guard must catch what they hand out.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from ducct.messages import PoseBelief, PredictionTube

BAD = {"nan": np.nan, "inf": np.inf, "huge": 1e12}
# channel -> the faults tried on it
CASES = {
    "odometry": ("nan", "inf"),
    "scan": ("nan", "inf"),
    "detections": ("nan", "inf", "huge"),
    "belief_mean": ("nan", "inf"),
    "belief_cov": ("nan", "inf", "singular", "negdef"),
    "tube_mean": ("nan", "inf", "huge"),
    "tube_cov": ("nan", "inf", "huge", "singular", "negdef"),
}


def _matrix(kind: str, d: int) -> np.ndarray:
    if kind == "singular":
        return np.zeros((d, d))
    if kind == "negdef":
        return -np.eye(d)
    return np.full((d, d), BAD[kind]) if kind != "huge" else 1e12 * np.eye(d)


def inject(ep, channel: str, kind: str, steps: range) -> None:
    active = lambda: ep.step_index in steps  # noqa: E731  (the cycle about to run)
    if channel in ("odometry", "scan", "detections"):
        world_step = ep.world.step

        def step(u):
            frame = world_step(u)
            if ep.step_index + 1 not in steps:  # this frame feeds the next cycle
                return frame
            if channel == "odometry":
                return replace(frame, odometry=replace(frame.odometry, pose=np.full(3, BAD[kind])))
            if channel == "scan" and frame.scan is not None:
                r = frame.scan.ranges.copy()
                r[::7] = BAD[kind]
                return replace(frame, scan=replace(frame.scan, ranges=r))
            if channel == "detections" and len(frame.detections.ids):
                p = np.array(frame.detections.positions, dtype=float)
                p[0] = BAD[kind] if kind != "huge" else 1e6
                return replace(frame, detections=replace(frame.detections, positions=p))
            return frame

        ep.world.step = step
    elif channel.startswith("belief"):
        belief = ep.belief

        def bad_belief(*frame):
            b = belief(*frame)
            if not active():
                return b
            if channel == "belief_mean":
                return PoseBelief(np.full(3, BAD[kind]), b.cov)
            return PoseBelief(b.mean, _matrix(kind, 3))

        ep.belief = bad_belief
    else:
        predict = ep.predictor.predict

        def bad_predict(tracker, device=None):
            tube = predict(tracker, device)
            if not active() or tube.n == 0:
                return tube
            mean, cov = tube.mean.clone(), tube.cov.clone()
            if channel == "tube_mean":
                mean[0, 3:] = BAD[kind] if kind != "huge" else 1e12
            else:
                cov[0, 3:] = torch.as_tensor(_matrix(kind, 2), dtype=cov.dtype)
            return PredictionTube(ids=tube.ids, current=tube.current, mean=mean, cov=cov)

        ep.predictor.predict = bad_predict
