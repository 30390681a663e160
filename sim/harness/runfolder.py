"""The run folder: the one contract between the episode (writer), the report and the viewer.

This module owns the file names, what each file holds (columns / arrays and their units),
the run id that ties the files of one run together, and reading and writing them. The
episode (sim/harness/episode.py), the app (sim/harness/app.py), the record builder
(sim/harness/log.py), the report (sim/harness/report/) and the viewer (viewer/data.py,
viewer/live.py) call it; nothing else names a run file. docs/design.md, "The run folder".

Files:

- ``episode.json`` (:data:`EPISODE`): outcome and every metric; written last, via a
  temporary file and ``os.replace``, so a folder with an episode.json is a finished run.
  A crashed run has ``outcome: failed`` and an ``error`` string, next to ``error.txt``
  (:data:`ERROR`, its traceback).
- ``steps.parquet`` (:data:`STEPS`): one row per control step, :data:`STEP_COLUMNS_DOC`.
- ``nees.parquet`` (:data:`NEES`): one row per NEES sample, :data:`NEES_COLUMNS_DOC`.
- ``record.npz`` (:data:`RECORD`): what the viewer replays, :data:`RECORD_ARRAYS_DOC`.
- ``navigator.npz`` (:data:`NAVIGATOR`): the navigator's global plans, :data:`NAVIGATOR_ARRAYS_DOC`.
- ``.hydra/config.yaml`` (:data:`HYDRA_CONFIG`): the composed config (written by Hydra).
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from sim.harness.evaluation import OUTCOMES as EVALUATION_OUTCOMES

EPISODE, STEPS, NEES, RECORD, ERROR = "episode.json", "steps.parquet", "nees.parquet", "record.npz", "error.txt"
NAVIGATOR = "navigator.npz"
HYDRA_CONFIG = ".hydra/config.yaml"
RUN_FILES = (EPISODE, STEPS, NEES, RECORD, NAVIGATOR, ERROR)  # what a rerun into the same folder removes first
COMPLETE = EVALUATION_OUTCOMES  # navigation outcomes (sim/harness/evaluation.py decides which)
OUTCOMES = (*COMPLETE, "failed")  # failed: the run crashed

RUN_ID_KEY = "ducct_run_id"  # the run id in steps.parquet's schema metadata, record.npz's run_id, episode.json's run_id

# Per-horizon calibration (issue 7): p_hat_h{h} = sum_k w_k P_hat_{k,h}, the cycle's
# weighted risk h steps ahead (h = 1 is p_hat); its label c_t_h{h} (collision h steps
# after the cycle's start) is c_t shifted by h - 1 rows, added when the episode is saved.
HORIZON_STEPS = (1, 2, 5, 10, 20, 40)

STEP_COLUMNS_DOC = """
t                       [s] time at the start of the step
x, y, yaw               [m, m, rad] true robot pose after the step (map frame)
v, w                    [m/s, rad/s] true robot twist after the step
x_est, y_est, yaw_est   [m, m, rad] localization mean used by the planner this step
cov_xx, cov_xy, cov_xyaw, cov_yy, cov_yyaw, cov_yawyaw  [m^2, m rad, rad^2] its covariance
v_cmd, w_cmd            [m/s, rad/s] the command u*_0 applied
p_hat                   [1] executed-step risk eq:executed_step_risk (NaN without risk)
c_t                     [bool] label: true robot-pedestrian centre distance after the step < l_combined
                        (evaluation.l_robot + evaluation.l_person, the same for every controller)
wall_contact, body_contact  [bool] the robot body touched a wall / a pedestrian's body during the step
                        (pymunk contacts; sim/harness/evaluation.py)
p_hat_h{h}, c_t_h{h}    [1] the same at horizon step h in HORIZON_STEPS (1, 2, 5, 10, 20, 40):
                        sum_k w_k P_hat_{k,h} of this cycle and the label h steps later (NaN where
                        there is no risk or the episode ended first)
min_dist                [m] that distance (inf with no pedestrians)
n_detected              [1] pedestrians detected this step
n_rejected, all_rejected  [1, bool] rollouts rejected by the chance constraint; the fallback flag
failed, retries         [bool, 1] every rollout in the costmap's lethal zone after `retries` resets
                        (Nav2's fail_flag / retry_attempt_limit): the command was a braking step
n_nonfinite_inputs, n_nonfinite_rollouts, n_warm_start_resets  [1] refused inputs (ducct/guard.py)
nav_mode                who commanded this step: follow_path (the controller), spin, wait, backup, none
nav_events              the navigator's actions finished this step, "kind:outcome(reason)", ';'-separated
sf_step                 [m/s^2] social force sum_peds |F_soc(robot -> ped)| after the step (HuNavSim evaluator)
cost_<critic>           [1] MPPI-weighted mean cost of each critic, sum_k w_k S_k^critic (none without rollouts)
online_scale_h{h}, online_cov_h{h}  [1] (calibration/online != none) the ACI tube scale s_h and the running
                        coverage of the re-detections at h in (1, 10, 40); online_threshold,
                        online_event (aci_cdt): the rejection threshold 1 - sigma and the observed
                        near-collision flag
<stage>_ms              [ms] wall time: controller stages (cycle_ms the whole controller cycle),
                        localization_ms, prediction_ms, online_ms; nav_ms (the navigator's own),
                        nav_plan_ms, nav_costmap_ms (its planner, its global costmap)
"""
# the columns every reader may rely on (a controller of the user's writes these too)
REQUIRED_STEP_COLUMNS = ("t", "x", "y", "yaw", "x_est", "y_est", "yaw_est", "cov_xx", "cov_xy", "cov_yy")

NEES_COLUMNS_DOC = """
kind     'loc' | 'pred'
t        [s] time of the estimate: the belief's time for 'loc', the time the tube was made for 'pred'
h        [1] horizon step (0 for 'loc')
id       pedestrian id (-1 for 'loc')
value    [1] the NEES (dof 2)
"""

RECORD_ARRAYS_DOC = """
Every step (S of them): step_t (S,) [s]; robot_pose (S, 3) true; est_pose (S, 3); est_cov (S, 3, 3);
ped_ids (P,); ped_pos (S, P, 2) true (NaN when absent). Every record_every-th cycle (C of them):
cycle_step (C,) step index; rollouts (C, R, T+1, 3) float16, R of the K rollouts evenly strided
(:func:`rollout_subset`: rejected ones are represented; R = 0 for a controller without rollouts);
weights / rejected (C, R); risk (C, R, T) (NaN without risk); nominal (C, T+1, 3) the executed plan;
robot_tube_mean (C, T+1, 3), robot_tube_cov (C, T+1, 3, 3) (NaN without a tube); tube_ids (C, P)
(-1: none), tube_mean (C, P, T, 2), tube_cov (C, P, T, 2, 2): the pedestrian tubes the planner used,
NaN-padded to the scenario's P; critic_names (n,), critic_costs (C, n, R); p_exec (C,);
all_rejected (C,); run_id. Poses in the map frame [m, m, rad].
"""
NAVIGATOR_ARRAYS_DOC = """
plan_t (P,) [s] the times of the P global plans; plan_len (P,) points in each; plan_xy (sum plan_len, 2)
[m] their points, concatenated (every few of the planner's points, map frame).
"""
STEP_ARRAYS = ("step_t", "robot_pose", "est_pose", "est_cov", "ped_ids", "ped_pos")
CYCLE_ARRAYS = ("cycle_step", "rollouts", "weights", "rejected", "risk", "nominal", "robot_tube_mean",
                "robot_tube_cov", "tube_ids", "tube_mean", "tube_cov", "p_exec", "all_rejected")
OPTIONAL_CYCLE_ARRAYS = ("critic_names", "critic_costs")


class RunFolderError(ValueError):
    """A folder that is not a (complete, readable) run; ``str()`` is one line."""


# ----------------------------------------------------------------------------- run id

def run_id(cfg) -> str:
    """The id written into every file of a run: from the typed config, so a rerun of the
    same config and seed writes identical files, id included. Component classes chosen by
    ``_target_`` count where they are not the defaults (a run of ours keeps the id it had
    before components had targets)."""
    from sim.harness.schema import chosen_targets

    text = repr(cfg)
    targets = chosen_targets(cfg)
    if targets:
        text += repr(sorted(targets.items()))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def run_ids(episode: dict, steps: pd.DataFrame | None, record: dict | None) -> dict[str, str | None]:
    """The id each file carries (None: the file, or its id, is absent)."""
    return {EPISODE: episode.get("run_id"),
            STEPS: None if steps is None else steps.attrs.get(RUN_ID_KEY),
            RECORD: None if record is None or "run_id" not in record else str(record["run_id"])}


def check_run_id(run_dir: Path, episode: dict, steps: pd.DataFrame | None, record: dict | None) -> None:
    """The files of a run must carry episode.json's run id (files copied in from another run
    do not); files from before run ids are let be. RunFolderError otherwise."""
    ids = run_ids(episode, steps, record)
    ref = ids[EPISODE]
    for name, rid in ids.items():
        if ref is not None and rid is not None and rid != ref:
            raise RunFolderError(f"{run_dir}/{name}: belongs to another run (run id {rid}, episode.json has {ref})")


# ----------------------------------------------------------------------------- labels

OUR_PACKAGES = ("ducct", "sim", "viewer", "hydra_plugins")  # a _target_ in one of these names a class of ours
OUR_CONTROLLERS = ("vanilla", "dra", "dra_official", "ducct")  # conf/controller/: the paper's controllers


def is_user_target(target) -> bool:
    """Whether a ``_target_`` value names a class of the user's (not of our packages)."""
    return isinstance(target, str) and bool(target) and target.split(".")[0] not in OUR_PACKAGES


def user_targets(cfg) -> dict[str, str]:
    """Dotted key -> value of every ``_target_`` in a stored config (a mapping) that names a
    class not of ours (docs/extending.md): ``{"controller._target_": "my_ext.straight.StraightToGoal"}``;
    Hydra's own node is skipped."""
    out: dict[str, str] = {}

    def walk(node, prefix):
        for k, v in node.items():
            if isinstance(v, dict):
                if not (prefix == "" and k == "hydra"):
                    walk(v, f"{prefix}{k}.")
            elif k == "_target_" and is_user_target(v):
                out[prefix + k] = v

    if isinstance(cfg, dict):
        walk(cfg, "")
    return out


def class_name(target) -> str:
    """``my_ext.straight.StraightToGoal`` -> ``StraightToGoal``."""
    return str(target).rsplit(".", 1)[-1]


def controller_name(cfg, choice: str | None = None) -> str | None:
    """The controller's label: Hydra's group choice (``choice``), else ``controller.name``
    — unless ``controller._target_`` is a user's class and that label names one of ours (a
    ``controller._target_=...`` override keeps the default group, ``ducct``): then the
    class's name. A yaml of the user's (``controller=straight``) keeps its own name."""
    label = choice
    if label is None and isinstance(cfg, dict):
        ctrl = cfg.get("controller")
        label = ctrl.get("name") if isinstance(ctrl, dict) else None
    return controller_label(label, user_targets(cfg).get("controller._target_"))


def controller_label(label, target) -> str | None:
    """The rule of :func:`controller_name` on its two inputs: the group choice or
    ``controller.name`` (``label``) and ``controller._target_`` (``target``)."""
    if is_user_target(target) and (label is None or str(label) in OUR_CONTROLLERS or not str(label)):
        return class_name(target)
    return None if label is None else str(label)


# ----------------------------------------------------------------------------- writing

def write_atomic(path: Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` via a temporary sibling and os.replace."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    mode = "wb" if isinstance(data, bytes) else "w"
    with open(tmp, mode) as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def write_json(path: Path, obj: dict) -> None:
    write_atomic(path, json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def write_parquet(path: Path, frame: pd.DataFrame, run_id: str | None = None) -> None:
    """Write atomically; ``run_id`` goes into the file's schema metadata (RUN_ID_KEY)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    if run_id is not None:
        frame = frame.copy()
        frame.attrs[RUN_ID_KEY] = run_id  # pandas stores attrs in the parquet schema metadata
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def horizon_labels(steps: pd.DataFrame) -> pd.DataFrame:
    """Add c_t_h{h} (float: 1/0, NaN past the episode's end) next to each p_hat_h{h}:
    row t's label h steps ahead is c_t of row t + h - 1."""
    c = steps["c_t"].astype(float) if "c_t" in steps else None
    for h in HORIZON_STEPS:
        if c is not None and f"p_hat_h{h}" in steps:
            steps[f"c_t_h{h}"] = c.shift(-(h - 1))
    return steps


def write_steps(run_dir: Path, rows: list[dict], rid: str | None) -> None:
    """steps.parquet from the episode's rows (one dict per step), horizon labels added."""
    write_parquet(Path(run_dir) / STEPS, horizon_labels(pd.DataFrame(rows)), rid)


def write_nees(run_dir: Path, samples: pd.DataFrame) -> None:
    """nees.parquet (columns :data:`NEES_COLUMNS_DOC`)."""
    write_parquet(Path(run_dir) / NEES, samples)


def write_record(run_dir: Path, arrays: dict[str, np.ndarray], rid: str | None) -> None:
    """record.npz (:data:`RECORD_ARRAYS_DOC`), compressed, atomically."""
    write_npz(Path(run_dir) / RECORD, arrays, rid)


def write_navigator(run_dir: Path, arrays: dict[str, np.ndarray]) -> None:
    """navigator.npz (:data:`NAVIGATOR_ARRAYS_DOC`), compressed, atomically."""
    write_npz(Path(run_dir) / NAVIGATOR, arrays)


def read_plans(run_dir: Path) -> list[tuple[float, np.ndarray]]:
    """The global plans of navigator.npz as [(t, (M, 2))], empty without the file."""
    path = Path(run_dir) / NAVIGATOR
    if not path.exists():
        return []
    try:
        with np.load(path) as z:
            ends = np.cumsum(z["plan_len"])
            return [(float(t), z["plan_xy"][e - n:e].astype(float))
                    for t, n, e in zip(z["plan_t"], z["plan_len"], ends)]
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: unreadable ({_short(exc)})") from None


def write_npz(path: Path, arrays: dict[str, np.ndarray], rid: str | None = None) -> None:
    arrays = dict(arrays)
    if rid is not None:
        arrays["run_id"] = np.array(rid)
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def write_episode(run_dir: Path, summary: dict) -> None:
    """episode.json: last, it marks the run complete."""
    write_json(Path(run_dir) / EPISODE, summary)


def write_failure(run_dir: Path, traceback_text: str, summary: dict) -> None:
    """A crashed run: error.txt (the traceback), then episode.json with ``outcome: failed``."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / ERROR).write_text(traceback_text)
    write_episode(run_dir, {"outcome": "failed", "success": False, **summary})


def clear(run_dir: Path) -> None:
    """Remove a previous run's files (a rerun never leaves old files next to new ones)."""
    for name in RUN_FILES:
        (Path(run_dir) / name).unlink(missing_ok=True)


# ----------------------------------------------------------------------------- the record's cycles

def rollout_subset(K: int, R: int) -> np.ndarray:
    """Indices of the R of K rollouts a record keeps: evenly strided over the batch, so
    rejected ones (sampled anywhere in it) are represented. (min(R, K),) int."""
    return np.linspace(0, K - 1, min(int(R), int(K))).round().astype(int)


def cycle_arrays(record, tube, n_rollouts: int, T: int, index: dict[int, int] | None = None,
                 critic_names: list[str] | None = None) -> dict[str, np.ndarray]:
    """One controller cycle (a CycleRecord and the PredictionTube it planned with) as the
    record's per-cycle arrays (:data:`RECORD_ARRAYS_DOC`, without the leading C axis).

    ``index`` maps pedestrian id -> row of the scenario's P pedestrians (tubes NaN-padded
    to P); None keeps the tube's own pedestrians in its order. ``critic_names`` orders
    ``critic_costs`` (default: the record's order). Fields a controller does not have
    (risk, tubes, rollouts) are NaN-filled / empty, as the record's format says."""
    K = int(record.weights.shape[0])
    idx = rollout_subset(K, n_rollouts)
    names = list(record.critic_costs) if critic_names is None else critic_names
    if index is None:
        ids = np.asarray(tube.ids, dtype=int) if tube is not None else np.zeros(0, int)
        index = {int(p): i for i, p in enumerate(ids)}
    P = len(index)
    tube_ids = np.full(P, -1)
    tube_mean = np.full((P, T, 2), np.nan, dtype=np.float32)
    tube_cov = np.full((P, T, 2, 2), np.nan, dtype=np.float32)
    if tube is not None:
        for j, pid in enumerate(tube.ids):
            i = index.get(int(pid))
            if i is not None:
                tube_ids[i] = pid
                tube_mean[i] = tube.mean[j].cpu().numpy()
                tube_cov[i] = tube.cov[j].cpu().numpy()
    nan_T = np.full((len(idx), T), np.nan, dtype=np.float32)
    return {
        "rollouts": record.rollouts[idx].numpy().astype(np.float16),
        "weights": record.weights[idx].numpy().astype(np.float32),
        "rejected": record.rejected[idx].numpy(),
        "risk": nan_T if record.risk is None else record.risk[idx].numpy().astype(np.float32),
        "nominal": record.nominal.numpy().astype(np.float32),
        "robot_tube_mean": (np.full((T + 1, 3), np.nan, np.float32) if record.robot_tube_mean is None
                            else record.robot_tube_mean.numpy().astype(np.float32)),
        "robot_tube_cov": (np.full((T + 1, 3, 3), np.nan, np.float32) if record.robot_tube_cov is None
                           else record.robot_tube_cov.numpy().astype(np.float32)),
        "tube_ids": tube_ids, "tube_mean": tube_mean, "tube_cov": tube_cov,
        "critic_costs": (np.stack([record.critic_costs[n][idx].numpy() for n in names]).astype(np.float32)
                         if names else np.zeros((0, len(idx)), np.float32)),
        "p_exec": record.p_exec, "all_rejected": record.all_rejected,
    }


# ----------------------------------------------------------------------------- reading

def _short(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:160]


def read_json(path: Path) -> dict:
    """A JSON object file, or RunFolderError (unreadable / not an object)."""
    try:
        obj = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{path}: unreadable ({_short(exc)})") from None
    if not isinstance(obj, dict):
        raise RunFolderError(f"{path}: not a JSON object")
    return obj


def read_episode(run_dir: Path) -> dict:
    return read_json(Path(run_dir) / EPISODE)


def completed_episode(run_dir: Path) -> dict | None:
    """episode.json of a finished run (outcome success / timeout / aborted), else None."""
    try:
        ep = read_episode(run_dir)
    except RunFolderError:
        return None
    return ep if ep.get("outcome") in COMPLETE else None


def failed_error(run_dir: Path) -> str | None:
    """The error of a run the harness recorded as failed (episode.json outcome "failed")."""
    try:
        ep = read_episode(run_dir)
    except RunFolderError:
        return None
    if ep.get("outcome") != "failed":
        return None
    return _short(RuntimeError(str(ep.get("error") or "no error recorded")))


def read_parquet(path: Path, columns: list[str] | None = None) -> pd.DataFrame:
    """A parquet file of the run (RunFolderError when unreadable); ``attrs`` keep the run id."""
    try:
        return pd.read_parquet(path, columns=columns)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises many types
        raise RunFolderError(f"{path}: unreadable or truncated ({_short(exc)})") from None


def read_steps(run_dir: Path, columns: list[str] | None = None) -> pd.DataFrame:
    return read_parquet(Path(run_dir) / STEPS, columns)


def step_columns(run_dir: Path) -> list[str]:
    """The column names of the run's steps.parquet from its footer (no data is read);
    RunFolderError when the file is missing or its footer does not parse."""
    import pyarrow.parquet as pq

    path = Path(run_dir) / STEPS
    try:
        return list(pq.read_schema(path).names)
    except Exception as exc:  # noqa: BLE001 - OSError, ArrowInvalid
        raise RunFolderError(f"{path}: unreadable or truncated ({_short(exc)})") from None


def read_nees(run_dir: Path) -> pd.DataFrame:
    return read_parquet(Path(run_dir) / NEES)


def read_record(run_dir: Path, arrays: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """record.npz as a dict of arrays (all, or ``arrays``); RunFolderError when unreadable
    or lacking the arrays of :data:`STEP_ARRAYS` + :data:`CYCLE_ARRAYS`."""
    path = Path(run_dir) / RECORD
    try:
        with np.load(path, allow_pickle=False) as z:
            names = set(z.files)
            want = STEP_ARRAYS + CYCLE_ARRAYS if arrays is None else arrays
            missing = [k for k in want if k not in names]
            if missing:
                raise RunFolderError(f"{path}: missing arrays {', '.join(missing)}")
            return {k: z[k] for k in (z.files if arrays is None else arrays)}
    except RunFolderError:
        raise
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise RunFolderError(f"{path}: unreadable or truncated ({_short(exc)})") from None


def is_run_dir(path: Path) -> bool:
    """A run folder is a folder holding .hydra/config.yaml (finished or not)."""
    return (Path(path) / HYDRA_CONFIG).is_file()


def _yaml(path: Path):
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: ~10x faster on big sweeps
    try:
        with open(path, encoding="utf-8") as fh:
            return yaml.load(fh, Loader=loader)
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{path}: unreadable ({_short(exc)})") from None


def read_hydra(run_dir: Path, name: str):
    """Another file of the run's .hydra/ (``hydra.yaml``: Hydra's runtime choices and job
    number; ``overrides.yaml``: the job's overrides) parsed, None when absent;
    RunFolderError when it does not parse."""
    path = (Path(run_dir) / HYDRA_CONFIG).parent / name
    return _yaml(path) if path.is_file() else None


def read_config(run_dir: Path, resolve: bool = True) -> dict | None:
    """The run's .hydra/config.yaml as a dict (interpolations resolved where they resolve),
    None when absent; RunFolderError when it does not parse as a mapping."""
    path = Path(run_dir) / HYDRA_CONFIG
    if not path.is_file():
        return None
    cfg = _yaml(path)
    if not isinstance(cfg, dict):
        raise RunFolderError(f"{path}: not a mapping")
    if resolve:
        from omegaconf import OmegaConf

        try:  # dt and prediction.T are interpolations (${world.dt}, ${controller.mppi.T})
            cfg = OmegaConf.to_container(OmegaConf.create(cfg), resolve=True)
        except Exception:  # noqa: BLE001 - an unresolvable value (an older schema): keep the raw strings
            pass
    return cfg


def unreadable_files(run_dir: Path) -> list[tuple[str, str]]:
    """(file, reason) for each data file of the run that exists but cannot be opened:
    parquet files whose footer does not parse, a record.npz whose zip directory does not
    (a cheap check: nothing is decompressed)."""
    import pyarrow.parquet as pq

    run_dir = Path(run_dir)
    bad = []
    for f in sorted(run_dir.glob("*.parquet")):
        try:
            pq.read_metadata(f)
        except Exception as exc:  # ArrowInvalid, OSError
            bad.append((str(f), _reason(exc)))
    rec = run_dir / RECORD
    if rec.exists():
        try:
            with zipfile.ZipFile(rec) as z:
                z.namelist()
        except Exception as exc:  # BadZipFile, OSError
            bad.append((str(rec), _reason(exc)))
    return bad


def _reason(exc: Exception) -> str:
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}"[:200]


def check_record(run_dir: Path, record: dict[str, np.ndarray], n_steps: int) -> None:
    """record.npz agrees with steps.parquet and with itself (lengths, shapes, cycle steps)."""
    S = len(record["step_t"])
    if S != n_steps:
        raise RunFolderError(f"{run_dir}/{RECORD}: truncated log ({S} steps in record.npz, "
                             f"{n_steps} in steps.parquet)")
    C = len(record["cycle_step"])
    bad = [k for k in CYCLE_ARRAYS if len(record[k]) != C]
    if bad:
        raise RunFolderError(f"{run_dir}/{RECORD}: truncated log (cycle arrays {', '.join(bad)} "
                             f"do not have {C} cycles)")
    if C and (record["cycle_step"].max() >= S or np.any(np.diff(record["cycle_step"]) <= 0)):
        raise RunFolderError(f"{run_dir}/{RECORD}: cycle_step out of range or not increasing")
    shapes = _check_shapes(record)
    if shapes:
        raise RunFolderError(f"{run_dir}/{RECORD}: {shapes}")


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


def load(run_dir: str | Path, cycles_logged: bool | None = None) -> tuple[dict, pd.DataFrame, dict | None, dict | None]:
    """Read and check a finished run folder: (episode, steps, record or None, config or None).

    RunFolderError (one line) when it is not one: missing files (record.npz may be absent
    when the run's config says ``log.cycles: false``), unreadable or truncated files,
    missing columns or arrays, inconsistent shapes, or files of another run."""
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise RunFolderError(f"{run_dir}: no such folder")
    if not run_dir.is_dir():
        raise RunFolderError(f"{run_dir}: not a folder")
    present = {p.name for p in run_dir.iterdir()}
    missing = [n for n in (EPISODE, STEPS, RECORD) if n not in present]
    if EPISODE in missing and STEPS in missing:
        runs = sorted(p.parent for p in run_dir.glob(f"*/{EPISODE}"))
        hint = f"; it holds {len(runs)} run folders, e.g. {runs[0]}" if runs else ""
        raise RunFolderError(f"{run_dir}: not a run folder (no {EPISODE}, {STEPS}, {RECORD}){hint}")
    if EPISODE not in missing and STEPS in missing:
        failed = failed_error(run_dir)
        if failed:
            raise RunFolderError(f"{run_dir}: the run failed, nothing to replay ({failed})")
    try:
        config = read_config(run_dir)
    except RunFolderError:
        config = None  # the config only decorates the view
    if cycles_logged is None:
        log = (config or {}).get("log") if isinstance(config, dict) else None
        cycles_logged = bool(log.get("cycles", True)) if isinstance(log, dict) else True
    if not cycles_logged and RECORD in missing:
        missing.remove(RECORD)
    if missing:
        hint = f" (incomplete run: {EPISODE} is written last)" if EPISODE in missing else ""
        raise RunFolderError(f"{run_dir}: missing {', '.join(missing)}{hint}")
    episode = read_episode(run_dir)
    steps = read_steps(run_dir)
    lacking = [c for c in REQUIRED_STEP_COLUMNS if c not in steps.columns]
    if lacking:
        raise RunFolderError(f"{run_dir}/{STEPS}: missing columns {', '.join(lacking)}")
    if len(steps) == 0:
        raise RunFolderError(f"{run_dir}/{STEPS}: no steps")
    record = None
    if (run_dir / RECORD).exists():
        record = read_record(run_dir)
        check_record(run_dir, record, len(steps))
    check_run_id(run_dir, episode, steps, record)
    return episode, steps, record, config
