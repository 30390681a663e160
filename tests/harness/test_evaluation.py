"""The evaluation setting: one label for every controller, contacts, false arrival."""

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from ducct.messages import PoseBelief
from sim.harness import evaluation
from sim.harness.app import CONF_DIR
from sim.harness.episode import Episode
from sim.harness.evaluation import EvaluationConfig
from sim.harness.schema import register_configs, to_config

register_configs()
# one standing pedestrian ahead of the robot (start (5, 3)) on the centre line, ground-truth pose
BASE = ["controller=ducct", "scenario=empty", "localization=ground_truth", "log.cycles=false",
        "world.robot_start=[5.0,3.0,0.0]", "controller.mppi.K=64"]


def _cfg(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return to_config(compose(config_name="config", overrides=overrides))


def _ped_at(x):
    return f"+scenario.pedestrians=[{{kind: crossing, start: [{x}, 3.0], waypoints: [[{x}, 3.0]], phase_s: 1000.0}}]"


def test_hand_values():
    cfg = EvaluationConfig()
    assert cfg.l_combined == pytest.approx(0.8)
    assert evaluation.collision_label(0.79, cfg) and not evaluation.collision_label(0.8, cfg)
    assert evaluation.contact_flags({"wall"}) == {"wall_contact": True, "body_contact": False}
    assert evaluation.contact_flags({3}) == {"wall_contact": False, "body_contact": True}
    assert evaluation.contact_flags(set()) == {"wall_contact": False, "body_contact": False}
    # |(37.85, 3.1) - (38, 3)| = 0.180 <= 0.25; |(37.8, 3.2) - goal| = 0.283 > 0.25
    assert evaluation.believed_arrival([37.85, 3.1, 0.0], [38.0, 3.0], cfg)
    assert not evaluation.believed_arrival([37.8, 3.2, 0.0], [38.0, 3.0], cfg)
    assert evaluation.outcome(True, True, True) == "success"
    assert evaluation.outcome(False, True, True) == "false_arrival"
    assert evaluation.outcome(False, False, True) == "aborted"
    assert evaluation.outcome(False, False, False) == "timeout"
    s = evaluation.contact_summary(np.array([0, 1, 1, 0], bool), np.zeros(4, bool), 0.05)
    assert s == {"n_wall_contact_steps": 2, "wall_contact_s": pytest.approx(0.1), "wall_contact": True,
                 "n_body_contact_steps": 0, "body_contact_s": 0.0, "body_contact": False}
    with pytest.raises(ValueError, match="evaluation.l_person"):
        EvaluationConfig(l_person=0.0)


def test_a_controllers_risk_footprint_does_not_change_the_label():
    """The pedestrian's centre 0.6 m ahead: C_t = 1 under the evaluation's 0.3 + 0.5 m
    whatever footprint the controller plans with (0.2 + 0.2 = 0.4 m would say 0)."""
    labels = []
    for foot in (["controller.risk.l_robot=0.3", "controller.risk.l_person=0.5"],
                 ["controller.risk.l_robot=0.2", "controller.risk.l_person=0.2"]):
        ep = Episode(_cfg([*BASE, _ped_at(5.6), *foot, "calibration/online=aci_cdt"]))
        assert ep.l_combined == pytest.approx(0.8) and ep.online.l_combined == pytest.approx(0.8)
        rows = [ep.step() for _ in range(3)]
        assert all(0.5 < r["min_dist"] < 0.8 for r in rows)
        labels.append([r["c_t"] for r in rows])
    assert labels[0] == labels[1] == [True, True, True]
    # the evaluation setting does move it
    ep = Episode(_cfg([*BASE, _ped_at(5.6), "evaluation.l_person=0.2"]))
    assert [ep.step()["c_t"] for _ in range(3)] == [False, False, False]


def test_body_and_wall_contact_are_logged():
    # bodies 0.2 + 0.25 = 0.45 m: a pedestrian 0.44 m ahead overlaps the robot on the first step
    ep = Episode(_cfg([*BASE, _ped_at(5.44)]))
    row = ep.step()
    assert row["body_contact"] and not row["wall_contact"] and row["c_t"]
    # the robot body (0.2 m) 0.19 m from the wall y = 0 overlaps it
    ep = Episode(_cfg([*BASE, "world.robot_start=[5.0,0.19,0.0]"]))
    row = ep.step()
    assert row["wall_contact"] and not row["body_contact"]
    s = ep.summary()
    assert s["wall_contact"] and s["n_wall_contact_steps"] == 1 and s["wall_contact_s"] == pytest.approx(0.05)
    assert not s["body_contact"] and s["n_body_contact_steps"] == 0


def test_a_believed_arrival_outside_the_goal_region_ends_the_run_as_false_arrival():
    ep = Episode(_cfg(["controller=vanilla", "scenario=empty", "log.cycles=false"]))
    goal = ep.goal.copy()
    ep.belief = lambda frame=None: PoseBelief(np.array([goal[0] - 0.1, goal[1], 0.0]), np.eye(3) * 1e-4)
    ep.step()  # the truth is at x = 2, 36 m from the goal
    assert ep.done and ep.false_arrival and not ep.success
    s = ep.summary()
    assert s["outcome"] == "false_arrival" and not s["success"]
    # believed 0.3 m away (> 0.25): the navigator drives on
    ep = Episode(_cfg(["controller=vanilla", "scenario=empty", "log.cycles=false"]))
    ep.belief = lambda frame=None: PoseBelief(np.array([goal[0] - 0.3, goal[1], 0.0]), np.eye(3) * 1e-4)
    ep.step()
    assert not ep.done and ep.summary()["outcome"] == "timeout"
