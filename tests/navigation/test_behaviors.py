"""Spin / BackUp / Wait (nav2_behaviors) and the controller server's checkers, seeded scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ducct.messages import LaserScan
from ducct.navigation.behaviors import BackUp, BehaviorConfig, LocalCollisionChecker, Spin, Wait
from ducct.navigation.controller_server import GoalChecker, ProgressChecker

CFG = BehaviorConfig()


def _scan(points):
    """A 360-beam scan hitting the given robot-frame points (others: range_max)."""
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    ranges = np.full(360, 3.5)
    for x, y in points:
        k = int(np.argmin(np.abs(np.angle(np.exp(1j * (angles - math.atan2(y, x)))))))
        ranges[k] = math.hypot(x, y)
    return LaserScan(0.0, angles, ranges, 0.12, 3.5)


def _run(behavior, pose, steps, dt=0.05):
    """Integrate the commands as a unicycle (no acceleration limits); returns statuses, poses."""
    pose = np.array(pose, float)
    behavior.start(0.0, pose)
    statuses = []
    for k in range(steps):
        status, cmd = behavior.cycle(k * dt, pose)
        statuses.append(status)
        if status != "running":
            break
        pose = pose + dt * np.array([cmd[0] * math.cos(pose[2]), cmd[0] * math.sin(pose[2]), cmd[1]])
    return statuses, pose


def test_spin_turns_its_distance_with_the_trapezoid_profile_commanded_at_10_hz():
    checker = LocalCollisionChecker(0.22)
    spin = Spin(CFG, checker)
    statuses, pose = _run(spin, [1.0, 1.0, 0.3], 400)
    assert statuses[-1] == "success"
    assert pose[2] - 0.3 == pytest.approx(1.57, abs=0.1)  # one 0.1 s cycle of overshoot at most 0.04 rad
    # first command: the cap 1.0 (sqrt(2 * 3.2 * 1.57) = 3.17 rad/s above it); held for 2 steps
    spin2 = Spin(CFG, checker)
    spin2.start(0.0, np.zeros(3))
    assert spin2.cycle(0.0, np.zeros(3))[1].tolist() == [0.0, 1.0]
    assert spin2.next_cycle == pytest.approx(0.1)
    # near the end: the floor 0.4 (remaining 0.01 rad -> sqrt(0.064) = 0.25 < 0.4)
    spin2.relative_yaw = 1.56
    assert spin2.cycle(0.1, np.zeros(3))[1][1] == pytest.approx(0.4)


def test_spin_stops_on_collision_ahead_once_it_has_turned():
    checker = LocalCollisionChecker(0.22)
    checker.update(_scan([(0.2, 0.0)]))  # a hit 0.2 m from the centre: inside the 0.22 m footprint
    statuses, _ = _run(Spin(CFG, checker), [0.0, 0.0, 0.0], 100)
    # Spin::isCollisionFree checks the poses whose turn stays below the yaw turned so far: none on
    # the first cycle (nothing turned yet), the robot's own (circular) footprint from the second on
    assert statuses[:2] == ["running", "running"] and statuses[-1] == "failure" and len(statuses) == 3
    checker.update(_scan([(0.3, 0.0)]))  # outside the footprint: spins to the end
    assert _run(Spin(CFG, checker), [0.0, 0.0, 0.0], 400)[0][-1] == "success"


def test_backup_drives_back_its_distance_and_stops_on_collision_ahead():
    checker = LocalCollisionChecker(0.22)
    statuses, pose = _run(BackUp(CFG, checker), [5.0, 2.0, 0.0], 200)
    assert statuses[-1] == "success" and 5.0 - pose[0] == pytest.approx(0.30, abs=0.15 * 0.1 + 1e-9)
    assert len(statuses) == pytest.approx(0.30 / 0.15 / 0.05 + 1, abs=2)
    # a hit 0.40 m behind: the simulated poses (0.015 m apart, up to 0.285 m back) come within 0.22 m of it
    checker.update(_scan([(-0.40, 0.0)]))
    statuses, pose = _run(BackUp(CFG, checker), [5.0, 2.0, 0.0], 200)
    assert statuses == ["failure"] and pose[0] == 5.0
    checker.update(_scan([(-0.60, 0.0)]))  # the farthest simulated pose is 0.315 m > 0.22 m from it: free
    assert _run(BackUp(CFG, checker), [5.0, 2.0, 0.0], 200)[0][-1] == "success"
    checker.clear()
    assert checker.collision_free(np.zeros((1, 2)))


def test_backup_and_spin_give_up_after_the_time_allowance():
    # a robot that does not move (stuck against something the scan does not show): 1 s allowance
    cfg = BehaviorConfig(time_allowance=1.0)
    for behavior in (BackUp(cfg, LocalCollisionChecker(0.22)), Spin(cfg, LocalCollisionChecker(0.22))):
        behavior.start(0.0, np.zeros(3))
        out = [behavior.cycle(0.05 * k, np.zeros(3))[0] for k in range(30)]
        # cycles at 0.1 s: the first past 1.0 s is at t = 1.1 s (step 22)
        assert out.index("failure") == 22 and set(out[:22]) == {"running"} and behavior.reason == "timeout"


def test_wait_commands_zero_for_its_duration():
    statuses, pose = _run(Wait(CFG, LocalCollisionChecker(0.22)), [1.0, 1.0, 0.0], 200)
    assert statuses[-1] == "success" and len(statuses) == 101  # t = 5.0 s at the 101st step
    assert pose.tolist() == [1.0, 1.0, 0.0]


def test_progress_checker_fails_after_10_s_within_half_a_metre_and_resets_on_movement():
    pc = ProgressChecker(0.5, 10.0)
    rng = np.random.default_rng(0)
    ts = np.arange(0.0, 12.0, 0.05)
    ok = [pc.check(t, np.array([1.0, 1.0, 0.0]) + rng.uniform(-0.2, 0.2, 3)) for t in ts]
    first_fail = ts[ok.index(False)]
    assert first_fail == pytest.approx(10.05)  # baseline at t = 0; 10.05 s > 10 s
    pc.reset()
    x = 0.0
    for t in ts:  # 0.06 m/s: out of the 0.5 m radius every 8.4 s, within the allowance
        x += 0.06 * 0.05
        assert pc.check(t, np.array([x, 0.0, 0.0]))


def test_goal_checker_latches_xy_then_needs_the_yaw():
    gc = GoalChecker(0.25, 0.25, stateful=True)
    goal = np.array([10.0, 3.0, 0.0])
    assert not gc.reached([9.7, 3.0, 0.0], goal)
    assert not gc.reached([9.8, 3.0, 1.0], goal)  # xy in (latched), yaw 1.0 out
    assert gc.reached([9.5, 3.0, 0.2], goal)  # stateful: xy no longer checked
    gc.reset()
    assert not gc.reached([9.5, 3.0, 0.2], goal)
