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
    assert "TD [s]" in res.stdout and "APR [%]" in res.stdout  # the metrics table, with units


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
                "+scenario.pedestrians=[{kind: crossing, start: [12.0, 3.0], waypoints: [[12.0, 3.0]], speed: 1.0}]"])
    ep = Episode(cfg)
    min_d = np.inf
    while not ep.done and ep.world.truth.robot_pose[0] < 16.0:
        ep.step()
        tr = ep.world.truth
        min_d = min(min_d, float(np.linalg.norm(tr.ped_pos[0] - tr.robot_pose[:2])))
    assert ep.world.truth.robot_pose[0] >= 16.0, "robot did not get past the pedestrian"
    assert min_d > cfg.world.robot.radius + cfg.world.ped_radius  # never touched it


def test_a_crashing_run_is_recorded_as_failed(tmp_path):
    """A run that crashes mid-episode (here: the world raises on its third step, injected
    in the ducct-run process) is recorded as failed with its traceback, exit status 1."""
    run = tmp_path / "run"
    code = ("import sys; from sim.world.world import World; step = World.step\n"
            "def boom(self, u):\n    if self._step_idx == 2: raise RuntimeError('injected crash')\n"
            "    return step(self, u)\n"
            "World.step = boom; from sim.harness.app import main; sys.argv = ['ducct-run'] + sys.argv[1:]; main()")
    res = subprocess.run([sys.executable, "-c", code, "scenario=c3p3", "episode.time_limit_s=1", f"hydra.run.dir={run}"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 1, res.stderr[-2000:]
    ep = json.loads((run / "episode.json").read_text())
    assert ep["outcome"] == "failed" and ep["success"] is False and "injected crash" in ep["error"]
    assert "RuntimeError: injected crash" in (run / "error.txt").read_text()


# A pedestrian standing 0.55 m ahead of the robot: its only waypoint is its start and it ignores the
# robot (no obstacle force; lightsfm's would push it away). The costmap marks it with a 0.6 m radius
# (lethal within 0.22 + 0.6 m of its centre, as the old 0.8 m zone): Nav2's own 0.47 m (0.22 + the
# 0.25 m body) leaves only a 2 cm band between "lethal" and the bodies touching (0.2 + 0.25 m), too
# thin for the detection noise.
BLOCKED = ["controller=vanilla", "scenario=empty", "localization=ground_truth", "log.cycles=false",
           "episode.time_limit_s=5", "controller.critics.costmap.obstacle_radius=0.6",
           "world.social_force.obstacle_factor=0",
           "+scenario.pedestrians=[{kind: crossing, start: [2.55, 3.0], waypoints: [[2.55, 3.0]], speed: 1.0}]"]


def test_all_rollouts_in_collision_stop_and_abort_after_the_failure_tolerance():
    # a standing pedestrian 0.55 m ahead of the robot (no contact: 0.2 + 0.25 m bodies), well inside
    # the 0.82 m lethal zone BLOCKED gives it even with the detection noise (std 0.05 m),
    # from the first rollout step on, so every rollout collides (Nav2's fail_flag); each
    # cycle resets + retries once (retry_attempt_limit 1), then brakes (from rest: zero).
    # FollowPath starts at t = 0 (the controller server's last valid command time); 0.3 s
    # tolerance at dt 0.05: the cycle at t = 0.35 s (the 8th) is past it: PatienceExceeded.
    # Without the tree's retries that ends the navigation (the retries are tested below).
    cfg = _cfg(BLOCKED + ["navigator.navigate_retries=0", "navigator.follow_path_retries=0"])
    ep = Episode(cfg)
    while not ep.done:
        ep.step()
    summary = ep.summary()
    assert summary["outcome"] == "aborted" and summary["success"] is False and summary["nav_result"] == "failed"
    assert summary["n_steps"] == 8 and summary["n_failed_cycles"] == 8 and summary["n_retries"] == 8
    assert summary["n_follow_path_patience_exceeded"] == 1 and summary["n_recoveries"] == 0
    assert all(r["failed"] and r["retries"] == 1 and r["v_cmd"] == 0.0 and r["nav_mode"] == "follow_path"
               for r in ep.rows)
    assert ep.rows[-1]["nav_events"] == "follow_path:failure(patience_exceeded);navigate:failure"
    # SF: sf sums every step's sf_step; sf_1hz only the 1 Hz ticks (t = 0.05 s only, in 0.4 s)
    sf_step = [r["sf_step"] for r in ep.rows]
    assert min(sf_step) > 0.0
    assert summary["sf"] == pytest.approx(sum(sf_step)) and summary["sf_1hz"] == pytest.approx(sf_step[0])


def test_the_navigator_retries_follow_path_then_recovers():
    """Nav2's tree: FollowPath's RecoveryNode(1) clears the local costmap and restarts it (its
    first cycle one step later, at t = 0.40 s: the tolerance runs from the restart at 0.35 s,
    so it fails again at 0.70 s); that fails the pipeline, and with navigate_retries 0 the
    navigation, 15 steps in. With bringup's 6 retries the RoundRobin's first recovery (clear
    both costmaps) runs at once, the tree replans and FollowPath starts a third time."""
    short = Episode(_cfg(BLOCKED + ["navigator.navigate_retries=0"]))
    while not short.done:
        short.step()
    s = short.summary()
    assert s["outcome"] == "aborted" and s["n_steps"] == 15 and s["n_follow_path_failures"] == 2
    assert [r["t"] for r in short.rows if "follow_path:failure" in r["nav_events"]] == pytest.approx([0.35, 0.70])
    ep = Episode(_cfg(BLOCKED + ["episode.time_limit_s=1.0"]))
    while not ep.done:
        ep.step()
    events = [r["nav_events"] for r in ep.rows]
    assert events[7] == "follow_path:failure(patience_exceeded);clear_local:success(context)"
    assert events[14] == ("follow_path:failure(patience_exceeded);clear_local:success(subtree);"
                          "clear_global:success(subtree);compute_path:success")
    summary = ep.summary()
    assert summary["outcome"] == "timeout" and summary["nav_result"] == "running" and summary["n_recoveries"] == 1


def test_progress_lines_for_a_pipe(capsys):
    """Without a terminal a single run prints a plain progress line every line_every_s
    simulated seconds on stderr (a log file sees the run advance)."""
    cfg = _cfg(["controller=vanilla", "scenario=empty", "localization=ground_truth", "log.cycles=false",
                "episode.time_limit_s=1.5"])
    run_episode(cfg, progress="lines", line_every_s=0.5)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("episode: t=")]
    # rows carry the cycle's start time: 0.5 and 1.0 s (the last cycle starts at 1.45 s)
    assert [ln.split()[1] for ln in lines] == ["t=0.5/1.5", "t=1.0/1.5"]
    assert all("m to go" in ln and "x real time" in ln for ln in lines)
