"""The structured-config schema of ``ducct-run``: every config group is typed.

Registered in Hydra's ConfigStore as ``base_config``; conf/config.yaml lists it first
in its defaults, so a misspelt key or a wrong type fails at composition with the key's
name, and value checks run in each dataclass's ``__post_init__`` when the composed
config is turned into objects (:func:`to_config`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from ducct.estimation.calibration import LocalizationCalibration, PredictionCalibration
from ducct.estimation.localization import AmclConfig
from ducct.estimation.online_calibration import OnlineCalibrationConfig
from ducct.estimation.prediction import PredictorConfig
from ducct.estimation.tracking import TrackerConfig
from ducct.navigation.navigator import NavigatorConfig
from ducct.planning.controller import ControllerConfig
from sim.harness.validate import check_config
from sim.world.scenario import ScenarioConfig
from sim.world.world import WorldConfig


@dataclass
class LocalizationConfig:
    """kind: ground_truth (true pose, zero covariance) or amcl (the particle filter)."""

    kind: str = "amcl"
    amcl: AmclConfig = field(default_factory=AmclConfig)

    def __post_init__(self):
        if self.kind not in ("ground_truth", "amcl"):
            raise ValueError(f"localization.kind must be ground_truth or amcl, got {self.kind!r}")


@dataclass
class CalibrationConfig:
    localization: LocalizationCalibration = field(default_factory=LocalizationCalibration)
    prediction: PredictionCalibration = field(default_factory=PredictionCalibration)
    online: OnlineCalibrationConfig = field(default_factory=OnlineCalibrationConfig)


@dataclass
class EpisodeConfig:
    time_limit_s: float = 150.0
    goal_radius: float = 2.0
    sf_sample_hz: float = 1.0  # the sampling rate of episode.json's sf_1hz
    sf_atan2_swap: bool = False  # the evaluator's sfm.py atan2(t_x, t_y) argument order

    def __post_init__(self):
        for key in ("time_limit_s", "goal_radius", "sf_sample_hz"):
            if not getattr(self, key) > 0:
                raise ValueError(f"episode.{key} must be > 0, got {getattr(self, key)}")


@dataclass
class LogConfig:
    """cycles: write record.npz for the viewer; every record_every-th cycle, n_rollouts of K."""

    cycles: bool = True
    record_every: int = 2
    n_rollouts: int = 48

    def __post_init__(self):
        if self.record_every < 1 or self.n_rollouts < 1:
            raise ValueError("log.record_every and log.n_rollouts must be >= 1")


@dataclass
class ViewerConfig:
    """live: serve the running episode; host: address to bind (127.0.0.1: this machine only;
    0.0.0.0 exposes it); port 1-65535 (the next free one if busy); keep_serving: after the
    episode ends, keep the page up until Ctrl-C."""

    live: bool = False
    port: int = 8080
    host: str = "127.0.0.1"
    keep_serving: bool = False

    def __post_init__(self):
        if not 1 <= self.port <= 65535:
            raise ValueError(f"viewer.port must be in 1-65535, got {self.port}")


@dataclass
class Config:
    seed: int = 0
    device: str = "cpu"
    torch_threads: int = 1
    keep_freed_memory: bool = True  # glibc heap keeps freed blocks (sim/harness/process.py)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    navigator: NavigatorConfig = field(default_factory=NavigatorConfig)  # Nav2's BT navigator (ducct/navigation)
    localization: LocalizationConfig = field(default_factory=LocalizationConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    tracking: TrackerConfig = field(default_factory=TrackerConfig)
    prediction: PredictorConfig = field(default_factory=PredictorConfig)
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    log: LogConfig = field(default_factory=LogConfig)
    viewer: ViewerConfig = field(default_factory=ViewerConfig)
    memory_budget_gib: float = 4.0  # refuse a run whose estimated buffers exceed it (sim/harness/validate.py)

    def __post_init__(self):
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        if self.torch_threads < 1:
            raise ValueError(f"torch_threads must be >= 1, got {self.torch_threads}")
        if not (self.device == "cpu" or self.device.startswith("cuda")):
            raise ValueError(f"device must be cpu or cuda[:N], got {self.device!r}")
        check_config(self)  # every number finite and in range, cross-key checks, memory estimate


def _run_dirname(override_dirname: str) -> str:
    """A sweep job's folder name from its overrides: ``controller=dra,seed=3``.
    Group paths' slashes become dots so one job is one folder level; the name depends
    only on the job's overrides, which is what lets an interrupted sweep resume."""
    return override_dirname.replace("/", ".") or "default"


def register_configs() -> None:
    ConfigStore.instance().store(name="base_config", node=Config)
    if not OmegaConf.has_resolver("ducct_dirname"):
        OmegaConf.register_new_resolver("ducct_dirname", _run_dirname)


def to_config(cfg: DictConfig) -> Config:
    """Composed DictConfig -> validated Config objects (runs every __post_init__).

    A config that was not composed over the schema (a run folder's saved
    ``.hydra/config.yaml``, replayed with ``--config-path``) is merged onto it first,
    so it gets the same type checks."""
    if OmegaConf.get_type(cfg) is not Config:
        cfg = OmegaConf.merge(OmegaConf.structured(Config), cfg)
    return OmegaConf.to_object(cfg)
