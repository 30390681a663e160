"""Nav2's PathFollow / PathAlign / PathAngle critics and the local path, hand-computed
on tiny paths with two or three hand-made rollouts."""

import math

import numpy as np
import pytest
import torch

from ducct.messages import PlannerInput, PoseBelief
from ducct.planning import dynamics
from ducct.planning.critics import CRITICS, RolloutBatch
from ducct.planning.critics.path import (LocalPath, PathConfig, PlanHandler, _cumulative, align_cost,
                                         closest_by_arclength, densify)


def _path(n=6, invalid=()):
    """Points (0, 0), (1, 0), ..., (n - 1, 0); ``invalid`` indices blocked."""
    pts = torch.stack((torch.arange(float(n)), torch.zeros(n)), dim=1)
    valid = torch.ones(n, dtype=torch.bool)
    valid[list(invalid)] = False
    return LocalPath(pts, valid, float(n - 1))


def _batch(states, path, goal=(10.0, 0.0)):
    K, T1, _ = states.shape
    inp = PlannerInput(PoseBelief(np.zeros(3), np.zeros((3, 3))), torch.zeros(0, 2))
    z = torch.zeros(K, T1 - 1, 2)
    return RolloutBatch(states=states, controls=z, noise=z, nominal=z[0], noise_std=torch.tensor([0.2, 0.4]),
                        dt=0.05, inp=inp, goal=torch.tensor(goal), robot_cov=torch.zeros(T1, 2, 2),
                        reject=torch.zeros(K, dtype=torch.bool), path=path)


def _states(*rollouts):
    return torch.tensor(rollouts, dtype=torch.float32)


def test_densify_spacing_and_ends():
    torch.testing.assert_close(densify(torch.tensor([[0.0, 0.0], [0.6, 0.0]]), 0.25)[:, 0],
                               torch.tensor([0.0, 0.25, 0.5, 0.6]))
    two = densify(torch.tensor([[0.0, 0.0], [1.0, 0.0], [1.0, 0.5]]), 0.25)
    torch.testing.assert_close(two, torch.tensor([[0, 0], [0.25, 0], [0.5, 0], [0.75, 0], [1, 0],
                                                  [1, 0.25], [1, 0.5]], dtype=torch.float32))
    # NavFn's plan when the robot's cell is the goal's: the goal twice, zero length -> one point
    torch.testing.assert_close(densify(torch.tensor([[38.0, 3.0], [38.0, 3.0]]), 0.25), torch.tensor([[38.0, 3.0]]))
    torch.testing.assert_close(densify(torch.tensor([[1.0, 2.0]]), 0.25), torch.tensor([[1.0, 2.0]]))


def test_local_path_prunes_and_marks_blocked_points():
    # plan x = 0, 0.25, ..., 1; robot at (0.3, 0.1): closest point 0.25; 0.5 m ahead keeps
    # 0.25, 0.5, 0.75. Detection at (0.75, 0.5), radius 0.6: distances 0.707 (valid),
    # sqrt(0.25^2 + 0.5^2) = 0.559 and 0.5 (blocked)
    plan = densify(torch.tensor([[0.0, 0.0], [1.0, 0.0]]), 0.25)
    lp = PlanHandler(plan, PathConfig(prune_distance=0.5), 0.6).local_path(torch.tensor([0.3, 0.1]),
                                                                           torch.tensor([[0.75, 0.5]]))
    torch.testing.assert_close(lp.points[:, 0], torch.tensor([0.25, 0.5, 0.75]))
    assert lp.valid.tolist() == [True, False, False] and lp.length == pytest.approx(0.5)
    assert lp.cum.tolist() == [0.0, 0.25, 0.5]
    # a point exactly blocked_radius from a detection is blocked (valid needs > r): the
    # detection (0.5, 0.5) is 0.5 from the point (0.5, 0); no detection: all valid
    lp = PlanHandler(plan, PathConfig(prune_distance=0.5), 0.5).local_path(torch.tensor([0.3, 0.1]),
                                                                           torch.tensor([[0.5, 0.5]]))
    assert lp.valid.tolist() == [True, False, True]
    lp = PlanHandler(plan, PathConfig(prune_distance=10.0), 0.5).local_path(torch.tensor([0.9, 0.0]),
                                                                            torch.zeros(0, 2))
    assert lp.points[:, 0].tolist() == [1.0] and lp.valid.tolist() == [True] and lp.length == 0.0


def test_local_path_equals_its_torch_formula():
    # the pass against the torch ops it stands for, bitwise: closest point, torch's
    # cumsum of the segment lengths from it, the count within prune_distance (a float32
    # comparison), exact (float64) distances to the detections
    gen = torch.Generator().manual_seed(3)
    turns = torch.cumsum(torch.rand(12, 2, generator=gen) * torch.tensor([3.0, 1.0]) - torch.tensor([0.0, 0.5]), 0)
    plan = densify(turns, 0.05)
    steps = torch.linalg.norm(plan[1:] - plan[:-1], dim=-1)
    for trial in range(200):
        prune, r = float(torch.rand(1, generator=gen)) * 3 + 0.05, float(torch.rand(1, generator=gen)) + 0.1
        pose = plan[int(torch.randint(plan.shape[0], (1,), generator=gen))] + torch.randn(2, generator=gen) * 0.3
        obs = pose + torch.randn(int(torch.randint(0, 9, (1,), generator=gen)), 2, generator=gen) * 1.5
        lp = PlanHandler(plan, PathConfig(prune_distance=prune), r).local_path(pose, obs)
        i0 = int(torch.linalg.norm(plan - pose, dim=-1).argmin())
        cum = _cumulative(steps[i0:])
        n = int((cum <= prune + 1e-6).sum())
        d2 = ((plan[i0:i0 + n, None].double() - obs[None].double()) ** 2).sum(-1)
        assert torch.equal(lp.points, plan[i0:i0 + n]) and torch.equal(lp.cum, cum[:n])
        assert torch.equal(lp.valid, (d2 > r * r).all(1)) and lp.length == float(steps[i0:i0 + n - 1].sum())


def test_furthest_reached_searches_on_from_the_furthest_so_far():
    # Nav2 (Jazzy, Kilted): each rollout's closest path point is searched from the furthest
    # found so far. A U-turn path (0,0) (1,0) (2,0) (2,1) (1,1) (0,1): end (2.1, 0) -> point 2;
    # end (0.1, 0.4) is closest to point 0 (0.412), but from point 2 on to point 5 (0.608):
    # furthest 5, where the largest of the global closest points would be 2
    pts = torch.tensor([[0.0, 0], [1, 0], [2, 0], [2, 1], [1, 1], [0, 1]])
    lp = LocalPath(pts, torch.ones(6, dtype=torch.bool), 5.0)
    states = torch.zeros(2, 3, 3)
    states[0, -1, :2] = torch.tensor([2.1, 0.0])
    states[1, -1, :2] = torch.tensor([0.1, 0.4])
    assert lp.furthest_reached(states) == 5
    # the other order: (0.1, 0.4) first -> 0, then (2.1, 0) -> 2; ties go to the first
    lp = LocalPath(pts, torch.ones(6, dtype=torch.bool), 5.0)
    assert lp.furthest_reached(states.flip(0)) == 2
    lp = LocalPath(pts, torch.ones(6, dtype=torch.bool), 5.0)
    states[:, -1, :2] = torch.tensor([0.5, 0.0])  # equidistant from points 0 and 1
    assert lp.furthest_reached(states) == 0


def test_path_follow_targets_the_first_valid_point_past_furthest_plus_offset():
    # ends (1.1, 0) -> nearest path point 1, (2.2, 0.4) -> 2: furthest 2; + offset 1 = 3 is
    # blocked, so the target is point 4 = (4, 0). Costs 2 * 2.9 = 5.8 and
    # 2 * sqrt(1.8^2 + 0.4^2) = 2 * sqrt(3.4) = 3.687818
    s = _states([[0, 0, 0], [0.5, 0, 0], [1.1, 0, 0]], [[0, 0, 0], [1, 0.5, 0], [2.2, 0.4, 0]])
    c = CRITICS["path_follow"](weight=2.0, offset_from_furthest=1, threshold_to_consider=1.4)
    out = c.score(_batch(s, _path(invalid=[3])))
    torch.testing.assert_close(out, torch.tensor([5.8, 2.0 * math.sqrt(3.4)]))
    # within threshold_to_consider of the goal: off
    assert float(c.score(_batch(s, _path(invalid=[3]), goal=(1.0, 0.0))).abs().max()) == 0.0


def test_closest_by_arclength_matches_nav2_find_closest_path_pt():
    # cum [0, 1, 2]: 0.4 -> 0; 0.5 (tie) -> 1, the later one; 0.6 -> 1; beyond -> 2; below -> 0
    got = closest_by_arclength(torch.tensor([0.0, 1.0, 2.0]), torch.tensor([0.4, 0.5, 0.6, 2.5, -1.0]))
    assert got.tolist() == [0, 1, 1, 2, 0]


def test_path_align_arc_length_matched_distance():
    # path x = 0..6 (the last point is left out: cum = 0..5). Rollout points after the start:
    #   k0: (1, 1), (2, 1), (3.4, 1): travelled 1 -> path pt 1, |(1,0)-(2,1)| = sqrt 2;
    #       travelled 2.4 -> pt 2 (0.4 < 0.6), |(2,0)-(3.4,1)| = sqrt(2.96); mean 1.567339
    #   k1: (1, 0), (2, 0), (3, 0): pt 1 vs (2,0) and pt 2 vs (3,0) -> 1 each; mean 1
    # ends (3.4, 1), (3, 0) -> nearest point 3 = furthest >= offset 2: active; weight 2
    s = _states([[0, 0, 0], [1, 1, 0], [2, 1, 0], [3.4, 1, 0]], [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    c = CRITICS["path_align"](weight=2.0, offset_from_furthest=2, trajectory_point_step=1)
    k0 = (math.sqrt(2.0) + math.sqrt(2.96)) / 2
    torch.testing.assert_close(c.score(_batch(s, _path(7))), torch.tensor([2 * k0, 2.0]))
    # point 2 blocked: its samples are skipped (k0: sqrt 2, k1: 1); one blocked point of the
    # three up to the occupancy check (first point past 2 m and past furthest: 3) is not > 2
    torch.testing.assert_close(c.score(_batch(s, _path(7, invalid=[2]))), torch.tensor([2 * math.sqrt(2.0), 2.0]))
    # points 0, 1, 2 blocked: 3 > 2 and 3/3 > 0.07 -> off
    assert float(c.score(_batch(s, _path(7, invalid=[0, 1, 2]))).abs().max()) == 0.0
    # not yet tracking: furthest 3 < offset 4 -> off
    c4 = CRITICS["path_align"](weight=2.0, offset_from_furthest=4, trajectory_point_step=1)
    assert float(c4.score(_batch(s, _path(7))).abs().max()) == 0.0
    # trajectory_point_step 2: samples (1,1) and (3.4,1); travelled sqrt(2.4^2) = 2.4 -> pt 2:
    # |(2,0)-(3.4,1)| = sqrt(2.96); k1: (1,0),(3,0): travelled 2 -> pt 2 vs (3,0): 1
    c2 = CRITICS["path_align"](weight=2.0, offset_from_furthest=2, trajectory_point_step=2)
    torch.testing.assert_close(c2.score(_batch(s, _path(7))), torch.tensor([2 * math.sqrt(2.96), 2.0]))


@pytest.mark.parametrize("step", [1, 3, 4])
def test_align_cost_cpu_passes_equal_the_torch_ops(step, monkeypatch):
    """PathAlign's cost from the CPU passes (differences, arc length, matching) equals the
    torch ops' bitwise: random rollouts along a path with blocked points, exact ties of
    the arc length with path points, and NaN / inf states."""
    import ducct.planning.critics.path as path

    g = torch.Generator().manual_seed(step)
    pts = densify(torch.tensor([[0.0, 3.0], [4.0, 3.5]]), 0.05)[:-1]
    cum = torch.cat((torch.zeros(1), torch.cumsum(torch.linalg.norm(pts[1:] - pts[:-1], dim=-1), 0)))
    valid = torch.rand(pts.shape[0], generator=g) > 0.1
    u = torch.stack((torch.rand(50, 40, generator=g), torch.randn(50, 40, generator=g)), -1)
    states = dynamics.rollout(torch.tensor([0.1, 3.0, 0.1]), u, 0.05)
    states[1, :, 0] = torch.arange(41) * 0.05  # along x in path-point steps: ties with cum
    states[1, :, 1] = 3.0
    states[2, 5, 0], states[3, 9, 1], states[4, 13, 0] = float("nan"), float("inf"), -float("inf")
    got = align_cost(states, pts, cum, valid, step)
    monkeypatch.setattr(path, "cpu_pass", lambda x: False)
    ref = align_cost(states, pts, cum, valid, step)
    assert got.shape == (50,) and bool(got.isnan().any())
    torch.testing.assert_close(got, ref, rtol=0, atol=0, equal_nan=True)


def test_path_angle_mean_heading_error_to_the_offset_point():
    # robot (0, 0) facing +y; ends (1, 0) -> pt 1 and (0.5, 0.5) -> pt 0 (tie, first):
    # furthest 1, + offset 2 -> target (3, 0); the robot's own angle to it is pi/2 > 0.785: active
    #   k0: (0,1) yaw pi/2: bearing atan2(-1, 3) = -0.321751, error 1.892547; (1,0) yaw 0: 0
    #       -> mean 0.946274
    #   k1: (0,0.5) yaw pi: bearing -0.165149, error 2 pi - 3.306742 = 2.976444;
    #       (0.5,0.5) yaw pi: bearing atan2(-0.5, 2.5) = -0.197396, error 2.944197 -> mean 2.960320
    s = _states([[0, 0, math.pi / 2], [0, 1, math.pi / 2], [1, 0, 0]],
                [[0, 0, math.pi / 2], [0, 0.5, math.pi], [0.5, 0.5, math.pi]])
    c = CRITICS["path_angle"](weight=2.0, offset_from_furthest=2)
    e0 = abs(math.atan2(-1, 3) - math.pi / 2) / 2
    e1 = ((2 * math.pi - (math.pi + math.atan2(0.5, 3))) + (2 * math.pi - (math.pi + math.atan2(0.5, 2.5)))) / 2
    assert e0 == pytest.approx(0.946274, abs=1e-6) and e1 == pytest.approx(2.960320, abs=1e-6)
    torch.testing.assert_close(c.score(_batch(s, _path())), torch.tensor([2 * e0, 2 * e1]))
    # facing the target (yaw 0): 0 < max_angle_to_furthest -> off
    s0 = s.clone()
    s0[:, 0, 2] = 0.0
    assert float(c.score(_batch(s0, _path())).abs().max()) == 0.0
    # mode 1 (no direction preference), facing away (yaw pi): the reversed heading points at it -> off
    s0[:, 0, 2] = math.pi
    c1 = CRITICS["path_angle"](weight=2.0, offset_from_furthest=2, mode=1)
    assert float(c1.score(_batch(s0, _path())).abs().max()) == 0.0
    assert float(c.score(_batch(s0, _path())).abs().min()) > 0.0  # mode 0: active


def test_critic_parameters_are_typed_and_named():
    with pytest.raises(ValueError, match=r"controller.critics.goal.wieght: unknown key .*did you mean 'weight'"):
        CRITICS["goal"](wieght=50.0)
    with pytest.raises(ValueError, match="controller.critics.path_align.trajectory_point_step must be int"):
        CRITICS["path_align"](trajectory_point_step=2.5)
    with pytest.raises(ValueError, match="controller.critics.costmap.include_pedestrians must be bool"):
        CRITICS["costmap"](include_pedestrians="yes")
    with pytest.raises(ValueError, match="finite"):
        CRITICS["goal"](weight=float("nan"))
    with pytest.raises(ValueError, match="weight must be >= 0"):
        CRITICS["prefer_forward"](weight=-1.0)
    assert CRITICS["path_follow"]().p.offset_from_furthest == 6  # Nav2's default
