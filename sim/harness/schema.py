"""The structured-config schema of ``ducct-run``: every config group is typed.

Registered in Hydra's ConfigStore as ``base_config``; conf/config.yaml lists it first
in its defaults, so a misspelt key or a wrong type fails with the key's name, and value
checks run in each dataclass's ``__post_init__`` when the composed config is turned into
objects (:func:`to_config`).

Components (:data:`COMPONENTS`: localization, tracking, prediction, controller,
calibration.online) carry a ``_target_``, the class to build. Which keys such a group
may hold depends on that class, so the schema checks them in two stages:

1. composition (Hydra): the component groups are open mappings that start from our
   dataclass's defaults (:func:`composition_schema`), so a user's class may bring keys
   of its own; every other group is typed as before;
2. :func:`to_config`: each component's ``_target_`` is imported and checked against its
   role (``ducct/interfaces.py``), and the group is merged onto the class's ``Config``
   dataclass (ours when it has none; a user's must subclass ours): a misspelt key, a wrong
   type or an out-of-range value is the same one-line error as for any other group.

``validate_overrides`` (sim/harness/app.py) and the Hydra task both call to_config, so
a bad ``_target_`` or key is refused before anything is written (docs/design.md).
"""

from __future__ import annotations

import copy
import functools
import inspect
import typing
from dataclasses import MISSING, dataclass, field, fields, is_dataclass, make_dataclass
from typing import Any

from hydra.core.config_store import ConfigStore
import omegaconf
from omegaconf import DictConfig, OmegaConf

from ducct import interfaces

from ducct.estimation.calibration import LocalizationCalibration, PredictionCalibration
from ducct.estimation.localization import AmclConfig
from ducct.estimation.online_calibration import OnlineCalibrationConfig
from ducct.estimation.prediction import PredictorConfig
from ducct.estimation.tracking import TrackerConfig
from ducct.navigation.navigator import NavigatorConfig
from ducct.planning.controller import ControllerConfig
from sim.harness.evaluation import EvaluationConfig
from sim.harness.jobconfig import BASE_CONFIG, LOCALIZERS, builtin_targets, register_resolvers
from sim.harness.validate import check_config
from sim.world.scenario import ScenarioConfig
from sim.world.world import WorldConfig



@dataclass
class LocalizationConfig:
    """kind: ground_truth (true pose, zero covariance) or amcl (the particle filter), the
    setup's label. ``_target_``: the class built, ours of that kind or a Localizer of yours
    (docs/extending.md)."""

    kind: str = "amcl"
    amcl: AmclConfig = field(default_factory=AmclConfig)
    _target_: str = field(default="ducct.estimation.localization.AmclLocalizer", repr=False)

    def __post_init__(self):
        if self.kind not in LOCALIZERS:
            raise ValueError(f"localization.kind must be ground_truth or amcl, got {self.kind!r}")
        if self._target_ in LOCALIZERS.values() and self._target_ != LOCALIZERS[self.kind]:
            raise ValueError(f"localization._target_ {self._target_} is not the {self.kind} localizer "
                             f"({LOCALIZERS[self.kind]}): set localization=<option> instead")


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
    _target_: str = field(default="viewer.live.make_live_callback", repr=False)  # the live viewer's episode hook (viewer.live=true)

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
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)  # the label, for every controller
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


# ----------------------------------------------------------------------------- components


@dataclass(frozen=True)
class Component:
    """A config group that names the class to build (``_target_``).

    config: our config dataclass of the group (a user's class's ``Config`` subclasses
    it: the platform reads its keys, e.g. ``controller.mppi.T``); protocol: the role
    (ducct/interfaces.py); offered: the keyword arguments the stack passes
    (sim/harness/stack.py), of which the constructor takes the ones it names."""

    path: str
    config: type
    protocol: type
    offered: tuple[str, ...]

    @property
    def default(self) -> str:
        return self.config.__dataclass_fields__["_target_"].default

    def resolve(self, target: str) -> type:
        """The class ``target`` names, checked for the role: importable, a class with
        the role's methods, a Config subclassing ours, a constructor the stack can call.
        ValueError (one line, naming ``<path>._target_``) otherwise."""
        where = f"{self.path}._target_"
        cls = interfaces.locate(target, where)
        role = self.protocol.__name__
        if not inspect.isclass(cls):
            raise ValueError(f"{where}: {target!r} is not a class (a {role} class is built as Target(cfg, ...))")
        lacking = [m for m in interfaces.ROLE_METHODS[self.protocol] if not callable(getattr(cls, m, None))]
        if lacking:
            raise ValueError(f"{where}: {target} is not a {role}: it lacks {', '.join(lacking)} "
                             f"(the interface: ducct/interfaces.py {role})")
        schema = self.schema(cls)
        if not (is_dataclass(schema) and isinstance(schema, type) and issubclass(schema, self.config)):
            raise ValueError(f"{where}: {target}.Config must be a dataclass subclassing "
                             f"{self.config.__module__}.{self.config.__name__} (whose keys the platform reads)")
        needs = missing_arguments(cls, self.offered)
        if needs:
            raise ValueError(f"{where}: {target}(cfg, ...) needs {', '.join(needs)}, which a {role} is not given "
                             f"(offered: {', '.join(self.offered) or 'nothing'})")
        return cls

    def schema(self, cls: type) -> type:
        """The dataclass the group is checked against: the class's ``Config``, else ours."""
        return getattr(cls, "Config", self.config)


def missing_arguments(cls, offered: tuple[str, ...]) -> list[str]:
    """Constructor parameters after ``cfg`` without a default that are not ``offered``."""
    try:
        params = list(inspect.signature(cls).parameters.values())
    except (TypeError, ValueError):  # no signature to read: the call will say
        return []
    if not params or params[0].kind not in (params[0].POSITIONAL_ONLY, params[0].POSITIONAL_OR_KEYWORD,
                                            params[0].VAR_POSITIONAL):
        return ["cfg (a first, positional parameter)"]
    return [p.name for p in params[1:] if p.default is p.empty and p.name not in offered
            and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]


def constructor_kwargs(cls, context: dict[str, Any]) -> dict[str, Any]:
    """The part of ``context`` that ``cls(cfg, ...)`` names (all of it for ``**kwargs``)."""
    params = list(inspect.signature(cls).parameters.values())[1:]
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return dict(context)
    return {p.name: context[p.name] for p in params if p.name in context}


COMPONENTS: dict[str, Component] = {c.path: c for c in (
    Component("localization", LocalizationConfig, interfaces.Localizer,
              ("calib", "corridor", "initial_pose", "rng", "world")),
    Component("tracking", TrackerConfig, interfaces.Tracker, ()),
    Component("prediction", PredictorConfig, interfaces.Predictor, ("calib", "priors", "device")),
    Component("controller", ControllerConfig, interfaces.Controller,
              ("corridor", "goal", "path", "device", "generator")),
    Component("calibration.online", OnlineCalibrationConfig, interfaces.OnlineCalibrator,
              ("T", "dt", "threshold0", "l_combined")),
    Component("navigator", NavigatorConfig, interfaces.Navigator,
              ("corridor", "goal", "controller", "failure_tolerance_s")),
)}


def component_cfg(cfg: Config, path: str):
    """The config object of component group ``path`` (dotted) in a Config."""
    node = cfg
    for part in path.split("."):
        node = getattr(node, part)
    return node


def chosen_targets(cfg: Config) -> dict[str, str]:
    """The ``_target_`` values of a Config that name a class not of ours (a run of our
    components has none: its run id and config hash are what they were before targets)."""
    out = {}
    for key, ours in builtin_targets().items():
        node = cfg
        for part in key.split(".")[:-1]:
            node = getattr(node, part)
        if node._target_ not in ours:
            out[key] = node._target_
    return out


def composition_schema(cls: type = None, prefix: str = ""):
    """The schema Hydra composes over: :class:`Config` with each component group an open
    mapping holding our dataclass's defaults (``_target_`` included), so a user's class
    can bring its own keys; they are checked in :func:`to_config`.

    Its other groups are typed by copies of our dataclasses (:func:`_plain_dataclass`:
    the same names, fields, types and defaults, no methods), made here: Hydra pickles the
    ConfigStore and each job's composed config to a launcher's workers, and a copy travels
    by value, so a worker imports neither torch nor the components to read its job; it
    imports them only when the job really runs (a resumed sweep skips finished jobs fast;
    sim/harness/jobconfig.py)."""
    cls = Config if cls is None else cls
    hints = typing.get_type_hints(cls)
    out = []
    for f in fields(cls):
        path = prefix + f.name
        tp = hints[f.name]
        if path in COMPONENTS:
            defaults = OmegaConf.to_container(OmegaConf.structured(COMPONENTS[path].config))
            out.append((f.name, Any, field(default_factory=lambda d=defaults: copy.deepcopy(d))))
        elif any(c.startswith(path + ".") for c in COMPONENTS):
            sub = composition_schema(tp, path + ".")
            out.append((f.name, sub, field(default_factory=sub)))
        else:
            out.append(_plain_field(cls, f, tp))
    return make_dataclass(f"{cls.__name__}Composition", out)


@functools.cache
def _plain_dataclass(cls: type) -> type:
    """A copy of dataclass ``cls`` for the composition schema: its name, fields, types and
    defaults (nested dataclasses copied too), none of its methods or its module."""
    hints = typing.get_type_hints(cls)
    return make_dataclass(cls.__name__, [_plain_field(cls, f, hints[f.name]) for f in fields(cls)])


def _plain_field(cls: type, f, tp) -> tuple:
    """(name, type, field) of the copy. Every field gets a plain default, never a
    default_factory: dataclasses' MISSING sentinel, which a factory field's ``default`` is,
    does not survive a pickle, and OmegaConf would take the unpickled one for a default. So
    a list's default is a tuple, a nested dataclass's is its copy's class (OmegaConf builds
    its defaults), a required key OmegaConf's "???"."""
    where = f"{cls.__name__}.{f.name}"
    ptype = _plain_type(tp, where)
    if f.default_factory is not MISSING:
        value = f.default_factory()
        if is_dataclass(value):
            if value != type(value)():
                raise TypeError(f"composition schema: {where}: the default differs from {type(value).__name__}()'s")
            return f.name, ptype, field(default=_plain_dataclass(type(value)))
        default = _plain_value(value, where)
    elif f.default is MISSING:
        default = omegaconf.MISSING
    else:
        default = _plain_value(f.default, where)
    return f.name, ptype, field(default=default)


def _plain_type(tp, where: str):
    """``tp`` with every dataclass in it replaced by its copy; a type of another module
    than builtins and typing is refused (a job's config would import that module)."""
    if isinstance(tp, type) and is_dataclass(tp):
        return _plain_dataclass(tp)
    args = typing.get_args(tp)
    if args:
        plain = tuple(_plain_type(a, where) for a in args)
        if plain == args:
            return tp
        origin = typing.get_origin(tp)
        if origin is typing.Union:
            return typing.Union[plain]
        generic = {list: typing.List, dict: typing.Dict, tuple: typing.Tuple}.get(origin)
        if generic is None:
            raise TypeError(f"composition schema: {where}: cannot copy the type {tp}")
        return generic[plain if len(plain) > 1 else plain[0]]
    if tp is Any or tp is type(None) or getattr(tp, "__module__", None) in ("builtins", "typing"):
        return tp
    raise TypeError(f"composition schema: {where}: the type {tp} is of module {tp.__module__}, which every "
                    "sweep job would import to read its config (use a builtin type or a dataclass)")


def _plain_value(val, where: str):
    """A default as an immutable plain value (lists as tuples), for a field's ``default``."""
    if isinstance(val, (list, tuple)):
        return tuple(_plain_value(v, where) for v in val)
    if val is None or isinstance(val, (bool, int, float, str)):
        return val
    raise TypeError(f"composition schema: {where}: cannot copy the default {val!r} (plain values and lists only)")


def typed_schema(dcfg: DictConfig) -> DictConfig:
    """The typed schema of a composed config: :class:`Config` with each component group
    typed by its ``_target_``'s Config (ValueError for a bad ``_target_``)."""
    schema = OmegaConf.structured(Config)
    for path, comp in COMPONENTS.items():
        node = OmegaConf.select(dcfg, path, default=None)
        target = node.get("_target_", comp.default) if OmegaConf.is_dict(node) else comp.default
        cls = comp.resolve(target)
        if comp.schema(cls) is not comp.config:
            OmegaConf.update(schema, path, OmegaConf.structured(comp.schema(cls)), merge=False)
    return schema


def register_configs() -> None:
    ConfigStore.instance().store(name=BASE_CONFIG, node=composition_schema())
    register_resolvers()


def compose_config(overrides: list[str]) -> Config:
    """The validated Config that ``ducct-run OVERRIDES`` would run (conf/ and the command
    line), composed without running it: for scripts and benches that build an Episode."""
    from hydra import compose, initialize_config_dir

    from sim.harness.app import CONF_DIR

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return to_config(compose(config_name="config", overrides=list(overrides)))


def to_config(cfg: DictConfig) -> Config:
    """Composed DictConfig -> validated Config objects (runs every __post_init__).

    The config is merged onto its typed schema (:func:`typed_schema`: each component
    group typed by its ``_target_``), so unknown keys and wrong types fail with the key's
    name, then turned into objects. A run folder's saved ``.hydra/config.yaml`` (replayed
    with ``--config-path``) gets the same checks."""
    plain = OmegaConf.to_container(cfg, resolve=False)  # composed over composition_schema: retype it
    return OmegaConf.to_object(OmegaConf.merge(typed_schema(cfg), plain))
