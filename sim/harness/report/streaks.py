"""Streaks of all-rejected and failed cycles per run (``streaks.csv``), the material for
explaining every deadlock: how long the planner went without a feasible rollout, how near
the nearest pedestrian was then, what the robot did, and where the run ended.

Per complete run, from ``steps.parquet`` (columns ``t, x, y, v, min_dist, all_rejected,
failed``):

- ``n_all_rejected``, ``longest_all_rejected_s``, ``n_all_rejected_streaks_ge_1s``: cycles
  with every rollout rejected by the chance constraint, the longest run of consecutive
  ones (in s, cycles × dt) and how many such runs lasted at least 1 s;
- ``all_rejected_min_dist_median`` [m], ``all_rejected_v_mean`` [m/s]: the nearest true
  pedestrian and the robot's speed during those cycles (NaN without any);
- ``n_failed``, ``longest_failed_s``: Nav2's fail flag (every rollout in collision);
- ``y_at_first_failed`` [m], ``all_rejected_before_first_failed``: where the robot was at
  the first failed cycle and how many of the ``lookback_s`` before it were all-rejected
  (a robot the fallback drove into a wall's lethal zone shows y near a wall and a high
  count);
- ``x_end``, ``y_end`` [m]: the final position;
- ``reverse_s`` [s]: time driving backwards (v < metrics.REVERSE_V); ``reverse_no_rejection_share``:
  the share of those steps in which the chance constraint rejected no rollout (the soft
  costs, not the constraint, chose to reverse); ``reverse_min_dist_median`` [m]: the nearest
  true pedestrian then (NaN without reversing);
- from ``episode.json``, the navigator's outcome and counts (``NAV_COLUMNS``): replans,
  FollowPath failures by reason, the recoveries the behaviour tree ran (Spin / Wait /
  BackUp, and how many stopped on a collision ahead) and the time spent in them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from sim.harness import runfolder
from sim.harness.metrics import REVERSE_V

STEP_COLUMNS = ["t", "x", "y", "v", "min_dist", "all_rejected", "failed"]
OPTIONAL_STEP_COLUMNS = ["n_rejected"]  # read where the run has them
# the navigator's counts from episode.json (ducct/navigation/navigator.py: Navigator.summary)
NAV_COLUMNS = ("nav_result", "n_replans", "n_replan_failures", "n_follow_path_failures",
               "n_follow_path_patience_exceeded", "n_follow_path_failed_to_make_progress", "n_recoveries",
               "n_spin", "n_wait", "n_backup", "n_spin_collision_ahead", "n_backup_collision_ahead", "recovery_s")


def runs_of(mask: np.ndarray) -> np.ndarray:
    """Lengths of the runs of consecutive True in ``mask`` (1-D bool), in order."""
    m = np.concatenate(([False], np.asarray(mask, bool), [False]))
    edges = np.flatnonzero(m[1:] != m[:-1])  # starts and ends alternate
    return edges[1::2] - edges[::2]


def streak_stats(steps: pd.DataFrame, dt: float, lookback_s: float = 2.0) -> dict:
    """The module docstring's columns for one run's steps (rows in time order)."""
    ar = steps["all_rejected"].to_numpy(bool)
    fl = steps["failed"].to_numpy(bool)
    ar_runs, fl_runs = runs_of(ar), runs_of(fl)
    out = {
        "n_all_rejected": int(ar.sum()),
        "longest_all_rejected_s": float(ar_runs.max() * dt) if len(ar_runs) else 0.0,
        "n_all_rejected_streaks_ge_1s": int((ar_runs * dt >= 1.0 - 1e-9).sum()),
        "all_rejected_min_dist_median": float(steps.loc[ar, "min_dist"].median()) if ar.any() else np.nan,
        "all_rejected_v_mean": float(steps.loc[ar, "v"].mean()) if ar.any() else np.nan,
        "n_failed": int(fl.sum()),
        "longest_failed_s": float(fl_runs.max() * dt) if len(fl_runs) else 0.0,
        "y_at_first_failed": np.nan,
        "all_rejected_before_first_failed": np.nan,
        "x_end": float(steps["x"].iloc[-1]) if len(steps) else np.nan,
        "y_end": float(steps["y"].iloc[-1]) if len(steps) else np.nan,
    }
    rev = steps["v"].to_numpy(float) < REVERSE_V
    out["reverse_s"] = float(rev.sum() * dt)
    out["reverse_no_rejection_share"] = float((steps.loc[rev, "n_rejected"] == 0).mean()) \
        if rev.any() and "n_rejected" in steps else np.nan
    out["reverse_min_dist_median"] = float(steps.loc[rev, "min_dist"].median()) if rev.any() else np.nan
    if fl.any():
        i = int(np.flatnonzero(fl)[0])
        lo = max(0, i - int(round(lookback_s / dt)))
        out["y_at_first_failed"] = float(steps["y"].iloc[i])
        out["all_rejected_before_first_failed"] = int(ar[lo:i].sum())
    return out


def streak_table(summary: pd.DataFrame, corrupt: list | None = None) -> pd.DataFrame | None:
    """One row per complete run of ``summary`` (with a readable steps.parquet): its keys
    (scenario, controller, setups, seed, outcome, run_dir) and :func:`streak_stats`."""
    rows = []
    keys = [c for c in ("scenario", "controller", "loc_setup", "pred_setup", "online_setup", "seed", "outcome",
                        "td_s", *NAV_COLUMNS, "run_dir") if c in summary]
    for _, r in summary[summary["status"].isin(runfolder.COMPLETE)].iterrows():
        path = Path(r["run_dir"]) / runfolder.STEPS
        try:
            names = runfolder.step_columns(r["run_dir"])
            if not set(STEP_COLUMNS) <= set(names):
                continue
            cols = STEP_COLUMNS + [c for c in OPTIONAL_STEP_COLUMNS if c in names]
            steps = runfolder.read_steps(r["run_dir"], columns=cols)
        except Exception as exc:  # named in corrupt.txt by the caller; the run is left out here
            if corrupt is not None:
                corrupt.append((str(path), " ".join(f"{type(exc).__name__}: {exc}".split())[:200]))
            continue
        dt = float(np.median(np.diff(steps["t"].to_numpy()))) if len(steps) > 1 else np.nan
        rows.append({**{k: r[k] for k in keys}, **streak_stats(steps, dt)})
    return pd.DataFrame(rows) if rows else None
