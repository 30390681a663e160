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

Validation (before anything runs, one-line ``ValueError`` each): ``kind`` is passing |
crossing, ``speed`` > 0, ``phase_s`` >= 0, ``start`` two numbers, at least one waypoint of two
numbers each (here, :meth:`PedestrianSpec.__post_init__`); every start and waypoint inside
the corridor, at least one pedestrian radius from each wall (:func:`check_layout`, called by
``sim.harness.validate.check_cross`` with the world's corridor). ``name`` is a free-form label.

YAML note: write coordinates as floats (``1.0``, not ``1``) — OmegaConf 2.3 rejects ints
inside the nested ``List[List[float]]`` of ``waypoints``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import List

import numpy as np


KINDS = ("passing", "crossing")


@dataclass
class PedestrianSpec:
    kind: str = "passing"  # passing | crossing (informational; routes define the motion)
    start: List[float] = field(default_factory=lambda: [0.0, 0.0])  # [x, y] map frame [m]
    waypoints: List[List[float]] = field(default_factory=list)  # [[x, y], ...] cyclic route
    speed: float = 1.0  # desired speed v0 [m/s], > 0
    phase_s: float = 0.0  # seconds standing at the start before walking

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"scenario pedestrian kind must be one of {' | '.join(KINDS)}, got {self.kind!r}")
        if not (isinstance(self.speed, (int, float)) and self.speed > 0):
            raise ValueError(f"scenario pedestrian speed must be > 0 [m/s], got {self.speed}")
        if not self.phase_s >= 0:
            raise ValueError(f"scenario pedestrian phase_s must be >= 0 [s], got {self.phase_s}")
        if len(self.start) != 2:
            raise ValueError(f"scenario pedestrian start must be two numbers (x, y), got {list(self.start)}")
        if not self.waypoints or any(len(w) != 2 for w in self.waypoints):
            raise ValueError("scenario pedestrian waypoints must be one or more (x, y) pairs, got "
                             f"{[list(w) for w in self.waypoints]}")


@dataclass
class ScenarioConfig:
    name: str = "empty"  # free-form label, any name (shipped: c3p3 | c6p6 | c9p9 | empty); the report gives the paper's values only to c3p3 / c6p6 / c9p9 with their shipped layout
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

    Starts are clipped into the corridor (one radius + 5 cm from each wall; the jitter may
    push one out); speeds into ``[min_speed, max_speed]``. Ids are the list indices 0..N-1.
    The specs are validated when built (:class:`PedestrianSpec`: kind, speed > 0, waypoints),
    so ``nominal_speed`` no longer stands in for a speed <= 0; it stays for the callers.
    """
    out: list[PedestrianInit] = []
    margin = radius + 0.05
    for i, p in enumerate(scenario.pedestrians):
        wps = np.asarray(p.waypoints, dtype=float).reshape(-1, 2)
        start = np.asarray(p.start, dtype=float).reshape(2) + rng.normal(0.0, 1.0, 2) * scenario.start_jitter_std
        speed = float(p.speed) + float(rng.normal(0.0, 1.0)) * scenario.speed_jitter_std
        start[0] = np.clip(start[0], margin, length - margin)
        start[1] = np.clip(start[1], margin, width - margin)
        speed = float(np.clip(speed, min_speed, max_speed))
        out.append(PedestrianInit(i, p.kind, start, wps, speed, float(p.phase_s)))
    return out


def check_layout(scenario: ScenarioConfig, length: float, width: float, radius: float) -> None:
    """Every start and waypoint inside the corridor (0, length) x (0, width), at least
    ``radius`` (the pedestrian's) from each wall; else one ``ValueError`` line naming the
    pedestrian, the point and the allowed box."""
    lo_x, hi_x, lo_y, hi_y = radius, length - radius, radius, width - radius
    for i, p in enumerate(scenario.pedestrians):
        for what, pt in (("start", p.start), *((f"waypoints[{j}]", w) for j, w in enumerate(p.waypoints))):
            x, y = float(pt[0]), float(pt[1])
            if not (lo_x <= x <= hi_x and lo_y <= y <= hi_y):
                raise ValueError(f"scenario.pedestrians[{i}].{what} = [{x:g}, {y:g}] is outside the corridor or "
                                 f"inside a wall: must be within [{lo_x:g}, {hi_x:g}] x [{lo_y:g}, {hi_y:g}] m "
                                 f"(corridor {length:g} x {width:g} m, pedestrian radius {radius:g} m)")


def load_scenario(path: str | Path) -> ScenarioConfig:
    """Load a scenario YAML (a ``conf/scenario/*.yaml`` file) against the schema."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.merge(OmegaConf.structured(ScenarioConfig), OmegaConf.load(str(path)))
    return OmegaConf.to_object(cfg)  # type: ignore[return-value]
