"""Reading a run folder for the viewer, and the per-step snapshot both modes draw.

A run folder (sim/harness/log.py) holds ``episode.json`` (written last: its presence
marks a complete run), ``steps.parquet`` (one row per control step), ``record.npz``
(:class:`sim.harness.log.CycleLog`: truth every step, subsampled controller cycles) and
``.hydra/config.yaml``. :func:`load_run` checks all of it and raises
:class:`RunFolderError` with one line naming what is missing or inconsistent.

:class:`Snapshot` is what one frame shows, independent of where it came from: a
replayed step (:meth:`RunData.snapshot`) or the live episode
(:func:`viewer.live.snapshot_from_episode`). The scene builder
(:mod:`viewer.scene`) turns a snapshot into arrays; the viser layer only uploads them.
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

DEFAULT_LENGTH, DEFAULT_WIDTH = 40.0, 6.0
DEFAULT_L_ROBOT, DEFAULT_L_PERSON = 0.3, 0.5
DEFAULT_DT = 0.05

STEP_ARRAYS = ("step_t", "robot_pose", "est_pose", "est_cov", "ped_ids", "ped_pos")
CYCLE_ARRAYS = ("cycle_step", "rollouts", "weights", "rejected", "risk", "nominal", "robot_tube_mean",
                "robot_tube_cov", "tube_ids", "tube_mean", "tube_cov", "p_exec", "all_rejected")
OPTIONAL_CYCLE_ARRAYS = ("critic_names", "critic_costs")
STEP_COLUMNS = ("t", "x", "y", "yaw", "x_est", "y_est", "yaw_est", "cov_xx", "cov_xy", "cov_yy")


class RunFolderError(ValueError):
    """A folder that is not a (complete, readable) run; ``str()`` is one line."""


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
    l_robot = _get(cfg, "controller", "risk", "l_robot", default=DEFAULT_L_ROBOT)
    l_person = _get(cfg, "controller", "risk", "l_person", default=DEFAULT_L_PERSON)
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
    ctrl = _get(cfg, "controller", "name", default="")
    scen = _get(cfg, "scenario", "name", default="")
    seed = _get(cfg, "seed", default="")
    info.title = " ".join(str(s) for s in (ctrl, scen, f"seed {seed}" if seed != "" else "") if s != "")
    return info


def read_hydra_config(run_dir: Path) -> dict | None:
    path = Path(run_dir) / ".hydra" / "config.yaml"
    if not path.exists():
        return None
    try:
        from omegaconf import OmegaConf

        raw = OmegaConf.load(path)
        try:  # dt and prediction.T are interpolations (${world.dt}, ${controller.mppi.T})
            return OmegaConf.to_container(raw, resolve=True)
        except Exception:  # noqa: BLE001 - an unresolvable value: keep the raw strings
            return OmegaConf.to_container(raw, resolve=False)
    except Exception:  # noqa: BLE001 - the config only decorates the view
        try:
            import yaml  # type: ignore

            return yaml.safe_load(path.read_text())
        except Exception:  # noqa: BLE001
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
        self.plans = _load_plans(self.run_dir / "navigator.npz")  # [(t, (M, 2))], possibly empty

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


def _load_plans(path: Path) -> list[tuple[float, np.ndarray]]:
    if not path.exists():
        return []
    with np.load(path) as z:
        ends = np.cumsum(z["plan_len"])
        return [(float(t), z["plan_xy"][e - n:e].astype(float)) for t, n, e in zip(z["plan_t"], z["plan_len"], ends)]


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
    """Load and check a run folder; :class:`RunFolderError` (one line) if it is not one."""
    import pandas as pd

    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise RunFolderError(f"{run_dir}: no such folder")
    if not run_dir.is_dir():
        raise RunFolderError(f"{run_dir}: not a folder")
    present = {p.name for p in run_dir.iterdir()}
    missing = [n for n in ("episode.json", "steps.parquet", "record.npz") if n not in present]
    if "episode.json" in missing and "steps.parquet" in missing:
        runs = sorted(p.parent for p in run_dir.glob("*/episode.json"))
        hint = f"; it holds {len(runs)} run folders, e.g. {runs[0]}" if runs else ""
        raise RunFolderError(f"{run_dir}: not a run folder (no episode.json, steps.parquet, record.npz){hint}")
    if "episode.json" not in missing and "steps.parquet" in missing:
        failed = _failed_run(run_dir)
        if failed:
            raise RunFolderError(f"{run_dir}: the run failed, nothing to replay ({failed})")
    config = read_hydra_config(run_dir)
    cycles_logged = bool(_get(config, "log", "cycles", default=True))
    if not cycles_logged and "record.npz" in missing:
        missing.remove("record.npz")
    if missing:
        hint = " (incomplete run: episode.json is written last)" if "episode.json" in missing else ""
        raise RunFolderError(f"{run_dir}: missing {', '.join(missing)}{hint}")

    try:
        episode = json.loads((run_dir / "episode.json").read_text())
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{run_dir}/episode.json: unreadable ({_short(exc)})") from None
    if not isinstance(episode, dict):
        raise RunFolderError(f"{run_dir}/episode.json: not a JSON object")
    try:
        steps = pd.read_parquet(run_dir / "steps.parquet")
    except Exception as exc:  # noqa: BLE001 - pyarrow raises many types
        raise RunFolderError(f"{run_dir}/steps.parquet: unreadable or truncated ({_short(exc)})") from None
    lacking = [c for c in STEP_COLUMNS if c not in steps.columns]
    if lacking:
        raise RunFolderError(f"{run_dir}/steps.parquet: missing columns {', '.join(lacking)}")
    if len(steps) == 0:
        raise RunFolderError(f"{run_dir}/steps.parquet: no steps")

    record = None
    if (run_dir / "record.npz").exists():
        record = _load_record(run_dir / "record.npz")
        S = len(record["step_t"])
        if S != len(steps):
            raise RunFolderError(f"{run_dir}/record.npz: truncated log ({S} steps in record.npz, "
                                 f"{len(steps)} in steps.parquet)")
        C = len(record["cycle_step"])
        bad = [k for k in CYCLE_ARRAYS if len(record[k]) != C]
        if bad:
            raise RunFolderError(f"{run_dir}/record.npz: truncated log (cycle arrays {', '.join(bad)} "
                                 f"do not have {C} cycles)")
        if C and (record["cycle_step"].max() >= S or np.any(np.diff(record["cycle_step"]) <= 0)):
            raise RunFolderError(f"{run_dir}/record.npz: cycle_step out of range or not increasing")
        shapes = _check_shapes(record)
        if shapes:
            raise RunFolderError(f"{run_dir}/record.npz: {shapes}")
    _check_run_id(run_dir, episode, steps, record)
    return RunData(run_dir, episode, steps, record, config)


RUN_ID_KEY = "ducct_run_id"  # = sim.harness.log.RUN_ID_KEY (steps.parquet metadata)


def _check_run_id(run_dir: Path, episode: dict, steps, record: dict | None) -> None:
    """The run id the episode wrote into episode.json, steps.parquet and record.npz must
    agree (files copied in from another run do not); files from before run ids are let be."""
    ids = {"episode.json": episode.get("run_id"), "steps.parquet": steps.attrs.get(RUN_ID_KEY),
           "record.npz": None if record is None or "run_id" not in record else str(record["run_id"])}
    ref = ids["episode.json"]
    for name, rid in ids.items():
        if ref is not None and rid is not None and rid != ref:
            raise RunFolderError(f"{run_dir}/{name}: belongs to another run (run id {rid}, episode.json has {ref})")


def _failed_run(run_dir: Path) -> str | None:
    """The error of a run the harness recorded as failed (episode.json outcome "failed")."""
    try:
        ep = json.loads((run_dir / "episode.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(ep, dict) or ep.get("outcome") != "failed":
        return None
    return _short(RuntimeError(str(ep.get("error") or "no error recorded")))


def _load_record(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as z:
            names = set(z.files)
            missing = [k for k in STEP_ARRAYS + CYCLE_ARRAYS if k not in names]
            if missing:
                raise RunFolderError(f"{path}: missing arrays {', '.join(missing)}")
            return {k: z[k] for k in z.files}
    except RunFolderError:
        raise
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise RunFolderError(f"{path}: unreadable or truncated ({_short(exc)})") from None


def _check_shapes(r: dict[str, np.ndarray]) -> str | None:
    S, P = len(r["step_t"]), len(r["ped_ids"])
    C = len(r["cycle_step"])
    want = {"robot_pose": (S, 3), "est_pose": (S, 3), "est_cov": (S, 3, 3), "ped_pos": (S, P, 2)}
    if C:
        R, T1 = r["rollouts"].shape[1], r["rollouts"].shape[2]
        T = T1 - 1
        want.update({"rollouts": (C, R, T1, 3), "weights": (C, R), "rejected": (C, R), "risk": (C, R, T),
                     "nominal": (C, T1, 3), "robot_tube_mean": (C, T1, 3), "robot_tube_cov": (C, T1, 3, 3),
                     "tube_ids": (C, P), "tube_mean": (C, P, T, 2), "tube_cov": (C, P, T, 2, 2)})
    for k, shape in want.items():
        if r[k].shape != shape:
            if k == "ped_pos" and P == 0 and r[k].size == 0:
                continue
            return f"array {k} has shape {r[k].shape}, expected {shape}"
    return None


def _short(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:160]


def finite_or(x: float, default: float) -> float:
    return x if isinstance(x, (int, float)) and math.isfinite(x) else default
