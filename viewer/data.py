"""Reading a run folder for the viewer, and the per-step snapshot both modes draw.

A run folder (its files, their schema and the checks: :mod:`sim.harness.runfolder`)
holds ``episode.json`` (written last: its presence marks a complete run),
``steps.parquet`` (one row per control step), ``record.npz`` (truth every step,
subsampled controller cycles) and ``.hydra/config.yaml``. :func:`load_run` reads and
checks it there and raises :class:`RunFolderError` with one line naming what is missing
or inconsistent.

:class:`Snapshot` is what one frame shows, independent of where it came from: a
replayed step (:meth:`RunData.snapshot`) or the live episode
(:func:`viewer.live.snapshot_from_episode`). The scene builder
(:mod:`viewer.scene`) turns a snapshot into arrays; the viser layer only uploads them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim.harness import runfolder
from sim.harness.runfolder import (CYCLE_ARRAYS, OPTIONAL_CYCLE_ARRAYS, RUN_ID_KEY, STEP_ARRAYS,  # noqa: F401
                                   RunFolderError)

DEFAULT_LENGTH, DEFAULT_WIDTH = 40.0, 6.0
DEFAULT_L_ROBOT, DEFAULT_L_PERSON = 0.3, 0.5
DEFAULT_DT = 0.05

STEP_COLUMNS = runfolder.REQUIRED_STEP_COLUMNS


# ----------------------------------------------------------------------------- snapshot

@dataclass
class CycleData:
    """One recorded controller cycle (numpy; shapes as in CycleLog).

    rollouts (R, T+1, 3); weights, rejected (R,); risk (R, T); nominal (T+1, 3);
    robot_tube_mean (T+1, 3), robot_tube_cov (T+1, 3, 3) (NaN without a tube);
    tube_ids (P,) (-1: no tube), tube_mean (P, T, 2), tube_cov (P, T, 2, 2) (NaN rows
    for absent pedestrians); p_exec, all_rejected; critic_costs {name: (R,)}.
    """

    step: int
    rollouts: np.ndarray
    weights: np.ndarray
    rejected: np.ndarray
    risk: np.ndarray
    nominal: np.ndarray
    robot_tube_mean: np.ndarray
    robot_tube_cov: np.ndarray
    tube_ids: np.ndarray
    tube_mean: np.ndarray
    tube_cov: np.ndarray
    p_exec: float = float("nan")
    all_rejected: bool = False
    critic_costs: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def T(self) -> int:
        return int(self.tube_mean.shape[1]) if self.tube_mean.ndim == 3 else int(self.nominal.shape[0] - 1)


@dataclass
class Snapshot:
    """Everything one frame shows.

    step, t: step index and time [s]; robot_pose (3,) true; est_pose (3,), est_cov
    (3, 3) the localization belief; ped_pos (P, 2) true (NaN rows: absent); trail (n, 2)
    true positions so far; cycle: the latest recorded controller cycle at or before
    ``step`` (None before the first); p_hat, c_t, min_dist: the step's row values.
    """

    step: int
    t: float
    robot_pose: np.ndarray
    est_pose: np.ndarray
    est_cov: np.ndarray
    ped_pos: np.ndarray
    trail: np.ndarray
    cycle: CycleData | None = None
    p_hat: float = float("nan")
    c_t: bool = False
    min_dist: float = float("inf")
    global_plan: np.ndarray | None = None  # (M, 2) the navigator's plan in force (navigator.npz)
    nav_mode: str = ""  # what commanded the step: follow_path, spin, wait, backup (steps' nav_mode)


@dataclass
class WorldInfo:
    """Static scene facts: corridor size, footprint side, control period, horizon."""

    length: float = DEFAULT_LENGTH
    width: float = DEFAULT_WIDTH
    l_combined: float = DEFAULT_L_ROBOT + DEFAULT_L_PERSON
    dt: float = DEFAULT_DT
    T: int = 40
    start: tuple[float, float] = (2.0, 3.0)
    goal: tuple[float, float] = (38.0, 3.0)
    title: str = ""
    risk: Any = None  # the run's controller.risk: the collision geometry the viewer draws


# ----------------------------------------------------------------------------- config

def _get(node: Any, *path: str, default=None):
    for key in path:
        if node is None:
            return default
        if isinstance(node, dict):
            node = node.get(key)
        else:
            node = getattr(node, key, None)
    return default if node is None else node


def world_info_from_config(cfg: Any) -> WorldInfo:
    """Read corridor size, footprint and dt from a config (dict, DictConfig or Config).

    Tolerates the key spellings world.corridor_length / world.length /
    world.corridor.length (and the same for width); defaults 40 x 6 m, 0.3 + 0.5 m.
    """
    info = WorldInfo()
    if cfg is None:
        return info
    world = _get(cfg, "world")
    for attr, names in (("length", ("corridor_length", "length", "corridor.length")),
                        ("width", ("corridor_width", "width", "corridor.width"))):
        for name in names:
            val = _get(world, *name.split("."))
            if isinstance(val, (int, float)):
                setattr(info, attr, float(val))
                break
    # the collision label's radius: the evaluation's (sim/harness/evaluation.py), not the controller's footprint
    l_robot = _get(cfg, "evaluation", "l_robot", default=DEFAULT_L_ROBOT)
    l_person = _get(cfg, "evaluation", "l_person", default=DEFAULT_L_PERSON)
    info.l_combined = float(l_robot) + float(l_person)
    info.risk = _get(cfg, "controller", "risk")
    info.dt = float(_get(cfg, "controller", "mppi", "dt", default=DEFAULT_DT))
    info.T = int(_get(cfg, "controller", "mppi", "T", default=info.T))
    for attr, key in (("start", "robot_start"), ("goal", "goal")):
        val = _get(world, key)
        try:
            setattr(info, attr, (float(val[0]), float(val[1])))
        except (TypeError, IndexError, ValueError, KeyError):
            pass
    # controller._target_=my_ext...: the class's name, not "ducct"
    ctrl = runfolder.controller_label(_get(cfg, "controller", "name", default=""), _get(cfg, "controller", "_target_"))
    scen = _get(cfg, "scenario", "name", default="")
    seed = _get(cfg, "seed", default="")
    info.title = " ".join(str(s) for s in (ctrl, scen, f"seed {seed}" if seed != "" else "") if s != "")
    return info


def read_hydra_config(run_dir: Path) -> dict | None:
    """The run's config (None when absent or unreadable: the config only decorates the view)."""
    try:
        return runfolder.read_config(run_dir)
    except RunFolderError:
        return None


# ----------------------------------------------------------------------------- run data

class RunData:
    """A finished run folder, loaded and checked (see :func:`load_run`)."""

    def __init__(self, run_dir: Path, episode: dict, steps, record: dict[str, np.ndarray] | None,
                 config: dict | None):
        self.run_dir = Path(run_dir)
        self.episode = episode
        self.steps = steps
        self.record = record
        self.config = config
        self.info = world_info_from_config(config)
        if record is not None and record["tube_mean"].ndim == 4:
            self.info.T = int(record["tube_mean"].shape[2])
        if not self.info.title:
            self.info.title = self.run_dir.name
        self.n_steps = len(steps)
        self.t = steps["t"].to_numpy(dtype=float)
        if record is not None:
            self.cycle_step = np.asarray(record["cycle_step"], dtype=int)
            self.robot_pose = np.asarray(record["robot_pose"], dtype=float)
            self.est_pose = np.asarray(record["est_pose"], dtype=float)
            self.est_cov = np.asarray(record["est_cov"], dtype=float)
            self.ped_pos = np.asarray(record["ped_pos"], dtype=float)
            self.critic_names = [str(n) for n in record.get("critic_names", np.zeros(0))]
        else:
            self.cycle_step = np.zeros(0, dtype=int)
            self.robot_pose = steps[["x", "y", "yaw"]].to_numpy(dtype=float)
            self.est_pose = steps[["x_est", "y_est", "yaw_est"]].to_numpy(dtype=float)
            self.est_cov = _cov_from_steps(steps)
            self.ped_pos = np.zeros((self.n_steps, 0, 2))
            self.critic_names = []
        self.p_hat = _col(steps, "p_hat", np.nan)
        # per-horizon executed risk, {h: (S,)} from the p_hat_h{h} columns
        self.p_hat_h = {int(c[7:]): steps[c].to_numpy(dtype=float) for c in steps.columns
                        if c.startswith("p_hat_h") and c[7:].isdigit()}
        self.c_t = _col(steps, "c_t", False).astype(bool)
        self.min_dist = _col(steps, "min_dist", np.inf)
        self.nav_mode = _col(steps, "nav_mode", "")
        self.plans = runfolder.read_plans(self.run_dir)  # [(t, (M, 2))], possibly empty

    @property
    def n_peds(self) -> int:
        return int(self.ped_pos.shape[1])

    @property
    def n_cycles(self) -> int:
        return int(len(self.cycle_step))

    def cycle_index(self, step: int) -> int | None:
        """Index of the latest recorded cycle at or before ``step`` (None if none)."""
        if not self.n_cycles:
            return None
        i = int(np.searchsorted(self.cycle_step, step, side="right")) - 1
        return i if i >= 0 else None

    def cycle(self, i: int) -> CycleData:
        r = self.record
        costs = {}
        if "critic_costs" in r and len(self.critic_names):
            costs = {n: np.asarray(r["critic_costs"][i, j], dtype=float) for j, n in enumerate(self.critic_names)}
        return CycleData(
            step=int(r["cycle_step"][i]),
            rollouts=np.asarray(r["rollouts"][i], dtype=np.float32),
            weights=np.asarray(r["weights"][i], dtype=np.float32),
            rejected=np.asarray(r["rejected"][i], dtype=bool),
            risk=np.asarray(r["risk"][i], dtype=np.float32),
            nominal=np.asarray(r["nominal"][i], dtype=np.float32),
            robot_tube_mean=np.asarray(r["robot_tube_mean"][i], dtype=np.float32),
            robot_tube_cov=np.asarray(r["robot_tube_cov"][i], dtype=np.float32),
            tube_ids=np.asarray(r["tube_ids"][i], dtype=int),
            tube_mean=np.asarray(r["tube_mean"][i], dtype=np.float32),
            tube_cov=np.asarray(r["tube_cov"][i], dtype=np.float32),
            p_exec=float(r["p_exec"][i]),
            all_rejected=bool(r["all_rejected"][i]),
            critic_costs=costs,
        )

    def snapshot(self, step: int) -> Snapshot:
        step = int(np.clip(step, 0, self.n_steps - 1))
        ci = self.cycle_index(step)
        return Snapshot(
            step=step,
            t=float(self.t[step]),
            robot_pose=self.robot_pose[step],
            est_pose=self.est_pose[step],
            est_cov=self.est_cov[step],
            ped_pos=self.ped_pos[step] if self.n_peds else np.zeros((0, 2)),
            trail=self.robot_pose[: step + 1, :2],
            cycle=None if ci is None else self.cycle(ci),
            p_hat=float(self.p_hat[step]),
            c_t=bool(self.c_t[step]),
            min_dist=float(self.min_dist[step]),
            global_plan=self.plan_at(float(self.t[step])),
            nav_mode=str(self.nav_mode[step]),
        )

    def plan_at(self, t: float) -> np.ndarray | None:
        """The latest plan made at or before ``t`` (None before the first, or without navigator.npz)."""
        i = int(np.searchsorted([p[0] for p in self.plans], t + 1e-9, side="right")) - 1
        return self.plans[i][1] if i >= 0 else None


def _col(steps, name: str, default):
    if name in steps.columns:
        return steps[name].to_numpy()
    return np.full(len(steps), default)


def _cov_from_steps(steps) -> np.ndarray:
    n = len(steps)
    cov = np.zeros((n, 3, 3))
    names = {(0, 0): "cov_xx", (0, 1): "cov_xy", (0, 2): "cov_xyaw", (1, 1): "cov_yy", (1, 2): "cov_yyaw",
             (2, 2): "cov_yawyaw"}
    for (i, j), name in names.items():
        if name in steps.columns:
            cov[:, i, j] = cov[:, j, i] = steps[name].to_numpy(dtype=float)
    return cov


def load_run(run_dir: str | Path) -> RunData:
    """Load and check a run folder (:func:`sim.harness.runfolder.load`);
    :class:`RunFolderError` (one line) if it is not one."""
    episode, steps, record, config = runfolder.load(run_dir)
    return RunData(Path(run_dir), episode, steps, record, config)


def finite_or(x: float, default: float) -> float:
    return x if isinstance(x, (int, float)) and math.isfinite(x) else default
