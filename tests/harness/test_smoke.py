"""experiment=smoke shows something (issue 31 §6): in its own scene each controller meets a
pedestrian (the closest centre distance well under the corridor's half-width), and Vanilla and
DUCCT drive differently, so the smoke report's rows differ."""

import pandas as pd
from hydra import compose, initialize_config_dir

from sim.harness.app import CONF_DIR
from sim.harness.episode import run_episode
from sim.harness.schema import register_configs, to_config

register_configs()
MEET_M = 1.5  # robot-pedestrian centre distance [m] that counts as meeting (l_combined is ~0.6 m)


def _smoke(controller: str, seed: int, out):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = to_config(compose(config_name="config", overrides=["experiment=smoke", f"controller={controller}",
                                                                 f"seed={seed}"]))
    summary = run_episode(cfg, out, progress=False)
    return summary, pd.read_parquet(out / "steps.parquet")


def test_each_smoke_controller_meets_a_pedestrian_and_they_differ(tmp_path):
    runs = {c: _smoke(c, 0, tmp_path / c) for c in ("vanilla", "ducct")}
    for c, (summary, steps) in runs.items():
        assert summary["outcome"] in ("success", "timeout"), (c, summary["outcome"])
        assert steps["min_dist"].min() < MEET_M, (c, steps["min_dist"].min())
        assert summary["sf"] > 0  # the social force of a close pedestrian: SF is not 0 as in an empty corridor
        assert summary["td_s"] <= 30.0  # the preset's time limit: the whole sweep stays near a minute
    (sv, stv), (sd, std) = runs["vanilla"], runs["ducct"]
    assert stv["p_hat"].isna().all() and std["p_hat"].notna().all()  # only DUCCT has a P̂_t to score
    assert abs(stv["min_dist"].min() - std["min_dist"].min()) > 0.05 or abs(sv["sf"] - sd["sf"]) > 1.0
