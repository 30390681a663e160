"""The episode's record of controller cycles for the viewer (``record.npz``).

The run folder's files, their schema and their reading and writing belong to
:mod:`sim.harness.runfolder`; this module only accumulates what record.npz holds while
the episode runs. (write_json / write_parquet / RUN_ID_KEY / STEP_COLUMNS_DOC are
re-exported from there for older imports.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.harness import runfolder
from sim.harness.runfolder import RUN_ID_KEY, STEP_COLUMNS_DOC, write_atomic, write_json, write_parquet  # noqa: F401


class CycleLog:
    """Subsampled controller cycles plus the pedestrian truth, saved as record.npz
    (arrays and shapes: :data:`sim.harness.runfolder.RECORD_ARRAYS_DOC`).

    ``add_step`` every step; ``add_cycle`` every step too, keeping every ``every``-th
    cycle with ``n_rollouts`` of its K rollouts (:func:`runfolder.rollout_subset`)."""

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
        if self.critic_names is None:
            self.critic_names = list(record.critic_costs)
        row = {"cycle_step": step,
               **runfolder.cycle_arrays(record, tube, self.R, self.T, self.index, self.critic_names)}
        for k, v in row.items():
            self.cycles.setdefault(k, []).append(v)

    def arrays(self) -> dict[str, np.ndarray]:
        arrays = {k: np.stack(v) if v else np.zeros(0) for k, v in self.steps.items()}
        arrays.update({k: np.stack([np.asarray(x) for x in v]) for k, v in self.cycles.items()})
        arrays["ped_ids"] = self.ped_ids
        arrays["critic_names"] = np.array(self.critic_names or [], dtype=str)
        return arrays

    def save(self, path: Path, run_id: str | None = None) -> None:
        """Write the record to ``path`` (a run folder's is ``runfolder.RECORD``)."""
        runfolder.write_npz(path, self.arrays(), run_id)
