"""The paper's published numbers, shipped as reference data.

``table_baseline.csv`` is paper table tab:experiment_metrics (baseline comparison):
per scenario and controller, mean and std over successful runs of TD [s], AV [m/s],
CR [%], SF, and SR [%] over all runs. ``table_ablation.csv`` is the confidence-ablation
table (DUCCT-MPPI): per scenario, C_pred and C_loc (over | under), the same metrics plus
APR [%], Brier score and log loss. Both are copied verbatim from the paper's sources;
``ducct-report`` prints them beside the measured values.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from pathlib import Path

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
# The paper's scenarios (fig:scenarios): a run has the paper's setup only with one of these
# names AND its shipped layout (conf/scenario/<name>.yaml: pedestrians, jitter), so a user's
# own scenario (any name, any layout) never carries the paper's values.
PAPER_SCENARIOS = ("c3p3", "c6p6", "c9p9")
_SCENARIO_DIR = Path(__file__).resolve().parents[3] / "conf" / "scenario"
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


@lru_cache(maxsize=None)
def _paper_scenario(name: str) -> str | None:
    """The shipped layout of a paper scenario as canonical JSON (None for another name
    or when conf/ is not there)."""
    import dataclasses

    from sim.world.scenario import load_scenario

    path = _SCENARIO_DIR / f"{name}.yaml"
    if name not in PAPER_SCENARIOS or not path.is_file():
        return None
    return json.dumps(_numbers(dataclasses.asdict(load_scenario(path))), sort_keys=True)


def _numbers(v):
    """Ints as floats, recursively (a stored 1 equals the shipped 1.0)."""
    if isinstance(v, (list, tuple)):
        return [_numbers(x) for x in v]
    if isinstance(v, dict):
        return {k: _numbers(x) for k, x in v.items()}
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v


def scenario_diff(scenario) -> str:
    """"" when ``scenario`` (a stored config's ``scenario`` mapping) is a paper scenario
    with its shipped layout, else why not ("scenario.name=x4 (paper: c3p3 | c6p6 | c9p9)"
    or "scenario layout of c3p3 changed (paper: conf/scenario/c3p3.yaml)"). Keys the stored
    mapping lacks are not compared (as :data:`PAPER_SETUP`'s)."""
    if not isinstance(scenario, dict):
        return ""
    name = str(scenario.get("name"))
    if name not in PAPER_SCENARIOS:
        return f"scenario.name={name} (paper: {' | '.join(PAPER_SCENARIOS)})"
    ref = _paper_scenario(name)
    if ref is None:
        return ""
    ref = json.loads(ref)
    if any(_numbers(v) != ref[k] for k, v in scenario.items() if k in ref):
        return f"scenario layout of {name} changed (paper: conf/scenario/{name}.yaml)"
    return ""
