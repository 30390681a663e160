"""World dynamics: waypoint cycling, containment, robot limits and contacts, determinism."""

import math
from pathlib import Path

import numpy as np
import pytest

from ducct.messages import CorridorMap, PedestrianPrior, SensorFrame
from sim.world.robot import RobotConfig
from sim.world.scenario import PedestrianSpec, ScenarioConfig, load_scenario
from sim.world.world import Truth, World, WorldConfig

CONF = Path(__file__).resolve().parents[2] / "conf"
EMPTY = ScenarioConfig(name="empty")


def test_api_shapes():
    sc = load_scenario(CONF / "scenario" / "c3p3.yaml")
    w = World(WorldConfig(), sc, np.random.default_rng(0))
    assert w.dt == 0.05
    assert isinstance(w.map, CorridorMap) and w.map.length == 40.0 and w.map.width == 6.0
    pri = w.priors
    assert len(pri) == 6 and all(isinstance(p, PedestrianPrior) and p.cyclic for p in pri)
    assert pri[0].waypoints.shape == (2, 2)
    f = w.reset()
    assert isinstance(f, SensorFrame) and f.scan is not None
    tr = w.truth
    assert isinstance(tr, Truth) and tr.t == 0.0
    assert tr.robot_pose.shape == (3,) and tr.robot_twist.shape == (2,)
    assert tr.ped_ids.tolist() == list(range(6)) and tr.ped_pos.shape == (6, 2) and tr.ped_vel.shape == (6, 2)
    f = w.step(np.array([0.5, 0.1]))
    assert w.truth.t == pytest.approx(0.05) and f.odometry.t == pytest.approx(0.05)


def test_one_pedestrian_cycles_waypoints():
    wps = [[10.0, 3.0], [10.0, 5.0], [5.0, 5.0]]
    sc = ScenarioConfig(name="one", pedestrians=[PedestrianSpec(kind="passing", start=[5.0, 3.0], waypoints=wps)])
    cfg = WorldConfig(robot_start=[35.0, 3.0, 0.0])  # far away
    w = World(cfg, sc, np.random.default_rng(0))
    w.reset()
    seq = [0]
    mind = np.full(3, np.inf)
    speeds = []
    for _ in range(700):  # 35 s: the loop is ~12.4 m long at 1 m/s -> 2+ cycles
        w.step(np.zeros(2))
        tr = w.truth
        mind = np.minimum(mind, np.linalg.norm(np.array(wps) - tr.ped_pos[0], axis=1))
        speeds.append(np.linalg.norm(tr.ped_vel[0]))
        if tr.ped_goal_idx[0] != seq[-1]:
            seq.append(int(tr.ped_goal_idx[0]))
    assert seq[:7] == [0, 1, 2, 0, 1, 2, 0]
    assert np.all(mind <= 0.3 + 1e-9)
    speeds = np.array(speeds)
    assert speeds.max() <= 1.5 + 1e-9
    assert 0.7 < speeds.mean() < 1.05


def test_phase_delays_walking():
    sc = ScenarioConfig(name="p", pedestrians=[PedestrianSpec(start=[10.0, 3.0], waypoints=[[20.0, 3.0]], phase_s=1.0)])
    w = World(WorldConfig(), sc, np.random.default_rng(0))
    w.reset()
    for _ in range(19):
        w.step(np.zeros(2))
    assert np.allclose(w.truth.ped_pos[0], [10.0, 3.0], atol=1e-9)
    for _ in range(20):
        w.step(np.zeros(2))
    assert w.truth.ped_pos[0, 0] > 10.2


def _inside(tr, w, tol=0.02):
    r = w.cfg.ped_radius
    p = tr.ped_pos
    ok_p = np.all((p[:, 0] >= r - tol) & (p[:, 0] <= 40 - r + tol) & (p[:, 1] >= r - tol) & (p[:, 1] <= 6 - r + tol))
    x, y = tr.robot_pose[:2]
    rr = w.cfg.robot.radius
    ok_r = rr - tol <= x <= 40 - rr + tol and rr - tol <= y <= 6 - rr + tol
    return ok_p and ok_r


def _run_c9p9(seconds, seed=0):
    w = World(WorldConfig(), load_scenario(CONF / "scenario" / "c9p9.yaml"), np.random.default_rng(seed))
    w.reset()
    worst_overlap = 0.0
    for _ in range(int(round(seconds / w.dt))):
        w.step(np.array([0.6, 0.0]))
        tr = w.truth
        assert _inside(tr, w), (tr.t, tr.ped_pos, tr.robot_pose)
        p = tr.ped_pos
        d = np.linalg.norm(p[:, None] - p[None], axis=-1) + 99 * np.eye(len(p))
        worst_overlap = max(worst_overlap, 2 * w.cfg.ped_radius - d.min())
        assert np.linalg.norm(tr.ped_vel, axis=1).max() <= 1.5 + 1e-6
    return w, worst_overlap


def test_c9p9_short_nobody_leaves():
    w, overlap = _run_c9p9(15.0)
    assert overlap < 0.05  # physical bodies do not pass through each other


@pytest.mark.slow
def test_c9p9_long_nobody_leaves():
    for seed in (0, 1):
        w, overlap = _run_c9p9(60.0, seed)
        assert overlap < 0.05


def test_robot_limits():
    w = World(WorldConfig(), EMPTY, np.random.default_rng(0))
    w.reset()
    cfg = RobotConfig()
    prev = w.truth.robot_twist.copy()
    cmds = [np.array([5.0, 9.0])] * 30 + [np.array([-5.0, -9.0])] * 30 + [np.array([np.nan, 1.0])] * 5
    for c in cmds:
        w.step(c)
        tw = w.truth.robot_twist
        assert abs(tw[0]) <= cfg.v_max + 1e-9 and abs(tw[1]) <= cfg.w_max + 1e-9
        assert abs(tw[0] - prev[0]) <= cfg.lin_accel * w.dt + 1e-9
        assert abs(tw[1] - prev[1]) <= cfg.ang_accel * w.dt + 1e-9
        prev = tw.copy()
    # ramp timing: from rest, v reaches v_max after v_max / a = 0.4 s (8 steps)
    w = World(WorldConfig(), EMPTY, np.random.default_rng(0))
    w.reset()
    vs = []
    for _ in range(10):
        w.step(np.array([1.0, 0.0]))
        vs.append(w.truth.robot_twist[0])
    assert vs[0] == pytest.approx(0.125, abs=1e-9)
    assert vs[7] == pytest.approx(1.0, abs=1e-9) and vs[6] < 1.0
    # no sideways slip in free driving: the velocity is along the heading
    th = w.truth.robot_pose[2]
    vx, vy = w.robot.body.velocity
    assert abs(-math.sin(th) * vx + math.cos(th) * vy) < 0.01 * math.hypot(vx, vy) + 1e-12  # only the in-step turn


def test_robot_stopped_by_wall():
    cfg = WorldConfig(robot_start=[10.0, 3.0, -math.pi / 2])  # facing the y = 0 wall
    w = World(cfg, EMPTY, np.random.default_rng(0))
    w.reset()
    for _ in range(100):  # 5 s at 1 m/s would be 5 m: the wall is 2.8 m away
        w.step(np.array([1.0, 0.0]))
    tr = w.truth
    assert tr.robot_pose[1] == pytest.approx(cfg.robot.radius, abs=0.01)
    assert abs(tr.robot_twist[0]) < 0.05
    assert "wall" in w.robot_contacts and w.robot_contact_steps > 0
    # backing away works again
    for _ in range(20):
        w.step(np.array([-0.5, 0.0]))
    assert w.truth.robot_pose[1] > 0.4


def test_robot_pushes_and_is_blocked_by_pedestrian():
    # a standing pedestrian straight ahead: the robot hits it, the contact is physical.
    # Without the obstacle term: with it (r = 0.35, summed) the impassive pedestrian keeps
    # ~0.53 m ahead of a 1 m/s robot (10 e^{-(d - 0.35)/0.2} = 4 v), never touched.
    sc = ScenarioConfig(name="p", pedestrians=[PedestrianSpec(start=[4.0, 3.0], waypoints=[[4.0, 3.0]], phase_s=1e9)])
    cfg = WorldConfig()
    cfg.social_force.obstacle_factor = 0.0
    w = World(cfg, sc, np.random.default_rng(0))
    w.reset()
    for _ in range(60):
        w.step(np.array([1.0, 0.0]))
        tr = w.truth
        d = np.linalg.norm(tr.ped_pos[0] - tr.robot_pose[:2])
        assert d > 0.45 - 0.02  # never through each other
    assert w.robot_contact_steps > 0


def _trajectory(seed, scenario="c3p3", steps=120):
    w = World(WorldConfig(), load_scenario(CONF / "scenario" / f"{scenario}.yaml"), np.random.default_rng(seed))
    frames = [w.reset()]
    rows = []
    for k in range(steps):
        frames.append(w.step(np.array([0.8, 0.3 * math.sin(0.1 * k)])))
        tr = w.truth
        rows.append(np.concatenate([tr.robot_pose, tr.robot_twist, tr.ped_pos.ravel(), tr.ped_vel.ravel()]))
    return np.array(rows), frames


def test_determinism_same_seed_identical_different_seed_differs():
    a, fa = _trajectory(7)
    b, fb = _trajectory(7)
    c, _ = _trajectory(8)
    assert np.array_equal(a, b)
    for x, y in zip(fa, fb):
        assert np.array_equal(x.odometry.pose, y.odometry.pose)
        assert np.array_equal(x.detections.positions, y.detections.positions)
        assert (x.scan is None) == (y.scan is None)
        if x.scan is not None:
            assert np.array_equal(x.scan.ranges, y.scan.ranges)
    assert not np.allclose(a, c)


def test_reset_replays_the_episode():
    w = World(WorldConfig(), load_scenario(CONF / "scenario" / "c3p3.yaml"), np.random.default_rng(2))
    runs = []
    for _ in range(2):
        w.reset()
        for _ in range(40):
            f = w.step(np.array([0.7, 0.0]))
        runs.append((w.truth.ped_pos.copy(), f.odometry.pose.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_truth_is_one_read_only_object_per_state_and_equals_a_fresh_read():
    """World.truth is built once per state (the episode, the viewer and the metrics read it
    several times a step): the same object until the next step or reset, read-only so no
    reader can change another's copy, and equal to the state it was read from."""
    w = World(WorldConfig(), load_scenario(CONF / "scenario" / "c3p3.yaml"), np.random.default_rng(3))
    w.reset()
    a = w.truth
    assert w.truth is a
    for arr in (a.robot_pose, a.robot_twist, a.ped_ids, a.ped_pos, a.ped_vel, a.ped_goal_idx):
        with pytest.raises(ValueError):
            arr[...] = 0
    pose0 = a.robot_pose.copy()
    for _ in range(5):
        w.step(np.array([0.6, 0.2]))
    b = w.truth
    assert b is not a and b.t == pytest.approx(0.25) and w.truth is b
    assert np.array_equal(a.robot_pose, pose0)  # the old state's object is unchanged
    assert not np.array_equal(b.robot_pose, pose0)
    pos, vel = w._ped_state()
    assert np.array_equal(b.ped_pos, pos) and np.array_equal(b.ped_vel, vel)
    assert np.array_equal(b.robot_pose, w.robot.pose) and np.array_equal(b.robot_twist, w.robot.twist)
    w.reset()
    c = w.truth
    assert c is not b and c.t == 0.0 and np.array_equal(c.robot_pose, pose0)


@pytest.mark.parametrize("agg, factor", [("sum", 1.0), ("mean", 0.5)])
def test_world_obstacle_term_uses_agent_radius_not_body(agg, factor):
    """One standing pedestrian (phase 100 s: v0 = 0) at (20, 0.6), the robot at (20.5, 0.6)
    behind it in x, one sub-step of 0.05 s: its velocity after the step is F_o dt with the
    SFM agent radius 0.35 (not the 0.25 body): wall (20, 0) d = 0.25 -> 10 e^-1.25 = 2.865048
    along +y; robot d = 0.15 -> 10 e^-0.75 = 4.723666 along -x; summed (mean: halved)."""
    sc = ScenarioConfig(name="one", pedestrians=[PedestrianSpec(start=[20.0, 0.6], waypoints=[[30.0, 0.6]],
                                                                phase_s=100.0)])
    cfg = WorldConfig(robot_start=[20.5, 0.6, 0.0], physics_substeps=1)
    cfg.social_force.obstacle_aggregation = agg
    assert cfg.ped_radius == 0.25 and cfg.social_force.agent_radius == 0.35
    w = World(cfg, sc, np.random.default_rng(0))
    w.reset()
    w.step(np.zeros(2))
    assert w.truth.ped_vel[0] == pytest.approx((-4.723666 * 0.05 * factor, 2.865048 * 0.05 * factor), abs=1e-6)
