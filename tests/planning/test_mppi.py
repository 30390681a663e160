"""MPPI core: dynamics, clamps, weights, fallbacks; hand-computed critic values."""

import math

import numpy as np
import pytest
import torch

from ducct.messages import CorridorMap, PlannerInput, PoseBelief
from ducct.planning import dynamics
from ducct.planning.critics import CRITICS, RolloutBatch
from ducct.planning.mppi import Mppi, MppiConfig, braking_sequence, clamp_sequences, softmin_weights


def test_rollout_matches_stepwise_integration():
    g = torch.Generator().manual_seed(0)
    u = torch.randn(5, 7, 2, generator=g)
    x0 = torch.tensor([1.0, 2.0, 0.3])
    states = dynamics.rollout(x0, u, 0.05)
    x = x0.expand(5, 3)
    for t in range(7):
        x = dynamics.step(x, u[:, t], 0.05)
        torch.testing.assert_close(states[:, t + 1], x)


def test_rollout_and_step_take_numpy_arrays_too():
    """The one-tube UT rolls its sigma points out in numpy: the same dynamics as the torch
    path (float64, to libm rounding), start state kept, broadcast (3,) start."""
    g = torch.Generator().manual_seed(1)
    u = torch.randn(7, 40, 2, generator=g, dtype=torch.float64)
    x0 = torch.tensor([1.0, 2.0, 0.3], dtype=torch.float64)
    ref = dynamics.rollout(x0, u, 0.05).numpy()
    got = dynamics.rollout(x0.numpy(), u.numpy(), 0.05)
    assert isinstance(got, np.ndarray) and got.shape == (7, 41, 3)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    assert (got[:, 0] == x0.numpy()).all()
    step = dynamics.step(np.broadcast_to(x0.numpy(), (7, 3)), u[:, 0].numpy(), 0.05)
    np.testing.assert_allclose(step, got[:, 1], rtol=0, atol=1e-15)


@pytest.mark.parametrize("B,T,batched_x0", [(400, 40, False), (1, 40, False), (7, 1, True), (33, 13, True)])
def test_cpu_rollout_passes_equal_the_torch_ops(B, T, batched_x0):
    """The CPU float32 rollout (two compiled passes around torch's cos and sin) and the torch
    ops (every other device) agree bitwise, non-finite controls included; by hand: v = 1,
    omega = 0 for one step of 0.05 s from yaw 0 moves 0.05 in x."""
    g = torch.Generator().manual_seed(B + T)
    u = torch.randn(B, T, 2, generator=g) * torch.tensor([0.5, 1.5])
    u[0, 0, 0], u[-1, -1, 1] = float("nan"), float("inf")
    x0 = torch.randn(B, 3, generator=g) * 10.0 if batched_x0 else torch.randn(3, generator=g) * 10.0
    got = dynamics.rollout(x0, u, 0.05)
    assert got.shape == (B, T + 1, 3) and bool(got.isnan().any())
    torch.testing.assert_close(got, dynamics._rollout_ops(x0, u, 0.05), rtol=0, atol=0, equal_nan=True)
    hand = dynamics.rollout(torch.zeros(3), torch.tensor([[[1.0, 0.0]]]), 0.05)
    assert hand[0, 1].tolist() == pytest.approx([0.05, 0.0, 0.0], abs=1e-9)


def test_unicycle_step_hand_computed():
    # v = 1, omega = 2 for 0.5 s from yaw = pi/2: moves +0.5 in y, yaw += 1
    out = dynamics.step(torch.tensor([0.0, 0.0, math.pi / 2]), torch.tensor([1.0, 2.0]), 0.5)
    torch.testing.assert_close(out, torch.tensor([0.0, 0.5, math.pi / 2 + 1.0]), atol=1e-6, rtol=0)


def test_clamps_hold_for_velocity_and_acceleration():
    cfg = MppiConfig(K=64, T=20)
    g = torch.Generator().manual_seed(1)
    raw = torch.randn(64, 20, 2, generator=g) * 3.0
    u_prev = torch.tensor([0.5, -0.2])
    u = clamp_sequences(raw, u_prev, cfg)
    assert (u[..., 0] <= cfg.v_max + 1e-6).all() and (u[..., 0] >= cfg.v_min - 1e-6).all()
    assert (u[..., 1].abs() <= cfg.w_max + 1e-6).all()
    du = torch.diff(torch.cat((u_prev.expand(64, 1, 2), u), dim=1), dim=1)
    assert (du[..., 0].abs() <= cfg.a_max * cfg.dt + 1e-5).all()
    assert (du[..., 1].abs() <= cfg.alpha_max * cfg.dt + 1e-5).all()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_compiled_cpu_clamp_equals_the_torch_steps(dtype):
    """The CPU path of clamp_sequences (compiled recurrence) and the torch path (every
    other device) agree bitwise, including a hand-checked first step."""
    from ducct.planning.mppi import _clamp_torch

    cfg = MppiConfig(K=64, T=30)
    raw = (torch.randn(64, 30, 2, generator=torch.Generator().manual_seed(3)) * 2.0).to(dtype)
    u_prev = torch.tensor([0.5, -0.2], dtype=dtype)
    got = clamp_sequences(raw, u_prev, cfg)
    ref = _clamp_torch(raw, u_prev, (cfg.v_min, -cfg.w_max), (cfg.v_max, cfg.w_max),
                       (cfg.a_max * cfg.dt, cfg.alpha_max * cfg.dt))
    assert got.dtype == dtype and torch.equal(got, ref)
    # first step by hand: v within 0.5 +- a_max dt = 0.5 +- 0.125, w within -0.2 +- 0.16
    v0, w0 = float(raw[0, 0, 0]), float(raw[0, 0, 1])
    assert float(got[0, 0, 0]) == pytest.approx(min(max(v0, 0.375), 0.625))
    assert float(got[0, 0, 1]) == pytest.approx(min(max(w0, -0.36), -0.04))


def test_softmin_weights_sum_to_one_and_ignore_rejected():
    cost = torch.tensor([3.0, 1.0, 2.0, 0.5])
    valid = torch.tensor([True, True, True, False])
    w = softmin_weights(cost, valid, 0.25)
    assert float(w.sum()) == pytest.approx(1.0, abs=1e-6)
    assert float(w[3]) == 0.0
    # hand-computed: exp(-(S - 1)/0.25) for S = 3, 1, 2
    e = np.exp(-np.array([2.0, 0.0, 1.0]) / 0.25)
    np.testing.assert_allclose(w[:3].numpy(), e / e.sum(), rtol=1e-5)


def test_all_rejected_least_risk_fallback_is_finite_and_clamped():
    cfg = MppiConfig(K=50, T=10, fallback_keep=5)
    m = Mppi(cfg, "cpu", torch.Generator().manual_seed(2))
    u, _ = m.sample()
    risk = torch.rand(50, 10, generator=torch.Generator().manual_seed(3))
    cost = torch.rand(50)
    u0, u_star, w, flag = m.update(u, cost, torch.ones(50, dtype=torch.bool), risk)
    assert flag and torch.isfinite(u0).all()
    keep = torch.topk(risk.max(1).values, 5, largest=False).indices
    assert set(torch.nonzero(w).flatten().tolist()) <= set(keep.tolist())
    assert float(w.sum()) == pytest.approx(1.0, abs=1e-6)
    assert cfg.v_min <= float(u0[0]) <= cfg.v_max and abs(float(u0[1])) <= cfg.w_max


def test_all_rejected_fallback_prefers_rollouts_clear_of_lethal_cells():
    """The wall trap: the five least-risk rollouts all touch a lethal cell (they hug the
    wall, away from the pedestrians). The fallback keeps the least-risk rollouts among the
    clear ones instead (5, 6, 7, 8, 9 here), and only when fewer than fallback_keep are clear
    fills up with colliding ones, which the softmin then weights at exp(-1e4 / 0.25) = 0."""
    cfg = MppiConfig(K=20, T=10, fallback_keep=5)
    m = Mppi(cfg, "cpu", torch.Generator().manual_seed(2))
    u, _ = m.sample()
    worst = torch.arange(20, dtype=torch.float32) / 40.0  # rollout k: worst-step risk k / 40
    risk = worst[:, None].expand(20, 10).clone()
    collide = torch.arange(20) < 5
    cost = torch.where(collide, torch.full((20,), 1.0e4), torch.ones(20))
    _, _, w, flag = m.update(u, cost, torch.ones(20, dtype=torch.bool), risk, collide)
    assert flag and set(torch.nonzero(w).flatten().tolist()) == {5, 6, 7, 8, 9}
    # only two clear rollouts: they share all the weight
    collide = torch.arange(20) < 18
    cost = torch.where(collide, torch.full((20,), 1.0e4), torch.ones(20))
    _, _, w, _ = m.update(u, cost, torch.ones(20, dtype=torch.bool), risk, collide)
    assert set(torch.nonzero(w).flatten().tolist()) == {18, 19}
    assert float(w[18]) == pytest.approx(0.5, abs=1e-6)


def test_braking_sequence_decelerates_within_limits():
    cfg = MppiConfig(T=10)
    seq = braking_sequence(torch.tensor([1.0, -1.0]), cfg)
    torch.testing.assert_close(seq[0], torch.tensor([1.0 - cfg.a_max * cfg.dt, -1.0 + cfg.alpha_max * cfg.dt]))
    assert float(seq[-1].abs().max()) == 0.0


def test_sampling_is_reproducible_with_the_same_generator():
    a = Mppi(MppiConfig(K=32, T=8), "cpu", torch.Generator().manual_seed(7)).sample()[0]
    b = Mppi(MppiConfig(K=32, T=8), "cpu", torch.Generator().manual_seed(7)).sample()[0]
    torch.testing.assert_close(a, b)


def test_bad_mppi_values_are_one_line_errors():
    with pytest.raises(ValueError, match="controller.mppi.K"):
        MppiConfig(K=-5)
    with pytest.raises(ValueError, match="temperature"):
        MppiConfig(temperature=0.0)


# --------------------------------------------------------------------------- critics

def _batch(states, controls=None, obstacles=None, goal=(38.0, 3.0)):
    K, T1, _ = states.shape
    controls = torch.zeros(K, T1 - 1, 2) if controls is None else controls
    inp = PlannerInput(PoseBelief(np.zeros(3), np.zeros((3, 3))),
                       torch.zeros(0, 2) if obstacles is None else obstacles)
    return RolloutBatch(states=states, controls=controls, noise=controls.clone(), nominal=torch.zeros(T1 - 1, 2),
                        noise_std=torch.tensor([0.2, 0.4]), dt=0.1, inp=inp, goal=torch.tensor(goal),
                        robot_cov=torch.zeros(T1, 2, 2), reject=torch.zeros(K, dtype=torch.bool))


def _critic(name, **params):
    c = CRITICS[name](**params)
    c.walls = torch.as_tensor(CorridorMap.rectangle(40, 6).walls, dtype=torch.float32)
    return c


def test_goal_critic_active_only_near_goal():
    far = torch.tensor([[[30.0, 3.0, 0.0], [31.0, 3.0, 0.0]]])
    near = torch.tensor([[[37.0, 3.0, 0.0], [37.5, 3.0, 0.0]]])
    c = _critic("goal", weight=5.0, threshold_to_consider=1.4)
    assert float(c.score(_batch(far))[0]) == 0.0
    assert float(c.score(_batch(near))[0]) == pytest.approx(2.5)


def test_prefer_forward_penalises_reverse():
    s = torch.zeros(1, 3, 3)
    u = torch.tensor([[[-0.2, 0.0], [0.5, 0.0]]])
    assert float(_critic("prefer_forward", weight=5.0).score(_batch(s, u))[0]) == pytest.approx(5.0 * 0.2 * 0.1)
    # off within threshold_to_consider (0.5 m) of the goal (38, 3): the robot 0.4 m from it
    near = torch.tensor([[[37.6, 3.0, 0.0]] * 3])
    assert float(_critic("prefer_forward", weight=5.0, threshold_to_consider=0.5).score(_batch(near, u))[0]) == 0.0


def test_goal_angle_critic_hand_computed():
    """Nav2 GoalAngleCritic: weight * mean_t |yaw_t - goal yaw| (shortest angle) over the
    rollout's T poses after the first, only within threshold_to_consider of the goal."""
    c = _critic("goal_angle", weight=3.0, threshold_to_consider=0.5)
    s = torch.tensor([[[37.7, 3.0, 0.0], [37.8, 3.0, 0.5], [37.9, 3.0, -1.0]],
                      [[37.7, 3.0, 0.0], [37.8, 3.0, 3.0], [37.9, 3.0, -3.0]]])
    b = _batch(s)
    b.goal_yaw = 0.0
    got = c.score(b)
    # row 0: (0.5 + 1.0) / 2 * 3; row 1 against goal yaw 0: (3.0 + 3.0) / 2 * 3
    assert got.tolist() == pytest.approx([2.25, 9.0], rel=1e-6)
    b.goal_yaw = math.pi  # row 1 wraps: |3 - pi| and |-3 - pi + 2 pi| = pi - 3 each
    assert float(c.score(b)[1]) == pytest.approx(3.0 * (math.pi - 3.0), rel=1e-5)
    far = _batch(s + torch.tensor([-1.0, 0.0, 0.0]))  # 1.3 m from the goal: off
    far.goal_yaw = 0.0
    assert c.score(far).tolist() == [0.0, 0.0]
    assert _critic("goal_angle").score(_batch(s)).tolist() == [0.0, 0.0]  # no goal yaw: off


def test_goal_heading_from_pose_or_plan():
    from ducct.planning.controller import goal_heading
    assert goal_heading([38.0, 3.0], [[2.0, 3.0], [38.0, 3.0]]) == 0.0
    assert goal_heading([38.0, 3.0, 1.2], [[2.0, 3.0], [38.0, 3.0]]) == pytest.approx(1.2)
    assert goal_heading([3.0, 5.0], [[2.0, 3.0], [3.0, 3.0], [3.0, 5.0]]) == pytest.approx(math.pi / 2)


# nav2_bringup's CostCritic and local costmap, a 0.35 m pedestrian body
_COSTMAP = dict(weight=3.81, include_pedestrians=True, inflation_radius=0.7, cost_scaling=3.0, inscribed_radius=0.22,
                obstacle_radius=0.35, obstacle_max_range=2.5, collision_cost=1e6, critical_cost=300.0,
                near_collision_cost=253, near_goal_distance=1.0, trajectory_point_step=2, window_size=3.0,
                track_unknown_space=False)


def _states(robot, checked, step=2):
    """One rollout from ``robot`` (x, y) whose checked points (states 1, 1 + step, ...) are
    ``checked``; the points in between stay at the robot."""
    n = len(checked)
    s = torch.tensor([[robot[0], robot[1], 0.0]]).repeat(1 + step * n, 1)
    for j, (x, y) in enumerate(checked):
        s[1 + step * j, :2] = torch.tensor([x, y])
    return s[None]


def test_costmap_nav2_cost_values_by_hand():
    """Nav2's CostCritic on bringup's values, by hand. Two checked points (T = 4, point
    step 2: states 1 and 3), scale = 3.81 / 254 / 2 = 0.0075. A point's cost is the
    inflation layer's floor(252 exp(-3 (d - 0.22))) at surface distance d (the pedestrian at
    (10, 3) has a 0.35 m body), lethal within 0.22 m of the surface, i.e. 0.57 m of the
    pedestrian's centre."""
    c = _critic("costmap", **_COSTMAP)
    ped = torch.tensor([[10.0, 3.0]])
    scale = 3.81 / 254.0 / 2.0

    def cost(robot, pts, obstacles=ped, critic=c, goal=(38.0, 3.0)):
        return float(critic.score(_batch(_states(robot, pts), obstacles=obstacles, goal=goal))[0])

    # 0.8 m from the centre (surface 0.45): floor(252 e^{-0.69}) = floor(126.40) = 126; 1.1 m: free
    assert cost((8.5, 3.0), [(9.2, 3.0), (8.9, 3.0)]) == pytest.approx(scale * 126, rel=1e-6)
    # 0.58 m (surface 0.23): floor(252 e^{-0.03}) = 244, not lethal; 0.56 m: lethal
    assert cost((8.5, 3.0), [(9.42, 3.0), (8.9, 3.0)]) == pytest.approx(scale * 244, rel=1e-6)
    assert cost((8.5, 3.0), [(9.44, 3.0), (8.9, 3.0)]) == pytest.approx(scale * 1e6, rel=1e-6)
    # the old 0.8 m zone is not lethal any more: 0.7 m from the centre costs floor(252 e^{-0.39}) = 170
    assert cost((8.5, 3.0), [(9.3, 3.0), (9.3, 3.0)]) == pytest.approx(scale * 2 * 170, rel=1e-6)
    # a wall: y = 0.5 is 0.5 m from the wall y = 0: floor(252 e^{-0.84}) = 108; y = 1 is beyond 0.7 m
    assert cost((5.0, 1.0), [(5.0, 0.5), (5.0, 1.0)], obstacles=None) == pytest.approx(scale * 108, rel=1e-6)
    # near_collision_cost 200: 244 >= 200 adds critical_cost 300 instead
    c200 = _critic("costmap", **{**_COSTMAP, "near_collision_cost": 200})
    assert cost((8.5, 3.0), [(9.42, 3.0), (8.9, 3.0)], critic=c200) == pytest.approx(scale * 300, rel=1e-6)
    # within near_goal_distance (1 m) of the goal: no inflation cost, collisions still count
    assert cost((9.3, 3.0), [(9.42, 3.0), (9.3, 3.0)], goal=(10.2, 3.0)) == 0.0
    assert cost((9.3, 3.0), [(9.44, 3.0), (9.3, 3.0)], goal=(10.2, 3.0)) == pytest.approx(scale * 1e6, rel=1e-6)


def test_costmap_rolling_window_and_marking_range():
    """Outside bringup's 3 m x 3 m rolling window around the robot a point is 255 (no
    information): a collision, as the local costmap does not track unknown space; with
    track_unknown_space it adds critical_cost (255 >= near_collision_cost). A pedestrian
    whose surface is beyond obstacle_max_range (2.5 m) of the robot is not marked."""
    c = _critic("costmap", **_COSTMAP)
    scale = 3.81 / 254.0 / 2.0
    b = _batch(_states((5.0, 3.0), [(6.49, 3.0), (6.51, 3.0)]))
    b2 = _batch(_states((5.0, 3.0), [(6.49, 3.0), (5.0, 4.49)]))
    assert float(c.score(b)[0]) == pytest.approx(scale * 1e6, rel=1e-6) and bool(b.collide[0])
    assert float(c.score(b2)[0]) == 0.0 and not bool(b2.collide[0])
    unknown = _critic("costmap", **{**_COSTMAP, "track_unknown_space": True})
    assert float(unknown.score(_batch(_states((5.0, 3.0), [(6.49, 3.0), (6.51, 3.0)])))[0]) == pytest.approx(
        scale * 300, rel=1e-6)
    # surface 2.65 m from the robot: not marked, although the point is inside the body
    wide = {**_COSTMAP, "window_size": 100.0}
    ped = torch.tensor([[8.0, 3.0]])
    pts = _states((5.0, 3.0), [(7.9, 3.0), (5.0, 3.0)])
    assert float(_critic("costmap", **wide).score(_batch(pts, obstacles=ped))[0]) == 0.0
    seen = _critic("costmap", **{**wide, "obstacle_max_range": 100.0})
    assert float(seen.score(_batch(pts, obstacles=ped))[0]) == pytest.approx(scale * 1e6, rel=1e-6)


def test_cpu_overshoot_pass_equals_the_torch_ops():
    """Nav2's diff-drive ConstraintCritic term from the CPU pass equals the torch ops'
    bitwise (NaN, inf and signed zeros included); by hand: v = 1.5 over v_max 1 by 0.5,
    v = -0.5 under v_min -0.3 by 0.2, omega is not looked at."""
    from ducct.planning.critics.nav import ConstraintParams, overshoot

    p = ConstraintParams(v_max=1.0, v_min=-0.3)
    g = torch.Generator().manual_seed(5)
    u = torch.randn(50, 40, 2, generator=g) * torch.tensor([0.6, 1.2])
    u[0, 0, 0], u[1, 1, 1], u[2, 2, 0] = float("nan"), float("inf"), -float("inf")
    got = overshoot(u, p)
    ref = torch.relu(u[..., 0] - p.v_max) + torch.relu(p.v_min - u[..., 0])
    torch.testing.assert_close(got, ref, rtol=0, atol=0, equal_nan=True)
    assert torch.equal(torch.signbit(got), torch.signbit(ref)) and int(got.isnan().sum()) == 1
    hand = overshoot(torch.tensor([[[1.5, 0.0], [-0.5, 0.0], [0.0, -2.0]]]), p)
    assert hand[0].tolist() == pytest.approx([0.5, 0.2, 0.0], abs=1e-6)


def test_constraint_critic_penalises_sampled_speed_beyond_v_max():
    """weight 4 * sum_t overshoot * dt (dt = 0.1 here): v = 1.2 for two steps over v_max 1."""
    c = _critic("constraint", weight=4.0, v_max=1.0, v_min=-0.3)
    u = torch.tensor([[[1.2, 0.0], [1.2, 3.0]], [[0.9, 0.0], [-0.2, 0.0]]])
    assert c.score(_batch(torch.zeros(2, 3, 3), u)).tolist() == pytest.approx([4.0 * 0.4 * 0.1, 0.0], abs=1e-6)


@pytest.mark.parametrize("track_unknown,near_goal", [(False, False), (True, False), (False, True)])
def test_cpu_point_cost_pass_equals_the_torch_ops(track_unknown, near_goal, monkeypatch):
    """The costmap's per-point terms and lethal flags from the CPU pass equal the torch ops'
    (NaN / inf distances, points on the window's edges and the two radii themselves
    included); by hand: 253 (lethal) at the inscribed radius, floor(252 e^{-3 (0.5 - 0.22)})
    = 108 at 0.5 m, 0 beyond the inflation radius and for NaN, 255 outside the window."""
    from ducct.planning.critics import nav
    from ducct.planning.critics.nav import point_costs

    g = torch.Generator().manual_seed(3)
    d = torch.rand(60, 20, generator=g) + 0.21  # about a third of the rows reach the lethal zone
    d[1, 2], d[3, 4], d[5, 6], d[7, 8], d[9, 9] = float("nan"), float("inf"), -float("inf"), 0.22, 0.7
    pts = torch.rand(60, 20, 2, generator=g) * 2.9 - 1.45  # inside the window [-1.5, 1.5)^2 ...
    pts[10, 0], pts[11, 0] = torch.tensor([-1.5, -1.5]), torch.tensor([1.5, 0.0])  # ... on its edges
    pts[20:25, 3] = torch.tensor([1.6, -1.7])  # ... and outside
    window = torch.tensor([-1.5, -1.5, 1.5, 1.5])
    args = (0.22, 0.7, 3.0, window, track_unknown, 300.0, 253.0, near_goal)
    added, collide = point_costs(d, pts, *args)
    with monkeypatch.context() as m:  # the torch branch (every device but a CPU in float32)
        m.setattr(nav, "cpu_pass", lambda x: False)
        ref_added, ref_collide = point_costs(d, pts, *args)
    torch.testing.assert_close(added, ref_added, rtol=0, atol=0)
    assert torch.equal(collide, ref_collide) and 0 < int(collide.sum()) < 60
    inside = torch.zeros(1, 5, 2)
    inside[0, 4] = torch.tensor([2.0, 0.0])
    hand, hit = point_costs(torch.tensor([[0.22, 0.5, 0.8, float("nan"), 0.5]]), inside, *args)
    # 253 and 255 are >= near_collision_cost 253: critical_cost; 255 collides unless tracking unknown
    assert hand[0].tolist() == [300.0, 0.0 if near_goal else 108.0, 0.0, 0.0, 300.0] and bool(hit[0])
    _, hit = point_costs(torch.tensor([[0.5, 0.5]]), torch.tensor([[[0.0, 0.0], [2.0, 0.0]]]), *args)
    assert bool(hit[0]) == (not track_unknown)


@pytest.mark.parametrize("n_obstacles", [0, 1, 7])
def test_cpu_obstacle_distance_pass_equals_the_torch_ops(n_obstacles):
    """The CPU pass of the costmap's distance (compiled) and the torch ops (every other
    device, and inside a compiled kernel) agree bitwise on strided rollout views, NaN and
    inf points included; by hand: 0.5 m above the wall y = 0, and 1.0 - 0.5 m from a
    pedestrian's disk."""
    from ducct.planning.critics.nav import _obstacle_distance_torch, obstacle_distance

    walls = [(0.0, 0.0, 20.0, 0.0, 1.0 / 400.0), (0.0, 6.0, 20.0, 0.0, 1.0 / 400.0), (20.0, 0.0, 0.0, 6.0, 1.0 / 36.0)]
    g = torch.Generator().manual_seed(n_obstacles)
    states = torch.rand(50, 13, 3, generator=g) * torch.tensor([22.0, 7.0, 3.0]) - 1.0
    states[3, 4, 0], states[5, 6, 1], states[7, 8, 0] = float("nan"), float("inf"), -float("inf")
    pts = states[:, 1:, :2]  # the critic's strided view
    obs = torch.rand(n_obstacles, 2, generator=g) * torch.tensor([20.0, 6.0])
    got = obstacle_distance(pts, walls, obs, 0.5)
    assert got.shape == (50, 12) and int(got.isnan().sum()) == 3
    torch.testing.assert_close(got, _obstacle_distance_torch(pts, walls, obs, 0.5), rtol=0, atol=0, equal_nan=True)
    hand = obstacle_distance(torch.tensor([[[5.0, 0.5], [5.0, 3.0]]]), walls, torch.tensor([[6.0, 3.0]]), 0.5)
    assert hand.flatten().tolist() == pytest.approx([0.5, 0.5])


def test_costmap_skips_obstacles_beyond_reach_without_changing_its_cost():
    """The costmap's CPU pass leaves out the detections whose surface is farther than the
    inflation radius from the rollouts' bounding box. Its cost and collision flags are then
    bitwise those of the exact distances (reach = inf), NaN and inf points included, on
    scenes with detections just inside, just outside and far beyond the cut; the distances
    up to the reach are exact, and one beyond it grows (a far detection left out)."""
    from ducct.planning.critics.nav import obstacle_distance, point_costs

    walls = [(0.0, 0.0, 40.0, 0.0, 1.0 / 1600.0), (0.0, 6.0, 40.0, 0.0, 1.0 / 1600.0)]
    inscribed, inflation, r = 0.3, 0.7, 0.5
    n_skipped_any = 0
    for seed in range(40):
        g = torch.Generator().manual_seed(seed)
        states = torch.rand(60, 11, 3, generator=g) * torch.tensor([2.0, 2.0, 3.0]) + torch.tensor([9.0, 2.0, 0.0])
        if seed % 4 == 0:
            states[1, 2, 0], states[2, 3, 1] = float("nan"), float("inf") if seed % 8 == 0 else float("nan")
        pts = states[:, 1:, :2]
        lo = torch.nan_to_num(pts, nan=1e9).amin(dim=(0, 1))  # the box of the finite points
        # detections around the box at gaps 0 .. 3 m from it, some within 1e-3 m of the cut
        gap = torch.rand(12, generator=g) * 3.0
        gap[:3] = inflation + r + torch.tensor([-1e-3, 1e-3, 0.011])
        obs = torch.stack((lo[0] - gap, 2.0 + torch.rand(12, generator=g) * 2.0), dim=1)
        exact = obstacle_distance(pts, walls, obs, r)
        cut = obstacle_distance(pts, walls, obs, r, reach=inflation)
        near = exact <= inflation
        assert torch.equal(cut[near], exact[near]) and bool((cut[~near & ~exact.isnan()] > inflation).all())
        # the detections beyond the cut alone: all left out (the walls' distances remain),
        # where their exact distances are often nearer than the walls
        beyond = obs[gap > inflation + r + 0.0105]
        walls_only = obstacle_distance(pts, walls, obs[:0], r)
        assert torch.equal(obstacle_distance(pts, walls, beyond, r, reach=inflation).nan_to_num(),
                           walls_only.nan_to_num())
        n_skipped_any += int(not torch.equal(obstacle_distance(pts, walls, beyond, r).nan_to_num(),
                                             walls_only.nan_to_num()))
        window = torch.tensor([-1e9, -1e9, 1e9, 1e9])
        args = (inscribed, inflation, 3.0, window, False, 300.0, 253.0, False)
        for a, b in zip(point_costs(cut, pts, *args), point_costs(exact, pts, *args)):
            assert torch.equal(a, b)
    assert n_skipped_any > 30  # ... so leaving them out is visible beyond the reach
    # by hand: a detection 5 m beyond the box is left out, one 0.6 m from a point is kept
    pts = torch.tensor([[[10.0, 3.0], [10.5, 3.0]]])
    far, kept = torch.tensor([[16.0, 3.0]]), torch.tensor([[11.6, 3.0]])
    assert obstacle_distance(pts, walls, far, r, reach=inflation).flatten().tolist() == pytest.approx([3.0, 3.0])
    assert obstacle_distance(pts, walls, kept, r, reach=inflation).flatten().tolist() == pytest.approx([1.1, 0.6])


def test_every_rollout_in_collision_retries_then_brakes():
    # a detection 0.4 m ahead of the robot: every rollout point lies within the 0.8 m lethal
    # zone (inscribed 0.3 + obstacle 0.5), so the costmap critic sets batch.failed; the
    # controller resets and resamples retry_attempt_limit = 3 times, then commands the first
    # braking step from u_prev = (0.8, 0.5): (0.8 - 2.5 * 0.05, 0.5 - 3.2 * 0.05) = (0.675, 0.34)
    from ducct.planning.controller import Controller, ControllerConfig
    costmap = {"weight": 3.81, "include_pedestrians": True, "inflation_radius": 0.7, "cost_scaling": 3.0,
               "inscribed_radius": 0.3, "obstacle_radius": 0.5, "collision_cost": 1e4}
    cfg = ControllerConfig(mppi=MppiConfig(K=32, T=8, retry_attempt_limit=3), critics={"costmap": costmap})
    c = Controller(cfg, CorridorMap.rectangle(40, 6), [38.0, 3.0], [[2.0, 3.0], [38.0, 3.0]],
                   generator=torch.Generator().manual_seed(0))
    c.mppi.u_prev = torch.tensor([0.8, 0.5])
    c.mppi.u_nominal[:] = torch.tensor([0.8, 0.5])
    inp = PlannerInput(PoseBelief(np.array([10.0, 3.0, 0.0]), np.zeros((3, 3))), torch.tensor([[10.4, 3.0]]))
    u0, rec = c.step(inp)
    assert rec.failed and rec.retries == 3 and np.isnan(rec.p_exec)
    np.testing.assert_allclose(u0, [0.675, 0.34], atol=1e-6)
    assert float(c.mppi.u_nominal.abs().max()) == 0.0  # restarts from a zero warm start
    # far from it nothing fails and nothing is retried
    u0, rec = c.step(PlannerInput(inp.belief, torch.tensor([[20.0, 3.0]])))
    assert not rec.failed and rec.retries == 0


def test_nonfinite_rows_finds_exactly_the_bad_rows_and_survives_overflow():
    """The controller's non-finite check: None when all is finite, even when a sum
    overflows (finite 3e38 entries: the per-row fallback finds no bad row); else the rows
    with a NaN or an inf in any array."""
    from ducct.planning.controller import _nonfinite_rows

    g = torch.Generator().manual_seed(3)
    states, risk, cost = torch.randn(6, 5, 3, generator=g), torch.rand(6, 4, generator=g), torch.randn(6, generator=g)
    assert _nonfinite_rows(cost, states, None, risk) is None
    big = torch.full((6, 4), 3e38)
    assert not torch.isfinite(big.sum()) and _nonfinite_rows(big) is None
    states[1, 2, 0] = float("nan")
    risk[4, 3] = float("inf")
    cost[5] = -float("inf")
    assert _nonfinite_rows(cost, states, risk).tolist() == [False, True, False, False, True, True]


def test_set_warm_start_after_a_step_gives_writable_copies():
    """Controller.step runs under inference mode, so the warm start it leaves cannot be
    written in place from outside; set_warm_start installs ordinary copies."""
    from ducct.planning.controller import Controller, ControllerConfig
    c = Controller(ControllerConfig(mppi=MppiConfig(K=16, T=6)), CorridorMap.rectangle(40, 6), [38.0, 3.0],
                   [[2.0, 3.0], [38.0, 3.0]], generator=torch.Generator().manual_seed(0))
    c.step(PlannerInput(PoseBelief(np.array([10.0, 3.0, 0.0]), np.zeros((3, 3))), torch.zeros(0, 2)))
    assert c.mppi.u_nominal.is_inference()
    with pytest.raises(RuntimeError, match="Inplace update to inference tensor"):
        c.mppi.u_nominal[:] = 0.0
    cruise = torch.tensor([0.8, 0.1])
    c.mppi.set_warm_start(cruise, cruise)
    assert not c.mppi.u_nominal.is_inference() and c.mppi.u_nominal.shape == (6, 2)
    assert torch.equal(c.mppi.u_nominal, cruise.expand(6, 2)) and torch.equal(c.mppi.u_prev, cruise)
    c.mppi.u_nominal[0, 0] = 0.5  # writable, and not an alias of the argument
    assert float(cruise[0]) == pytest.approx(0.8)


def test_colliding_survivors_fallback_picks_among_the_clear_rollouts():
    """The wall trap of DRA's aborts: the chance constraint keeps only rollouts 0-2, and all
    three enter a lethal cell (collision cost 750); 3-9 are rejected but clear. ``keep``
    weights the colliding survivors; ``fallback`` treats them as all rejected and the
    fallback keeps the least-risk clear rollouts (3 and 4 with fallback_keep 2)."""
    K = 10
    reject = torch.arange(K) >= 3
    collide = torch.arange(K) < 3
    risk = (torch.arange(K, dtype=torch.float32) / 20.0)[:, None].expand(K, 10).clone()
    cost = torch.where(collide, torch.full((K,), 750.0), torch.ones(K))
    for mode, want, flag_want in (("keep", {0, 1, 2}, False), ("fallback", {3, 4}, True)):
        m = Mppi(MppiConfig(K=K, T=10, fallback_keep=2, colliding_survivors=mode), "cpu", torch.Generator().manual_seed(2))
        u, _ = m.sample()
        _, _, w, flag = m.update(u, cost, reject, risk, collide)
        assert set(torch.nonzero(w).flatten().tolist()) == want and flag == flag_want, mode
    # a clear survivor: nothing changes in either mode
    m = Mppi(MppiConfig(K=K, T=10, fallback_keep=2, colliding_survivors="fallback"), "cpu", torch.Generator().manual_seed(2))
    u, _ = m.sample()
    _, _, w, flag = m.update(u, cost, torch.arange(K) >= 4, risk, collide)  # rollout 3 survives and is clear
    assert not flag and float(w[3]) == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(ValueError, match="colliding_survivors"):
        MppiConfig(colliding_survivors="ignore")
