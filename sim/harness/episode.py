"""The closed loop of DESIGN.md §3: world -> sensors -> estimation -> controller -> world.

``run_episode`` is the only place where the truth (``sim``) and the autonomy stack
(``ducct``) meet; the stack sees sensor messages only (ground-truth localization is the
one deliberate exception, and it is chosen by config).
"""

from __future__ import annotations

import math
import time
import uuid
from dataclasses import asdict
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
import torch

from ducct.estimation.consistency import ConsistencyAccumulator
from ducct.estimation.localization import AmclLocalizer
from ducct.estimation.prediction import GoalDirectedPredictor
from ducct.estimation.tracking import PedestrianTracker
from ducct.messages import PlannerInput, PoseBelief
from ducct.planning.controller import Controller
from sim.harness import metrics
from sim.harness.log import CycleLog, write_json, write_parquet
from sim.harness.schema import Config
from sim.world.social_force import social_force_on_agents
from sim.world.world import World

# Per-horizon calibration (issue 7): p_hat_h{h} = sum_k w_k P_hat_{k,h}, the cycle's
# weighted risk h steps ahead (h = 1 is p_hat); its label c_t_h{h} (collision h steps
# after the cycle's start) is c_t shifted by h - 1 rows, added when the episode is saved.
HORIZON_STEPS = (1, 2, 5, 10, 20, 40)

StepCallback = Callable[[dict], None]


def corridor_path(start, goal, n: int = 2) -> np.ndarray:
    """The global plan: the straight centre line from start to goal, (n, 2)."""
    return np.linspace(np.asarray(start[:2], float), np.asarray(goal[:2], float), n)


class Episode:
    """One closed-loop episode, steppable (the live viewer steps it) or run to the end."""

    def __init__(self, cfg: Config, out_dir: Path | None = None):
        self.cfg = cfg
        self.out_dir = None if out_dir is None else Path(out_dir)
        seeds = np.random.SeedSequence(cfg.seed).spawn(3)
        self.world = World(cfg.world, cfg.scenario, np.random.default_rng(seeds[0]))
        self.frame = self.world.reset()
        truth = self.world.truth
        self.device = torch.device(cfg.device)
        gen = torch.Generator(device=self.device).manual_seed(int(cfg.seed))
        start, goal = np.asarray(cfg.world.robot_start, float), np.asarray(cfg.world.goal, float)
        self.goal = goal[:2]
        if cfg.localization.kind == "amcl":
            self.localizer = AmclLocalizer(cfg.localization.amcl, cfg.calibration.localization, self.world.map,
                                           truth.robot_pose.copy(), np.random.default_rng(seeds[1]))
        else:
            self.localizer = None
        self.tracker = PedestrianTracker(cfg.tracking)
        self.predictor = GoalDirectedPredictor(cfg.prediction, cfg.calibration.prediction, self.world.priors,
                                               device=self.device)
        self.controller = Controller(cfg.controller, self.world.map, goal, corridor_path(start, goal),
                                     device=self.device, generator=gen)
        self.consistency = ConsistencyAccumulator(cfg.prediction.T)
        self.l_combined = cfg.controller.risk.l_robot + cfg.controller.risk.l_person
        self.rows: list[dict] = []
        self.cycles = CycleLog(cfg.log.record_every, cfg.log.n_rollouts, truth.ped_ids, cfg.controller.mppi.T) \
            if cfg.log.cycles else None
        self.sf_samples: list[float] = []
        self.next_sf_t = 0.0
        self.success = False
        self.done = False
        self.step_index = 0

    def belief(self) -> PoseBelief:
        if self.localizer is None:
            return PoseBelief(self.world.truth.robot_pose.copy(), np.zeros((3, 3)))
        return self.localizer.update(self.frame.odometry, self.frame.scan)

    def step(self) -> dict:
        """Advance one control cycle; returns the logged row (plus the cycle record)."""
        cfg, world = self.cfg, self.world
        truth_now = world.truth
        t_est = time.perf_counter()
        belief = self.belief()
        t_loc = time.perf_counter()
        self.tracker.update(self.frame.detections)
        tube = self.predictor.predict(self.tracker)
        t_pred = time.perf_counter()
        self.consistency.add(truth_now, belief, tube)
        det = self.frame.detections
        obstacles = torch.as_tensor(np.asarray(det.positions, np.float32).reshape(-1, 2), device=self.device)
        u, record = self.controller.step(PlannerInput(belief, obstacles, tube if cfg.controller.use_risk else None))
        self.frame = world.step(u)
        truth = world.truth

        dists = np.linalg.norm(truth.ped_pos - truth.robot_pose[:2], axis=1) if len(truth.ped_ids) else np.zeros(0)
        min_dist = float(dists.min()) if len(dists) else math.inf
        if truth.t + 1e-9 >= self.next_sf_t:
            self.next_sf_t += 1.0 / cfg.episode.sf_sample_hz
            vel = truth.robot_twist[0] * np.array([math.cos(truth.robot_pose[2]), math.sin(truth.robot_pose[2])])
            self.sf_samples.append(float(social_force_on_agents(truth.robot_pose[:2], vel, truth.ped_pos,
                                                                truth.ped_vel).sum()) if len(dists) else 0.0)
        cov = np.asarray(belief.cov)
        row = {
            "t": truth_now.t,
            "x": truth.robot_pose[0], "y": truth.robot_pose[1], "yaw": truth.robot_pose[2],
            "v": truth.robot_twist[0], "w": truth.robot_twist[1],
            "x_est": belief.mean[0], "y_est": belief.mean[1], "yaw_est": belief.mean[2],
            "cov_xx": cov[0, 0], "cov_xy": cov[0, 1], "cov_xyaw": cov[0, 2],
            "cov_yy": cov[1, 1], "cov_yyaw": cov[1, 2], "cov_yawyaw": cov[2, 2],
            "v_cmd": u[0], "w_cmd": u[1],
            "p_hat": record.p_exec, "c_t": bool(min_dist < self.l_combined), "min_dist": min_dist,
            "n_detected": len(det.ids), "n_rejected": int(record.rejected.sum()),
            "all_rejected": record.all_rejected,
        }
        for h in HORIZON_STEPS:  # per-horizon executed risk (NaN without risk or beyond T)
            ok = record.risk is not None and h <= record.risk.shape[1]
            row[f"p_hat_h{h}"] = float((record.weights * record.risk[:, h - 1]).sum()) if ok else math.nan
        w = record.weights
        for name, c in record.critic_costs.items():
            row[f"cost_{name}"] = float((w * c).sum())
        row.update(record.timings_ms)
        row["localization_ms"] = (t_loc - t_est) * 1e3
        row["prediction_ms"] = (t_pred - t_loc) * 1e3
        self.rows.append(row)
        if self.cycles is not None:
            self.cycles.add_step(truth_now.t, truth_now.robot_pose, belief.mean, cov, truth_now.ped_ids,
                                 truth_now.ped_pos)
            self.cycles.add_cycle(self.step_index, record, tube)
        self.step_index += 1
        self.success = bool(np.linalg.norm(truth.robot_pose[:2] - self.goal) < cfg.episode.goal_radius)
        self.done = self.success or truth.t >= cfg.episode.time_limit_s - 1e-9
        self.last_record, self.last_tube = record, tube
        return row

    def summary(self) -> dict:
        """episode.json's content (without provenance)."""
        steps = pd.DataFrame(self.rows)
        t_end = float(self.world.truth.t)
        out = {
            "outcome": "success" if self.success else "timeout",
            "success": self.success,
            "n_steps": len(steps),
            **metrics.travel_metrics(steps["t"].to_numpy(), steps["v"].to_numpy(), self.success, t_end),
            "cr_pct": metrics.collision_rate(steps["min_dist"].to_numpy(), self.l_combined),
            "sf": float(np.sum(self.sf_samples)),
            **metrics.calibration_scores(steps["p_hat"].to_numpy(), steps["c_t"].to_numpy()),
            "cycle_ms_median": float(steps["cycle_ms"].median()),
            "cycle_ms_p95": float(steps["cycle_ms"].quantile(0.95)),
            "localization_ms_median": float(steps["localization_ms"].median()),
            "prediction_ms_median": float(steps["prediction_ms"].median()),
            "n_all_rejected": int(steps["all_rejected"].sum()),
        }
        out.update(self.consistency.summary())
        return out

    def save(self, extra: dict | None = None) -> dict:
        summary = self.summary()
        if extra:
            summary.update(extra)
        summary["run_id"] = run_id = uuid.uuid4().hex  # in each file: the viewer checks they belong together
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            write_parquet(self.out_dir / "steps.parquet", horizon_labels(pd.DataFrame(self.rows)), run_id)
            self.consistency.save(self.out_dir)
            if self.cycles is not None:
                self.cycles.save(self.out_dir / "record.npz", run_id)
            write_json(self.out_dir / "episode.json", summary)  # last: marks the run complete
        return summary


def horizon_labels(steps: pd.DataFrame) -> pd.DataFrame:
    """Add c_t_h{h} (float: 1/0, NaN past the episode's end) next to each p_hat_h{h}:
    row t's label h steps ahead is c_t of row t + h - 1."""
    c = steps["c_t"].astype(float) if "c_t" in steps else None
    for h in HORIZON_STEPS:
        if c is not None and f"p_hat_h{h}" in steps:
            steps[f"c_t_h{h}"] = c.shift(-(h - 1))
    return steps


def run_episode(cfg: Config, out_dir: Path | None = None, on_step: StepCallback | None = None,
                progress: bool = False, extra: dict | None = None) -> dict:
    """Run one episode to success or the time limit; write the run folder; return the summary."""
    ep = Episode(cfg, out_dir)
    bar = None
    if progress:
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
        bar = Progress(TextColumn("episode"), BarColumn(), TextColumn("{task.fields[status]}"),
                       TimeRemainingColumn(), transient=True)
        task = bar.add_task("ep", total=cfg.episode.time_limit_s, status="")
        bar.start()
    try:
        while not ep.done:
            row = ep.step()
            if on_step is not None:
                on_step({"row": row, "episode": ep})
            if bar is not None and ep.step_index % 10 == 0:
                gx = ep.goal[0] - row["x"]
                bar.update(task, completed=row["t"], status=f"t={row['t']:.1f}s  {gx:.1f} m to go")
    finally:
        if bar is not None:
            bar.stop()
    return ep.save(extra)
