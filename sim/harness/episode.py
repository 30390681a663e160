"""The closed loop (docs/design.md §3): world -> sensors -> estimation -> controller -> world.

``run_episode`` is the only place where the truth (``sim``) and the autonomy stack
(``ducct``) meet; the stack sees sensor messages only (ground-truth localization is the
one deliberate exception, and it is chosen by config). The stack's components are built
by ``sim.harness.stack.build_stack`` from the config's ``_target_``s; the run folder is
written through ``sim.harness.runfolder``.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
import torch

from ducct.estimation.consistency import ConsistencyAccumulator
from ducct.guard import StackGuard
from ducct.messages import PlannerInput, PoseBelief
from ducct.tensors import float32_tensor
from sim.harness import evaluation, metrics, runfolder
from sim.harness.log import CycleLog
from sim.harness.runfolder import HORIZON_STEPS, horizon_labels  # noqa: F401  (their home is the run folder's)
from sim.harness.schema import Config
from sim.harness.stack import Stack, build_stack, corridor_path  # noqa: F401
from sim.world.social_force import social_force_on_agents
from sim.world.world import World

StepCallback = Callable[[dict], None]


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
        self.goal = np.asarray(cfg.world.goal, float)[:2]
        # the components, from the config's _target_s (online: issue 14's tube ACI + CDT, or None);
        # the navigator wraps the controller: its first plan replaces the controller's placeholder path
        self.stack: Stack = build_stack(cfg, self.world, self.device, np.random.default_rng(seeds[1]), gen)
        self.localizer, self.tracker, self.predictor = self.stack.localizer, self.stack.tracker, self.stack.predictor
        self.controller, self.online = self.stack.controller, self.stack.online
        self.navigator = self.stack.navigator
        self.consistency = ConsistencyAccumulator(cfg.prediction.T, cfg.prediction.dt)
        self.guard = StackGuard(cfg.prediction.T, cfg.prediction.dt, cfg.prediction.max_speed)
        self.l_combined = cfg.evaluation.l_combined  # the label: the evaluation's, not the controller's footprint
        self.rows: list[dict] = []
        self.cycles = CycleLog(cfg.log.record_every, cfg.log.n_rollouts, truth.ped_ids, cfg.controller.mppi.T) \
            if cfg.log.cycles else None
        self.sf_samples: list[float] = []
        self.next_sf_t = 0.0
        self.success = False
        self.false_arrival = False  # believed arrived, truly outside the goal region (evaluation.py)
        self.aborted = False  # the navigator's behaviour tree failed (its recoveries spent)
        self.done = False
        self.step_index = 0

    def belief(self, frame=None) -> PoseBelief:
        frame = self.frame if frame is None else frame
        return self.localizer.update(frame.odometry, frame.scan)

    def step(self) -> dict:
        """Advance one control cycle; returns the logged row (plus the cycle record)."""
        cfg, world = self.cfg, self.world
        truth_now = world.truth
        t_est = time.perf_counter()
        self.guard.reset_counts()  # every message the stack consumes passes the guard (ducct/guard.py)
        frame = self.guard.frame(self.frame)
        belief = self.guard.belief(self.belief(frame))
        t_loc = time.perf_counter()
        self.tracker.update(frame.detections)
        online_ms = 0.0
        if self.online is not None:
            t_on = time.perf_counter()
            self.online.before_prediction(self.tracker, frame.detections, belief)
            self.predictor.set_cov_scale(self.online.scales)
            if self.online.threshold is not None:
                self.controller.set_risk_threshold(self.online.threshold)
            online_ms = (time.perf_counter() - t_on) * 1e3
        tube = self.guard.tube(self.predictor.predict(self.tracker))
        if self.online is not None:
            t_on = time.perf_counter()
            self.online.after_prediction(self.tracker.t if self.tracker.t is not None else truth_now.t, tube)
            online_ms += (time.perf_counter() - t_on) * 1e3
        t_pred = time.perf_counter()
        self.consistency.add(truth_now, belief, tube)
        det = frame.detections
        obstacles = float32_tensor(np.reshape(det.positions, (-1, 2)), self.device)
        inp = PlannerInput(belief, obstacles, tube if cfg.controller.use_risk else None)
        nav = self.navigator
        t_nav = time.perf_counter()
        u = nav.tick(frame.odometry.t, belief, frame, inp)
        nav_ms = (time.perf_counter() - t_nav) * 1e3 - nav.controller_ms  # the navigator's own time
        record, ctrl_ms = nav.record, nav.controller_ms
        if record is None:  # a recovery (or the end) commanded: the controller runs for the log only
            t_ctrl = time.perf_counter()
            _, record = self.controller.step(inp)
            ctrl_ms = (time.perf_counter() - t_ctrl) * 1e3
        self.frame = world.step(u)
        truth = world.truth

        dists = np.linalg.norm(truth.ped_pos - truth.robot_pose[:2], axis=1) if len(truth.ped_ids) else np.zeros(0)
        min_dist = float(dists.min()) if len(dists) else math.inf
        # SF (HuNavSim evaluator): sum over pedestrians of |F_soc(robot -> ped)|, every step;
        # episode.json's sf sums it at the 20 Hz step rate, sf_1hz at the sf_sample_hz ticks
        vel = truth.robot_twist[0] * np.array([math.cos(truth.robot_pose[2]), math.sin(truth.robot_pose[2])])
        sf_step = float(social_force_on_agents(truth.robot_pose[:2], vel, truth.ped_pos, truth.ped_vel,
                                               evaluator_atan2_swap=cfg.episode.sf_atan2_swap).sum()) \
            if len(dists) else 0.0
        if truth.t + 1e-9 >= self.next_sf_t:
            self.next_sf_t += 1.0 / cfg.episode.sf_sample_hz
            self.sf_samples.append(sf_step)
        cov = np.asarray(belief.cov)
        row = {
            "t": truth_now.t,
            "x": truth.robot_pose[0], "y": truth.robot_pose[1], "yaw": truth.robot_pose[2],
            "v": truth.robot_twist[0], "w": truth.robot_twist[1],
            "x_est": belief.mean[0], "y_est": belief.mean[1], "yaw_est": belief.mean[2],
            "cov_xx": cov[0, 0], "cov_xy": cov[0, 1], "cov_xyaw": cov[0, 2],
            "cov_yy": cov[1, 1], "cov_yyaw": cov[1, 2], "cov_yawyaw": cov[2, 2],
            "v_cmd": u[0], "w_cmd": u[1],
            "p_hat": record.p_exec, "c_t": evaluation.collision_label(min_dist, cfg.evaluation), "min_dist": min_dist,
            **evaluation.contact_flags(world.robot_contacts),
            "n_detected": len(det.ids), "n_rejected": int(record.rejected.sum()),
            "all_rejected": record.all_rejected, "failed": record.failed, "retries": record.retries,
            "n_nonfinite_inputs": self.guard.n_flagged, "n_nonfinite_rollouts": record.n_nonfinite_rollouts,
            "n_warm_start_resets": int(record.warm_start_reset), "sf_step": sf_step,
            # the navigator: who commanded, this step's finished BT actions ("kind:outcome(reason)"; ...)
            "nav_mode": nav.mode, "nav_events": ";".join(nav.step_events), "nav_ms": nav_ms,
            "nav_plan_ms": nav.plan_ms, "nav_costmap_ms": nav.costmap_ms,
        }
        # weighted per-horizon executed risk (NaN without risk or beyond T) and critic costs:
        # one (rows, K) product summed along K (each row's sum is bitwise the 1-D sum's)
        hs = [h for h in HORIZON_STEPS if record.risk is not None and h <= record.risk.shape[1] and not record.failed]
        per_rollout = torch.stack(list(record.critic_costs.values())) if record.critic_costs \
            else record.weights.new_zeros((0, record.weights.shape[0]))  # (C, K); C = 0: a controller without critics
        if hs:
            cols = torch.tensor([h - 1 for h in hs], device=per_rollout.device)
            per_rollout = torch.cat((record.risk.T.index_select(0, cols), per_rollout))  # (len(hs) + C, K)
        sums = iter((record.weights[None, :] * per_rollout).sum(1).tolist())
        for h in HORIZON_STEPS:
            row[f"p_hat_h{h}"] = next(sums) if h in hs else math.nan
        for name in record.critic_costs:
            row[f"cost_{name}"] = next(sums)
        row.update(record.timings_ms)
        row.setdefault("cycle_ms", ctrl_ms)  # a controller that does not time itself
        row["localization_ms"] = (t_loc - t_est) * 1e3
        row["prediction_ms"] = (t_pred - t_loc) * 1e3
        if self.online is not None:
            row.update(self.online.row())
            row["online_ms"] = online_ms
        self.rows.append(row)
        if self.cycles is not None:
            self.cycles.add_step(truth_now.t, truth_now.robot_pose, belief.mean, cov, truth_now.ped_ids,
                                 truth_now.ped_pos)
            self.cycles.add_cycle(self.step_index, record, tube)
        self.step_index += 1
        self.success = bool(np.linalg.norm(truth.robot_pose[:2] - self.goal) < cfg.episode.goal_radius)
        self.aborted = nav.result == "failed"
        self.false_arrival = not self.success and evaluation.believed_arrival(belief.mean, self.goal, cfg.evaluation)
        self.done = self.success or self.false_arrival or self.aborted or truth.t >= cfg.episode.time_limit_s - 1e-9
        self.last_record, self.last_tube = record, tube
        return row

    def summary(self) -> dict:
        """episode.json's content (without provenance)."""
        cfg, steps = self.cfg, pd.DataFrame(self.rows)
        t_end = float(self.world.truth.t)
        out = {
            "outcome": evaluation.outcome(self.success, self.false_arrival, self.aborted),
            "success": self.success,
            "n_steps": len(steps),
            **metrics.travel_metrics(steps["t"].to_numpy(), steps["v"].to_numpy(), self.success, t_end),
            "cr_pct": metrics.collision_rate(steps["min_dist"].to_numpy(), self.l_combined),
            **evaluation.contact_summary(steps["wall_contact"].to_numpy(), steps["body_contact"].to_numpy(),
                                         cfg.world.dt),
            **metrics.motion_metrics(*(steps[c].to_numpy() for c in ("x", "y", "yaw", "v", "w")), self.goal,
                                     cfg.world.dt),
            "sf": float(steps["sf_step"].sum()),
            "sf_1hz": float(np.sum(self.sf_samples)),
            **metrics.calibration_scores(steps["p_hat"].to_numpy(), steps["c_t"].to_numpy()),
            "cycle_ms_median": float(steps["cycle_ms"].median()),
            "cycle_ms_p95": float(steps["cycle_ms"].quantile(0.95)),
            "localization_ms_median": float(steps["localization_ms"].median()),
            "prediction_ms_median": float(steps["prediction_ms"].median()),
            "n_all_rejected": int(steps["all_rejected"].sum()),
            "n_failed_cycles": int((steps["failed"] & (steps["nav_mode"] == "follow_path")).sum()),
            "n_retries": int(steps["retries"].where(steps["nav_mode"] == "follow_path", 0).sum()),
            **self.navigator.summary(),
            "nav_ms_median": float(steps["nav_ms"].median()),
            "nav_ms_p95": float(steps["nav_ms"].quantile(0.95)),
            "nav_plan_ms_median": float(steps.loc[steps["nav_plan_ms"] > 0, "nav_plan_ms"].median()),
            **{k: int(steps[k].sum()) for k in ("n_nonfinite_inputs", "n_nonfinite_rollouts", "n_warm_start_resets")},
            "nonfinite_inputs_by_channel": dict(self.guard.totals),
        }
        out.update(self.consistency.summary())
        if self.online is not None:
            out.update(self.online.summary())
            out["online_ms_median"] = float(steps["online_ms"].median())
            out["online_ms_p95"] = float(steps["online_ms"].quantile(0.95))
        return out

    def save(self, extra: dict | None = None) -> dict:
        # in each file, so the viewer can check they belong together (runfolder.run_id)
        run_id = runfolder.run_id(self.cfg)
        if self.out_dir is not None:  # the logs first: they survive a failing summary
            self.out_dir.mkdir(parents=True, exist_ok=True)
            runfolder.write_steps(self.out_dir, self.rows, run_id)
            runfolder.write_nees(self.out_dir, self.consistency.samples())
            if self.cycles is not None:
                runfolder.write_record(self.out_dir, self.cycles.arrays(), run_id)
            runfolder.write_navigator(self.out_dir, self.navigator.plan_log())  # the global plans
        summary = self.summary()
        if extra:
            summary.update(extra)
        summary["run_id"] = run_id
        if self.out_dir is not None:
            runfolder.write_episode(self.out_dir, summary)  # last: marks the run complete
        return summary


def run_episode(cfg: Config, out_dir: Path | None = None, on_step: StepCallback | None = None,
                progress: bool | str = False, extra: dict | None = None, line_every_s: float = 10.0) -> dict:
    """Run one episode to success or the time limit; write the run folder; return the summary.

    progress: False; True / "bar" (a rich progress bar, for a terminal); "lines" (one plain
    line on stderr every ``line_every_s`` simulated seconds, for a log file or a pipe)."""
    ep = Episode(cfg, out_dir)
    bar = None
    mode = "bar" if progress is True else progress or None
    if mode == "bar":
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
        bar = Progress(TextColumn("episode"), BarColumn(), TextColumn("{task.fields[status]}"),
                       TimeRemainingColumn(), transient=True)
        task = bar.add_task("ep", total=cfg.episode.time_limit_s, status="")
        bar.start()
    next_line, t_wall = line_every_s, time.perf_counter()
    try:
        while not ep.done:
            row = ep.step()
            if on_step is not None:
                on_step({"row": row, "episode": ep})
            gx = ep.goal[0] - row["x"]
            if bar is not None and ep.step_index % 10 == 0:
                bar.update(task, completed=row["t"], status=f"t={row['t']:.1f}s  {gx:.1f} m to go")
            if mode == "lines" and row["t"] + 1e-9 >= next_line:
                next_line += line_every_s
                wall = time.perf_counter() - t_wall
                print(f"episode: t={row['t']:.1f}/{cfg.episode.time_limit_s:g} s simulated, {gx:.1f} m to go, "
                      f"{wall:.0f} s wall ({row['t'] / max(wall, 1e-9):.1f}x real time)", file=sys.stderr, flush=True)
    finally:
        if bar is not None:
            bar.stop()
    return ep.save(extra)
