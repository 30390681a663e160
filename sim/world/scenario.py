"""Scenario description: the pedestrians of one corridor scene (Hydra group ``scenario``).

A pedestrian starts at ``start`` and walks its ``waypoints`` in order, cyclically
(``start -> w0 -> w1 -> ... -> w_{M-1} -> w0 -> ...``); it switches to the next waypoint
once within the social-force goal radius (0.3 m). ``phase_s`` is a *time offset*: the
pedestrian stands still at its start (a standing person: it still feels and exerts social
and obstacle forces and can be pushed) for ``phase_s`` seconds of simulated time, then
walks. ``speed`` is its desired (nominal) speed v0.

Randomisation (per seed, via the ``np.random.Generator`` handed to :func:`sample_pedestrians`):
each start gets ``N(0, start_jitter_std^2 I)`` added, each speed ``N(0, speed_jitter_std^2)``,
drawn pedestrian by pedestrian in list order (start x, start y, speed). Waypoints are never
jittered: they are the routes the robot knows as priors.

YAML note: write coordinates as floats (``1.0``, not ``1``) — OmegaConf 2.3 rejects ints
inside the nested ``List[List[float]]`` of ``waypoints``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import List

import numpy as np


@dataclass
class PedestrianSpec:
    kind: str = "passing"  # passing | crossing (informational; routes define the motion)
    start: List[float] = field(default_factory=lambda: [0.0, 0.0])  # [x, y] map frame [m]
    waypoints: List[List[float]] = field(default_factory=list)  # [[x, y], ...] cyclic route
    speed: float = 1.0  # desired speed v0 [m/s]; <= 0: SocialForceConfig.nominal_speed
    phase_s: float = 0.0  # seconds standing at the start before walking


@dataclass
class ScenarioConfig:
    name: str = "empty"
    pedestrians: List[PedestrianSpec] = field(default_factory=list)
    start_jitter_std: float = 0.0  # [m], per axis
    speed_jitter_std: float = 0.0  # [m/s]


@dataclass
class PedestrianInit:
    """One pedestrian's sampled initial condition (numpy, for the world)."""

    id: int
    kind: str
    start: np.ndarray  # (2,)
    waypoints: np.ndarray  # (M, 2)
    speed: float
    phase_s: float


def sample_pedestrians(
    scenario: ScenarioConfig,
    rng: np.random.Generator,
    length: float = 40.0,
    width: float = 6.0,
    radius: float = 0.25,
    max_speed: float = 1.5,
    min_speed: float = 0.2,
    nominal_speed: float = 1.0,
) -> list[PedestrianInit]:
    """Jitter the scenario's starts and speeds reproducibly.

    Starts are clipped into the corridor (one radius + 5 cm from each wall); speeds into
    ``[min_speed, max_speed]``; a spec speed <= 0 means ``nominal_speed``. Ids are the list
    indices 0..N-1.
    """
    out: list[PedestrianInit] = []
    margin = radius + 0.05
    for i, p in enumerate(scenario.pedestrians):
        if p.kind not in ("passing", "crossing"):
            raise ValueError(f"pedestrian {i}: kind must be passing|crossing, got {p.kind!r}")
        wps = np.asarray(p.waypoints, dtype=float).reshape(-1, 2)
        if wps.shape[0] == 0:
            raise ValueError(f"pedestrian {i}: needs at least one waypoint")
        start = np.asarray(p.start, dtype=float).reshape(2) + rng.normal(0.0, 1.0, 2) * scenario.start_jitter_std
        base = float(p.speed) if p.speed > 0 else float(nominal_speed)
        speed = base + float(rng.normal(0.0, 1.0)) * scenario.speed_jitter_std
        start[0] = np.clip(start[0], margin, length - margin)
        start[1] = np.clip(start[1], margin, width - margin)
        speed = float(np.clip(speed, min_speed, max_speed))
        out.append(PedestrianInit(i, p.kind, start, wps, speed, float(p.phase_s)))
    return out


def load_scenario(path: str | Path) -> ScenarioConfig:
    """Load a scenario YAML (a ``conf/scenario/*.yaml`` file) against the schema."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.merge(OmegaConf.structured(ScenarioConfig), OmegaConf.load(str(path)))
    return OmegaConf.to_object(cfg)  # type: ignore[return-value]
