"""A synthetic but plausible run folder, written with the episode's own writers.

The robot drives along the corridor centre line; passing pedestrians walk towards it,
crossing ones cross it, one comes close enough for C_t = 1 events; rollouts fan out
around the nominal, some are rejected; the robot UT tube and the pedestrian
prediction tubes grow over the horizon. ``record.npz`` is written by
:class:`sim.harness.log.CycleLog` from real :class:`ducct.messages.CycleRecord` /
:class:`PredictionTube` objects, so names, shapes and dtypes are exactly the episode's.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from ducct.messages import CycleRecord, PredictionTube
from sim.harness.log import CycleLog, write_json, write_parquet

CRITICS = ("goal", "path_follow", "prefer_forward", "risk")


def _rollout(x0: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """(K, T) controls from pose x0 -> (K, T+1, 3) unicycle states."""
    K, T = v.shape
    out = np.zeros((K, T + 1, 3))
    out[:, 0] = x0
    for t in range(T):
        yaw = out[:, t, 2]
        out[:, t + 1, 0] = out[:, t, 0] + v[:, t] * np.cos(yaw) * dt
        out[:, t + 1, 1] = out[:, t, 1] + v[:, t] * np.sin(yaw) * dt
        out[:, t + 1, 2] = yaw + w[:, t] * dt
    return out


def write_synthetic_run(run_dir: str | Path, n_steps: int = 120, n_peds: int = 6, K: int = 64, R: int = 16,
                        T: int = 40, dt: float = 0.05, record_every: int = 2, seed: int = 0,
                        controller: str = "ducct", run_id: str | None = "synthetic-run-0") -> Path:
    """Write episode.json, steps.parquet, record.npz and .hydra/config.yaml into run_dir
    (each with ``run_id``, as the episode writes them; None: a run from before run ids)."""
    rng = np.random.default_rng(seed)
    run_dir = Path(run_dir)
    (run_dir / ".hydra").mkdir(parents=True, exist_ok=True)
    L, W, l_comb = 40.0, 6.0, 0.8

    ped_ids = np.arange(n_peds) + 1
    # Pedestrian k: start, velocity; ped 1 walks head-on down the centre line (close pass).
    starts = np.array([[8.0 + 3.0 * k, 1.0 + (k % 3) * 2.0] for k in range(n_peds)])
    vels = np.array([[-0.8, 0.0] if k % 2 == 0 else [0.0, 0.6 * (1 if k % 4 == 1 else -1)] for k in range(n_peds)])
    starts[0] = [7.5, 3.2]
    vels[0] = [-0.9, 0.0]

    log = CycleLog(record_every, R, ped_ids, T)
    pose = np.array([2.0, 3.0, 0.0])
    est_err = np.zeros(3)
    rows = []
    for s in range(n_steps):
        t = s * dt
        ped = starts + vels * t
        ped[:, 1] = np.clip(ped[:, 1], 0.3, W - 0.3)
        present = np.ones(n_peds, bool)
        if n_peds > 2:
            present[2] = s >= 10  # one pedestrian appears late (NaN before)
        # Localization: along-corridor drift grows, as in the featureless corridor.
        est_err += rng.normal(0.0, [0.004, 0.002, 0.002])
        var_x = 0.02 + 0.002 * s
        cov = np.diag([var_x, 0.01, 0.002])
        cov[0, 1] = cov[1, 0] = 0.002
        est = pose + est_err

        # Controls: K perturbed sequences around (0.8, small turn).
        v = np.clip(0.8 + rng.normal(0, 0.2, (K, T)), -0.3, 1.0)
        w = np.clip(0.1 * math.sin(0.05 * s) + rng.normal(0, 0.4, (K, T)), -1.8, 1.8)
        rolls = _rollout(est, v, w, dt)
        nominal = _rollout(est, np.full((1, T), 0.8), np.full((1, T), 0.1 * math.sin(0.05 * s)), dt)[0]
        cost = np.abs(rolls[:, -1, 1] - 3.0) + 0.1 * np.abs(rolls[:, -1, 0] - nominal[-1, 0])
        risk = np.zeros((K, T))
        for p in np.flatnonzero(present):
            d = np.linalg.norm(rolls[:, 1:, :2] - (ped[p] + vels[p] * dt * np.arange(1, T + 1)[:, None]), axis=-1)
            risk = 1.0 - (1.0 - risk) * (1.0 - np.exp(-0.5 * (d / 0.5) ** 2) * 0.06)
        rejected = (risk > 0.05).any(axis=1)
        all_rej = bool(rejected.all())
        if all_rej:
            rejected[np.argsort(risk.max(axis=1))[:10]] = False
        wts = np.exp(-(cost - cost.min()) / 0.25)
        wts[rejected] = 0.0
        wts /= wts.sum()
        p_exec = float((wts * risk[:, 0]).sum())

        # Robot UT tube along the nominal: covariance grows along the heading.
        tube_cov = np.repeat(cov[None], T + 1, axis=0)
        tube_cov[:, 0, 0] += 0.004 * np.arange(T + 1)
        tube_cov[:, 2, 2] += 0.001 * np.arange(T + 1)
        pres = np.flatnonzero(present)
        k_steps = np.arange(1, T + 1)[None, :, None]
        pmean = ped[pres][:, None, :] + vels[pres][:, None, :] * dt * k_steps
        pcov = np.zeros((len(pres), T, 2, 2))
        grow = 0.01 + 0.004 * np.arange(1, T + 1)
        pcov[..., 0, 0] = grow
        pcov[..., 1, 1] = grow * 0.7
        tube = PredictionTube(ped_ids[pres], torch.tensor(ped[pres], dtype=torch.float32),
                              torch.tensor(pmean, dtype=torch.float32), torch.tensor(pcov, dtype=torch.float32))
        costs = {name: torch.tensor(cost * (i + 1), dtype=torch.float32) for i, name in enumerate(CRITICS)}
        record = CycleRecord(
            rollouts=torch.tensor(rolls, dtype=torch.float32), weights=torch.tensor(wts, dtype=torch.float32),
            rejected=torch.tensor(rejected), critic_costs=costs, nominal=torch.tensor(nominal, dtype=torch.float32),
            u_star=torch.zeros(T, 2), risk=torch.tensor(risk, dtype=torch.float32) if controller != "vanilla" else None,
            robot_tube_mean=torch.tensor(nominal, dtype=torch.float32) if controller == "ducct" else None,
            robot_tube_cov=torch.tensor(tube_cov, dtype=torch.float32) if controller == "ducct" else None,
            p_exec=p_exec if controller != "vanilla" else float("nan"), all_rejected=all_rej,
            timings_ms={"cycle_ms": 20.0 + rng.random()},
        )
        ped_log = np.where(present[:, None], ped, np.nan)
        log.add_step(t, pose.copy(), est.copy(), cov.copy(), ped_ids[present], ped_log[present])
        log.add_cycle(s, record, tube)

        # Apply the command and log the row (pose after the step, as the episode does).
        u = (0.8, 0.1 * math.sin(0.05 * s))
        pose = pose + np.array([u[0] * math.cos(pose[2]) * dt, u[0] * math.sin(pose[2]) * dt, u[1] * dt])
        ped_next = starts + vels * (t + dt)
        dists = np.linalg.norm(ped_next[present] - pose[:2], axis=1)
        min_dist = float(dists.min())
        row = {"t": t, "x": pose[0], "y": pose[1], "yaw": pose[2], "v": u[0], "w": u[1],
               "x_est": est[0], "y_est": est[1], "yaw_est": est[2],
               "cov_xx": cov[0, 0], "cov_xy": cov[0, 1], "cov_xyaw": cov[0, 2], "cov_yy": cov[1, 1],
               "cov_yyaw": cov[1, 2], "cov_yawyaw": cov[2, 2], "v_cmd": u[0], "w_cmd": u[1],
               "p_hat": record.p_exec, "c_t": bool(min_dist < l_comb), "min_dist": min_dist,
               "n_detected": int(present.sum()), "n_rejected": int(rejected.sum()), "all_rejected": all_rej,
               "cycle_ms": 20.0}
        for name in CRITICS:
            row[f"cost_{name}"] = float((wts * costs[name].numpy()).sum())
        rows.append(row)

    steps = pd.DataFrame(rows)
    # the navigator: a spin from step 40 to 49, and two global plans (t = 0: the centre line;
    # t = 1.0 s: bent 0.5 m to the left around x = 20), as Episode.save writes them
    steps["nav_mode"] = np.where((steps.index >= 40) & (steps.index < 50), "spin", "follow_path")
    plan0 = np.stack((np.linspace(2.0, 38.0, 10), np.full(10, 3.0)), axis=1)
    plan1 = np.stack((np.linspace(2.0, 38.0, 7), 3.0 + 0.5 * (np.abs(np.linspace(-1, 1, 7)) < 0.5)), axis=1)
    np.savez_compressed(run_dir / "navigator.npz", plan_t=np.array([0.0, 1.0]), plan_len=np.array([10, 7]),
                        plan_xy=np.concatenate((plan0, plan1)).astype(np.float32))
    write_parquet(run_dir / "steps.parquet", steps, run_id)
    log.save(run_dir / "record.npz", run_id)
    (run_dir / ".hydra" / "config.yaml").write_text(
        "seed: 0\ndevice: cpu\n"
        f"controller:\n  name: {controller}\n  mppi:\n    K: {K}\n    T: {T}\n    dt: {dt}\n"
        "  risk:\n    l_robot: 0.3\n    l_person: 0.5\n"
        f"world:\n  corridor_length: {L}\n  corridor_width: {W}\n  robot_start: [2.0, 3.0, 0.0]\n"
        "  goal: [38.0, 3.0]\n"
        "scenario:\n  name: c9p9\n"
        f"log:\n  cycles: true\n  record_every: {record_every}\n  n_rollouts: {R}\n"
    )
    c = steps["c_t"].to_numpy()
    p = steps["p_hat"].to_numpy()
    write_json(run_dir / "episode.json", {
        "outcome": "timeout", "success": False, "n_steps": n_steps, "td_s": float("nan"),
        "av_mps": 0.8, "cr_pct": 100.0 * float(c.mean()), "sf": 12.5, "apr": float(np.nanmean(p)),
        "brier": float(np.nanmean((p - c) ** 2)), "log_loss": 0.1, "synthetic": True,
        **({} if run_id is None else {"run_id": run_id}),
    })
    return run_dir
