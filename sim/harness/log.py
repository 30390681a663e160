"""The run folder: what an episode writes, atomically.

Files (DESIGN.md §8):
- ``episode.json``: outcome and every metric; written last, via a temporary file and
  ``os.replace``, so a run folder with an episode.json is a complete run.
- ``steps.parquet``: one row per control step (columns documented in
  :data:`STEP_COLUMNS_DOC`); timing columns end in ``_ms``.
- ``record.npz``: what the viewer replays (see :class:`CycleLog`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

STEP_COLUMNS_DOC = """
t                       time at the start of the step [s]
x, y, yaw               true robot pose after the step (map frame)
v, w                    true robot twist after the step
x_est, y_est, yaw_est   localization mean used by the planner this step
cov_xx, cov_xy, cov_xyaw, cov_yy, cov_yyaw, cov_yawyaw  its covariance
v_cmd, w_cmd            the command u*_0 applied
p_hat                   executed-step risk eq:executed_step_risk (NaN for vanilla)
c_t                     label: true robot-pedestrian centre distance after the step < l_combined
                        (evaluation.l_robot + evaluation.l_person, the same for every controller)
wall_contact, body_contact  the robot body touched a wall / a pedestrian's body during the step
                        (pymunk contacts; sim/harness/evaluation.py)
p_hat_h{h}, c_t_h{h}     the same at horizon step h in episode.HORIZON_STEPS (1, 2, 5, 10, 20, 40):
                        sum_k w_k P_hat_{k,h} of this cycle and the label h steps later (NaN where
                        there is no risk or the episode ended first)
min_dist                that distance [m] (inf with no pedestrians)
n_detected              pedestrians detected this step
n_rejected, all_rejected  rollouts rejected by the chance constraint; the fallback flag
failed, retries         every rollout in the costmap's lethal zone after `retries` resets
                        (Nav2's fail_flag / retry_attempt_limit): the command was a braking step
sf_step                 social force sum_peds |F_soc(robot -> ped)| after the step (HuNavSim evaluator)
cost_<critic>           MPPI-weighted mean cost of each critic, sum_k w_k S_k^critic
online_scale_h{h}, online_cov_h{h}  (calibration/online != none) the ACI tube scale s_h and the running
                        coverage of the re-detections at h in (1, 10, 40); online_threshold,
                        online_event (aci_cdt): the rejection threshold 1 - sigma and the observed
                        near-collision flag; online_ms the calibration's time this step
<stage>_ms              controller timings; cycle_ms is the whole controller cycle
"""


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


def write_json(path: Path, obj: dict) -> None:
    write_atomic(path, json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")


RUN_ID_KEY = "ducct_run_id"  # the run id in steps.parquet's schema metadata and record.npz


def write_parquet(path: Path, frame: pd.DataFrame, run_id: str | None = None) -> None:
    """Write atomically; ``run_id`` goes into the file's schema metadata (RUN_ID_KEY)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    if run_id is not None:
        frame = frame.copy()
        frame.attrs[RUN_ID_KEY] = run_id  # pandas stores attrs in the parquet schema metadata
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, path)


class CycleLog:
    """Subsampled controller cycles plus the pedestrian truth, saved as record.npz.

    Every step: ``step_t`` (S,), ``robot_pose`` (S, 3) true, ``est_pose`` (S, 3),
    ``est_cov`` (S, 3, 3), ``ped_ids`` (P,), ``ped_pos`` (S, P, 2) true (NaN when absent).
    Every ``every``-th cycle c (C of them): ``cycle_step`` (C,) step index;
    ``rollouts`` (C, R, T+1, 3) float16 — R of the K rollouts, evenly strided so
    rejected ones are represented; ``weights`` / ``rejected`` (C, R); ``risk`` (C, R, T)
    (NaN without risk); ``nominal`` (C, T+1, 3); ``robot_tube_mean`` (C, T+1, 3) and
    ``robot_tube_cov`` (C, T+1, 3, 3) (NaN without a tube); ``tube_ids`` (C, P) and
    ``tube_mean`` (C, P, T, 2), ``tube_cov`` (C, P, T, 2, 2) — the pedestrian prediction
    tubes the planner used, NaN-padded to the scenario's P pedestrians, from which the
    viewer recomputes the occupancy field; ``critic_names`` (n,), ``critic_costs``
    (C, n, R); ``p_exec`` (C,); ``all_rejected`` (C,).
    """

    def __init__(self, every: int, n_rollouts: int, ped_ids: np.ndarray, T: int):
        self.every, self.R, self.T = max(1, int(every)), int(n_rollouts), int(T)
        self.ped_ids = np.asarray(ped_ids, dtype=int)
        self.index = {int(p): i for i, p in enumerate(self.ped_ids)}
        self.steps: dict[str, list] = {k: [] for k in ("step_t", "robot_pose", "est_pose", "est_cov", "ped_pos")}
        self.cycles: dict[str, list] = {}
        self.critic_names: list[str] | None = None

    def add_step(self, t, robot_pose, est_pose, est_cov, ped_ids, ped_pos) -> None:
        pos = np.full((len(self.ped_ids), 2), np.nan)
        for pid, p in zip(ped_ids, ped_pos):
            pos[self.index[int(pid)]] = p
        for k, v in (("step_t", t), ("robot_pose", robot_pose), ("est_pose", est_pose),
                     ("est_cov", est_cov), ("ped_pos", pos)):
            self.steps[k].append(np.asarray(v, dtype=np.float64))

    def add_cycle(self, step: int, record, tube) -> None:
        if step % self.every:
            return
        K = record.weights.shape[0]
        idx = np.linspace(0, K - 1, min(self.R, K)).round().astype(int)
        if self.critic_names is None:
            self.critic_names = list(record.critic_costs)
        P, T = len(self.ped_ids), self.T
        tube_ids = np.full(P, -1)
        tube_mean = np.full((P, T, 2), np.nan, dtype=np.float32)
        tube_cov = np.full((P, T, 2, 2), np.nan, dtype=np.float32)
        if tube is not None:
            for j, pid in enumerate(tube.ids):
                i = self.index.get(int(pid))
                if i is not None:
                    tube_ids[i] = pid
                    tube_mean[i] = tube.mean[j].cpu().numpy()
                    tube_cov[i] = tube.cov[j].cpu().numpy()
        nan_T = np.full((len(idx), T), np.nan, dtype=np.float32)
        row = {
            "cycle_step": step,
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
            "critic_costs": np.stack([record.critic_costs[n][idx].numpy() for n in self.critic_names]).astype(np.float32),
            "p_exec": record.p_exec, "all_rejected": record.all_rejected,
        }
        for k, v in row.items():
            self.cycles.setdefault(k, []).append(v)

    def save(self, path: Path, run_id: str | None = None) -> None:
        arrays = {k: np.stack(v) if v else np.zeros(0) for k, v in self.steps.items()}
        if run_id is not None:
            arrays["run_id"] = np.array(run_id)
        arrays.update({k: np.stack([np.asarray(x) for x in v]) for k, v in self.cycles.items()})
        arrays["ped_ids"] = self.ped_ids
        arrays["critic_names"] = np.array(self.critic_names or [], dtype=str)
        path = Path(path)
        tmp = path.with_name(f".{path.stem}.tmp.npz")
        np.savez_compressed(tmp, **arrays)
        os.replace(tmp, path)
