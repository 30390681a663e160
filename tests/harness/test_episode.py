"""End to end: one short episode, reproducibility, the run folder, crash recording."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from sim.harness.app import CONF_DIR
from sim.harness.episode import Episode, run_episode
from sim.harness.schema import register_configs, to_config

register_configs()
EXE = Path(sys.executable).with_name("ducct-run")


def _cfg(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return to_config(compose(config_name="config", overrides=overrides))


def _steps_without_timing(path):
    df = pd.read_parquet(path)
    return df[[c for c in df.columns if not c.endswith("_ms")]]


def test_short_c3p3_episode_end_to_end_via_cli(tmp_path):
    run = tmp_path / "run"
    res = subprocess.run([str(EXE), "controller=ducct", "scenario=c3p3", "episode.time_limit_s=4",
                          f"hydra.run.dir={run}"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    ep = json.loads((run / "episode.json").read_text())
    for key in ("outcome", "success", "td_s", "av_mps", "cr_pct", "sf", "n_steps", "cycle_ms_median",
                "apr", "brier", "log_loss", "nees_loc_mean", "l2_loc", "nees_pred_mean", "l2_pred",
                "git_commit", "package_version"):
        assert key in ep
    assert ep["outcome"] == "timeout" and ep["n_steps"] == 80
    steps = pd.read_parquet(run / "steps.parquet")
    assert len(steps) == 80 and steps["x"].iloc[-1] > 2.5  # it drove forward
    assert np.isfinite(steps["p_hat"]).all() and set(steps["c_t"].unique()) <= {False, True}
    assert (run / ".hydra" / "config.yaml").exists() and (run / "record.npz").exists()
    assert (run / "nees.parquet").exists()
    assert "td_s" in res.stdout  # the metrics table


def test_same_config_and_seed_give_identical_steps(tmp_path):
    for name in ("a", "b"):
        run_episode(_cfg(["controller=ducct", "scenario=c3p3", "episode.time_limit_s=2.5", "seed=3"]),
                    tmp_path / name)
    a, b = (_steps_without_timing(tmp_path / n / "steps.parquet") for n in ("a", "b"))
    pd.testing.assert_frame_equal(a, b)
    run_episode(_cfg(["controller=ducct", "scenario=c3p3", "episode.time_limit_s=2.5", "seed=4"]), tmp_path / "c")
    c = _steps_without_timing(tmp_path / "c" / "steps.parquet")
    assert not a.equals(c)


def test_empty_corridor_reaches_the_goal():
    # a 14 m route (goal at x = 16) keeps the test short; the full 36 m one is the default episode
    ep = Episode(_cfg(["controller=vanilla", "scenario=empty", "localization=ground_truth", "log.cycles=false",
                       "world.goal=[16.0,3.0]", "episode.time_limit_s=30"]))
    while not ep.done:
        ep.step()
    assert ep.success and ep.world.truth.t < 20.0
    assert abs(ep.world.truth.robot_pose[1] - 3.0) < 0.2  # on the centre line


def test_static_pedestrian_on_centre_line_is_passed_without_contact():
    cfg = _cfg(["controller=vanilla", "scenario=empty", "localization=ground_truth", "log.cycles=false",
                "episode.time_limit_s=40",
                "+scenario.pedestrians=[{kind: crossing, start: [12.0, 3.0], waypoints: [[12.0, 3.0]], speed: 0.0}]"])
    ep = Episode(cfg)
    min_d = np.inf
    while not ep.done and ep.world.truth.robot_pose[0] < 16.0:
        ep.step()
        tr = ep.world.truth
        min_d = min(min_d, float(np.linalg.norm(tr.ped_pos[0] - tr.robot_pose[:2])))
    assert ep.world.truth.robot_pose[0] >= 16.0, "robot did not get past the pedestrian"
    assert min_d > cfg.world.robot.radius + cfg.world.ped_radius  # never touched it


def test_a_crashing_run_is_recorded_as_failed(tmp_path, monkeypatch):
    run = tmp_path / "run"
    # a bad device is refused before the run now (tests/reliability), so crash inside the loop
    crash = ("import sim.harness.episode as e; e.Episode.step = lambda self: 1 / 0; "
             "from sim.harness.app import main; main()")
    res = subprocess.run([sys.executable, "-c", crash, "scenario=c3p3", "episode.time_limit_s=1",
                          f"hydra.run.dir={run}"], capture_output=True, text=True, timeout=300)
    assert res.returncode != 0
    ep = json.loads((run / "episode.json").read_text())
    assert ep["outcome"] == "failed" and ep["success"] is False and ep["error"]
    assert (run / "error.txt").exists()
