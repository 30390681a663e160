"""The paper's published numbers, shipped as reference data.

``table_baseline.csv`` is paper table tab:experiment_metrics (baseline comparison):
per scenario and controller, mean and std over successful runs of TD [s], AV [m/s],
CR [%], SF, and SR [%] over all runs. ``table_ablation.csv`` is the confidence-ablation
table (DUCCT-MPPI): per scenario, C_pred and C_loc (over | under), the same metrics plus
APR [%], Brier score and log loss. Both are copied verbatim from the paper's sources;
``ducct-report`` prints them beside the measured values.
"""

from __future__ import annotations

from importlib import resources

import pandas as pd

# The setup behind the paper's numbers (paper §V-B: corridor 40 m x 6 m, start (2, 3),
# goal (38, 3) with a 2 m goal region, 150 s limit, MPPI K 400, T 40, dt 0.05 s,
# l_robot 0.3 m, l_person 0.5 m, sigma 0.95, the paper's risk model and footprint).
# ducct-report shows the paper's values only beside runs whose stored config matches.
PAPER_SETUP = {
    "world.corridor_length": 40.0,
    "world.corridor_width": 6.0,
    "world.robot_start": [2.0, 3.0, 0.0],
    "world.goal": [38.0, 3.0],
    "world.dt": 0.05,
    "episode.time_limit_s": 150.0,
    "episode.goal_radius": 2.0,
    "controller.mppi.K": 400,
    "controller.mppi.T": 40,
    "controller.mppi.dt": 0.05,
    "controller.risk.l_robot": 0.3,
    "controller.risk.l_person": 0.5,
    "controller.risk.sigma": 0.95,
    "controller.risk.model": "paper",
    "controller.risk.footprint": "paper",
}
BASELINE_CSV = "table_baseline.csv"
ABLATION_CSV = "table_ablation.csv"


def _read(name: str) -> pd.DataFrame:
    with resources.files(__name__).joinpath(name).open("r", encoding="utf-8") as fh:
        return pd.read_csv(fh)


def baseline() -> pd.DataFrame:
    """Columns: scenario, controller, {td,av,cr,sf}_{mean,std}, sr."""
    return _read(BASELINE_CSV)


def ablation() -> pd.DataFrame:
    """Columns: scenario, pred, loc, {td,av,cr,sf,apr,brier,ll}_{mean,std}, sr."""
    return _read(ABLATION_CSV)
