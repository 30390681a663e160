"""Motion-realism metrics (issue 11 §2), hand-computed."""

import math

import numpy as np
import pytest

from sim.harness.metrics import motion_metrics


def test_motion_metrics_hand_computed():
    # goal at (10, 0); five steps of dt = 0.1 s
    #   step: x   yaw     v      w     | reverse  facing away (cos(yaw - 0) < 0)  stopped
    #   0     0   0       0.5    0.0   |  no       no                              no
    #   1     1   pi/2    0.0    0.0   |  no       no (cos = 0, not < 0)           yes
    #   2     1   3.0     -0.2   0.0   |  yes      yes                             no
    #   3     1   -3.0    -0.04  0.04  |  no       yes                             yes
    #   4     1   0       0.01   0.3   |  no       no                              no (|w| >= 0.05)
    # heading changes: pi/2, 3 - pi/2, wrap(-6) = 2 pi - 6, 3 -> sum = 6 + (2 pi - 6) = 2 pi
    x = np.array([0.0, 1.0, 1.0, 1.0, 1.0])
    yaw = np.array([0.0, math.pi / 2, 3.0, -3.0, 0.0])
    v = np.array([0.5, 0.0, -0.2, -0.04, 0.01])
    w = np.array([0.0, 0.0, 0.0, 0.04, 0.3])
    m = motion_metrics(x, np.zeros(5), yaw, v, w, (10.0, 0.0), 0.1)
    assert m["reverse_s"] == pytest.approx(0.1)
    assert m["facing_away_s"] == pytest.approx(0.2)
    assert m["stopped_s"] == pytest.approx(0.2)
    assert m["heading_change_rad"] == pytest.approx(2 * math.pi)
    assert m["heading_change_turns"] == pytest.approx(1.0)


def test_motion_metrics_bearing_uses_the_goal_direction():
    # robot at (5, 5) facing +x, goal straight below it at (5, 0): bearing -pi/2, cos = 0
    # (not away); facing -y: towards; facing +y: away
    m = motion_metrics(np.full(3, 5.0), np.full(3, 5.0), np.array([0.0, -math.pi / 2, math.pi / 2]),
                       np.ones(3), np.zeros(3), (5.0, 0.0), 0.05)
    assert m["facing_away_s"] == pytest.approx(0.05)
    assert m["stopped_s"] == 0.0 and m["reverse_s"] == 0.0
