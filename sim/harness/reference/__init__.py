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
