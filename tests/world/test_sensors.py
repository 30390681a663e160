"""Lidar geometry, detection noise / gating, odometry noise statistics."""

import math
from pathlib import Path
from dataclasses import replace

import numpy as np
import pytest

from sim.world.scenario import PedestrianSpec, ScenarioConfig
from sim.world.sensors import DetectionConfig, LidarConfig, OdometryConfig, PedestrianDetector, WheelOdometry
from sim.world.world import World, WorldConfig

CONF = Path(__file__).resolve().parents[2] / "conf"
EMPTY = ScenarioConfig(name="empty")


def _expected_wall_range(x, y, a, L=40.0, W=6.0):
    """Ray from (x,y) at world angle a to the rectangle [0,L]x[0,W] (inside)."""
    c, s = math.cos(a), math.sin(a)
    cands = []
    if c > 1e-12:
        cands.append((L - x) / c)
    if c < -1e-12:
        cands.append(-x / c)
    if s > 1e-12:
        cands.append((W - y) / s)
    if s < -1e-12:
        cands.append(-y / s)
    return min(cands)


@pytest.mark.parametrize("pose", [(2.0, 3.0, 0.0), (1.0, 1.2, 0.7), (39.0, 5.0, -2.5)])
def test_lidar_against_walls(pose):
    cfg = WorldConfig(robot_start=list(pose))
    w = World(cfg, EMPTY, np.random.default_rng(0))
    r = w.lidar.true_ranges(w.robot.pose, w.truth.ped_pos, w.cfg.ped_radius)
    assert r.shape == (360,)
    exp = np.array([_expected_wall_range(pose[0], pose[1], pose[2] + a) for a in w.lidar.angles])
    exp = np.where(exp < 3.5, exp, 3.5)
    assert np.max(np.abs(r - exp)) < 1e-6
    # the robot's own body (radius 0.2 > range_min 0.12) is not seen
    assert r.min() > 0.2


def test_lidar_sees_pedestrian_and_noise():
    sc = ScenarioConfig(name="one", pedestrians=[PedestrianSpec(start=[4.0, 3.0], waypoints=[[4.0, 3.0]], phase_s=1e9)])
    w = World(WorldConfig(), sc, np.random.default_rng(0))
    frame = w.reset()
    i0 = int(np.argmin(np.abs(w.lidar.angles)))  # the beam straight ahead
    assert w.lidar.angles[i0] == pytest.approx(0.0, abs=1e-12)
    r = w.lidar.true_ranges(w.robot.pose, w.truth.ped_pos, w.cfg.ped_radius)
    assert r[i0] == pytest.approx(2.0 - 0.25, abs=1e-6)  # circle surface at x = 3.75
    # noisy scan: hits perturbed by range_std, no-hit beams exactly range_max
    scan = frame.scan
    hit = r < 3.5
    err = (scan.ranges - r)[hit]
    assert abs(err.mean()) < 0.003 and err.std() == pytest.approx(0.01, rel=0.2)
    assert np.all(scan.ranges[~hit] == 3.5)
    assert scan.range_min == 0.12 and scan.range_max == 3.5


def test_lidar_rate_and_timing():
    w = World(WorldConfig(), EMPTY, np.random.default_rng(0))
    f0 = w.reset()
    frames = [w.step(np.zeros(2)) for _ in range(4)]
    assert f0.scan is not None  # 10 Hz at dt 0.05: steps 0, 2, 4
    assert [f.scan is not None for f in frames] == [False, True, False, True]


def test_detections_noise_and_range():
    det = PedestrianDetector(DetectionConfig(std=0.05, range=8.0), np.random.default_rng(1))
    pos = np.array([[1.0, 0.0], [7.9, 0.0], [8.1, 0.0], [0.0, -20.0]])
    ids = np.array([10, 11, 12, 13])
    errs = []
    for _ in range(3000):
        d = det.detect(np.zeros(2), ids, pos, 0.0)
        assert list(d.ids) == [10, 11]
        errs.append(d.positions - pos[:2])
    e = np.concatenate(errs)
    assert e.mean(axis=0) == pytest.approx([0.0, 0.0], abs=0.004)
    assert e.std(axis=0) == pytest.approx([0.05, 0.05], rel=0.04)
    assert d.std == 0.05


def test_detections_in_world():
    sc = ScenarioConfig(
        name="two",
        pedestrians=[
            PedestrianSpec(start=[6.0, 3.0], waypoints=[[6.0, 3.0]], phase_s=1e9),
            PedestrianSpec(start=[20.0, 3.0], waypoints=[[20.0, 3.0]], phase_s=1e9),
        ],
    )
    w = World(WorldConfig(), sc, np.random.default_rng(0))
    f = w.reset()
    assert list(f.detections.ids) == [0]
    assert np.linalg.norm(f.detections.positions[0] - [6.0, 3.0]) < 0.3


def test_odometry_noise_statistics():
    cfg = OdometryConfig()  # sigma_v = 0.25|v| + 0|w| + 0.002; sigma_w = 0.05|v| + 0.2|w| + 0.002
    v, w, dt = 0.8, 0.5, 0.05
    sv = 0.25 * 0.8 + 0.0 * 0.5 + 0.002  # 0.202
    sw = 0.05 * 0.8 + 0.2 * 0.5 + 0.002  # 0.142
    odo = WheelOdometry(cfg, np.zeros(3), np.random.default_rng(3))
    assert odo.sigmas(v, w) == pytest.approx((sv, sw))
    assert odo.sigmas(-v, -w) == pytest.approx((sv, sw))
    meas = []
    for _ in range(20000):
        odo.update(v, w, dt)
        meas.append(odo.twist.copy())
    m = np.array(meas)
    assert m.mean(axis=0) == pytest.approx([v, w], abs=0.006)
    assert m.std(axis=0) == pytest.approx([sv, sw], rel=0.03)
    assert abs(np.corrcoef(m.T)[0, 1]) < 0.03  # independent
    assert abs(np.corrcoef(m[1:, 0], m[:-1, 0])[0, 1]) < 0.03  # white
    # at rest only the floors remain
    assert odo.sigmas(0.0, 0.0) == pytest.approx((0.002, 0.002))


def test_odometry_integration_midpoint():
    odo = WheelOdometry(OdometryConfig(0, 0, 0, 0, 0, 0), np.array([1.0, 2.0, 0.3]), np.random.default_rng(0))
    odo.update(1.0, 0.4, 0.05)
    mid = 0.3 + 0.5 * 0.4 * 0.05
    assert odo.pose == pytest.approx([1.0 + 0.05 * math.cos(mid), 2.0 + 0.05 * math.sin(mid), 0.32])
    assert odo.message(0.05).twist == pytest.approx([1.0, 0.4])


def test_odometry_in_world_noise_free_tracks_truth_and_noisy_drifts():
    quiet = WorldConfig(odometry=OdometryConfig(0, 0, 0, 0, 0, 0))
    w = World(quiet, EMPTY, np.random.default_rng(0))
    f = w.reset()
    assert f.odometry.pose == pytest.approx([2.0, 3.0, 0.0])
    for k in range(120):
        f = w.step(np.array([0.8, 0.6 * math.sin(0.05 * k)]))
    tr = w.truth
    assert np.abs(f.odometry.pose - tr.robot_pose).max() < 1e-3
    # the default (true) noise makes odometry drift from the truth, reproducibly per seed
    ends = []
    for seed in (0, 0, 1):
        w = World(WorldConfig(), EMPTY, np.random.default_rng(seed))
        w.reset()
        for _ in range(120):
            f = w.step(np.array([0.8, 0.0]))
        ends.append(f.odometry.pose)
    assert np.array_equal(ends[0], ends[1]) and not np.allclose(ends[0], ends[2])
    assert np.abs(ends[0] - w.truth.robot_pose).max() > 1e-3


def _pymunk_ranges(w: World) -> np.ndarray:
    """The reference: one pymunk segment query per beam against the world's shapes."""
    import pymunk

    from sim.world.world import CAT_LIDAR, CAT_PED, CAT_WALL

    flt = pymunk.ShapeFilter(categories=CAT_LIDAR, mask=CAT_WALL | CAT_PED)
    x, y, th = w.robot.pose
    c = w.lidar.cfg
    out = []
    for a in w.lidar.angles + th:
        hit = w.space.segment_query_first((x, y), (x + c.range_max * math.cos(a), y + c.range_max * math.sin(a)),
                                          0.0, flt)
        out.append(hit.alpha * c.range_max if hit is not None else c.range_max)
    r = np.array(out)
    r[r < c.range_min] = c.range_max
    return r


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_batched_lidar_equals_pymunk_queries(seed):
    """c9p9 mid-episode (pedestrians near the robot, a pedestrian overlapping a beam's
    start counts as not seen in both): the batched ray cast equals pymunk's queries."""
    from sim.world.scenario import load_scenario

    w = World(WorldConfig(robot_start=[12.0, 3.0, 0.3]), load_scenario(CONF / "scenario" / "c9p9.yaml"), np.random.default_rng(seed))
    w.reset()
    for k in range(60):
        w.step(np.array([0.5, 0.8 * math.sin(k / 7)]))
        if k % 10 == 9:
            r = w.lidar.true_ranges(w.robot.pose, w.truth.ped_pos, w.cfg.ped_radius)
            ref = _pymunk_ranges(w)
            assert np.max(np.abs(r - ref)) < 1e-9
            assert (ref < 3.5).sum() > 20  # the scene has hits on walls and pedestrians


def test_lidar_config_beams_and_angle_min():
    cfg = WorldConfig(lidar=replace(LidarConfig(), beams=90, angle_min=0.0, rate_hz=20.0))
    w = World(cfg, EMPTY, np.random.default_rng(0))
    f = w.reset()
    assert f.scan.angles.shape == (90,) and f.scan.angles[0] == 0.0
    assert f.scan.angles[1] == pytest.approx(2 * math.pi / 90)
    assert w.step(np.zeros(2)).scan is not None


def test_compiled_lidar_ranges_equal_the_numpy_form():
    """The lidar's compiled beam loop gives the numpy form's ranges bitwise: random poses
    in and around the corridor (some outside it), 0-11 pedestrians, the sensor inside a
    pedestrian's circle (that circle unseen), beams past range_max."""
    from sim.world.sensors import Lidar

    walls = np.array([[0, 0, 40, 0], [40, 0, 40, 6], [40, 6, 0, 6], [0, 6, 0, 0]], float)
    lidar = Lidar(LidarConfig(), walls, np.random.default_rng(0))
    for seed in range(120):
        g = np.random.default_rng(seed)
        pose = np.array([g.uniform(-1.0, 41.0), g.uniform(-1.0, 7.0), g.uniform(-4.0, 4.0)])
        circles = g.uniform([0.0, 0.0], [40.0, 6.0], (int(g.integers(0, 12)), 2))
        if seed % 7 == 0 and len(circles):
            circles[0] = pose[:2] + 0.1
        got = lidar.true_ranges(pose, circles, 0.25)
        assert np.array_equal(got, lidar._true_ranges_numpy(pose, circles, 0.25)), seed
