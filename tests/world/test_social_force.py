"""Social-force values against hand computations with concrete numbers (docs/pedestrians.md)."""

import math

import numpy as np
import pytest

from sim.world.social_force import (
    SocialForceConfig,
    cap_speed,
    desired_force,
    nearest_wall_point,
    obstacle_force,
    social_force,
    social_force_on_agents,
    social_force_pair,
    substep_velocities,
    total_force,
)

CFG = SocialForceConfig()  # factor 5.0, lambda 2, gamma 0.35, n 2, n' 3


def _pair(me_p, me_v, o_p, o_v, factor=5.0, swap=False):
    return social_force_pair(
        np.array(me_p, float), np.array(me_v, float), np.array(o_p, float), np.array(o_v, float),
        factor, 2.0, 0.35, 2.0, 3.0, evaluator_atan2_swap=swap,
    )


# --- hand computations -------------------------------------------------------------
# A: me (0,0) v (1,0); other (2,0) v (-1,0) (head-on)
#    e = (1,0); D = 2*((1,0)-(-1,0)) + (1,0) = (5,0); t = (1,0); theta = 0 - 0 = 0
#    B = 0.35*5 = 1.75; f_v = -exp(-2/1.75 - 0) = -0.318907; f_theta = -sign(0)*... = 0
#    F = 5 * (-0.318907) * (1,0) = (-1.594533, 0)
F_A = (-5.0 * math.exp(-2.0 / 1.75), 0.0)

# B: me (0,0) v (1,0); other (2,1) v (0,0)
#    |d| = sqrt(5) = 2.236068; e = (0.894427, 0.447214)
#    D = 2*(1,0) + e = (2.894427, 0.447214); |D| = 2.928773; t = (0.988273, 0.152697)
#    theta = atan2(0.447214, 0.894427) - atan2(0.152697, 0.988273) = 0.463648 - 0.153297 = 0.310351
#    B = 0.35*2.928773 = 1.025070
#    f_v = -exp(-2.236068/1.025070 - (3*1.025070*0.310351)^2) = -exp(-2.181378 - 0.911055) = -0.045400
#    f_th = -exp(-2.181378 - (2*1.025070*0.310351)^2) = -exp(-2.181378 - 0.404913) = -0.075305
#    F = 5*(f_v*t + f_th*(-t_y, t_x))
#      = 5*(-0.045400*0.988273 + 0.075305*0.152697, -0.045400*0.152697 - 0.075305*0.988273)
#      = (-0.166842, -0.406770)
_e = (2 / math.sqrt(5), 1 / math.sqrt(5))
_D = (2 + _e[0], _e[1])
_L = math.hypot(*_D)
_t = (_D[0] / _L, _D[1] / _L)
_th = math.atan2(_e[1], _e[0]) - math.atan2(_t[1], _t[0])
_B = 0.35 * _L
_fv = -math.exp(-math.sqrt(5) / _B - (3 * _B * _th) ** 2)
_fth = -math.exp(-math.sqrt(5) / _B - (2 * _B * _th) ** 2)
F_B_steps = (5 * (_fv * _t[0] - _fth * _t[1]), 5 * (_fv * _t[1] + _fth * _t[0]))
F_B = (-0.166842, -0.406770)


def test_hand_numbers_are_self_consistent():
    assert F_B_steps == pytest.approx(F_B, abs=2e-6)
    assert _th == pytest.approx(0.310351, abs=1e-6)


def test_pair_head_on():
    assert _pair((0, 0), (1, 0), (2, 0), (-1, 0)) == pytest.approx(F_A, abs=1e-9)
    # mirrored: the other agent is pushed the other way
    assert _pair((2, 0), (-1, 0), (0, 0), (1, 0)) == pytest.approx((-F_A[0], 0.0), abs=1e-9)


def test_pair_oblique_theta_nonzero():
    F = _pair((0, 0), (1, 0), (2, 1), (0, 0))
    assert F == pytest.approx(F_B, abs=2e-6)
    # pushed back and to the right (away from the agent ahead-left)
    assert F[0] < 0 and F[1] < 0


def test_three_agents_total_is_sum_of_pairs():
    pos = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]])
    vel = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    F = social_force(pos, vel, CFG)
    # agent 0: A + B by hand
    assert F[0] == pytest.approx((F_A[0] + F_B[0], F_A[1] + F_B[1]), abs=2e-6)
    # agent 1 from agent 0: the mirror of A, (+1.594533, 0); from agent 2 (me (2,0) v(-1,0),
    # other (2,1) v 0): e = (0,1); D = 2*(-1,0) + (0,1) = (-2,1); |D| = sqrt5; t = (-2,1)/sqrt5
    # theta = pi/2 - atan2(1,-2) = 1.570796 - 2.677945 = -1.107149; B = 0.35*sqrt5 = 0.782624
    L = math.sqrt(5.0)
    t = (-2 / L, 1 / L)
    th = math.pi / 2 - math.atan2(1, -2)
    B = 0.35 * L
    fv = -math.exp(-1.0 / B - (3 * B * th) ** 2)
    fth = +1.0 * math.exp(-1.0 / B - (2 * B * th) ** 2)  # -sign(theta) = +1
    F12 = (5 * (fv * t[0] - fth * t[1]), 5 * (fv * t[1] + fth * t[0]))
    assert th == pytest.approx(-1.107149, abs=1e-6)
    assert F[1] == pytest.approx((-F_A[0] + F12[0], F12[1]), abs=1e-9)


def test_evaluator_swap_differs_and_matches_hand():
    # evaluator: theta = atan2(e_y, e_x) - atan2(t_x, t_y) = 0.463648 - 1.417499 = -0.953852
    th = math.atan2(_e[1], _e[0]) - math.atan2(_t[0], _t[1])
    fv = -math.exp(-math.sqrt(5) / _B - (3 * _B * th) ** 2)
    fth = +math.exp(-math.sqrt(5) / _B - (2 * _B * th) ** 2)
    F_swap = (5 * (fv * _t[0] - fth * _t[1]), 5 * (fv * _t[1] + fth * _t[0]))
    assert th == pytest.approx(-0.953852, abs=1e-6)
    got = _pair((0, 0), (1, 0), (2, 1), (0, 0), swap=True)
    assert got == pytest.approx(F_swap, abs=1e-9)
    assert np.linalg.norm(got) < 0.1 * np.linalg.norm(F_B)


def test_sf_metric_robot_on_agents():
    # robot at (2,1) still; agent at (0,0) moving (1,0): the oblique case B with factor 2.1
    mags = social_force_on_agents(np.array([2.0, 1.0]), np.zeros(2), np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]]))
    assert mags.shape == (1,)
    assert mags[0] == pytest.approx(2.1 / 5.0 * math.hypot(*F_B), abs=2e-6)  # = 0.42 * 0.439657
    assert mags[0] == pytest.approx(0.184656, abs=2e-6)
    # coincident robot and agent: zero, not NaN
    z = social_force_on_agents(np.zeros(2), np.zeros(2), np.zeros((1, 2)), np.zeros((1, 2)))
    assert z[0] == 0.0
    assert social_force_on_agents(np.zeros(2), np.zeros(2), np.zeros((0, 2)), np.zeros((0, 2))).shape == (0,)


def test_desired_force():
    # pos (0,0), v (0.5,0), goal (3,4), v0 1: e = (0.6,0.8)
    # F = 2 * ((0.6,0.8) - (0.5,0)) / 0.5 = (0.4, 3.2)
    F = desired_force(np.array([[0.0, 0.0]]), np.array([[0.5, 0.0]]), np.array([[3.0, 4.0]]), 1.0, CFG)
    assert F[0] == pytest.approx((0.4, 3.2), abs=1e-12)
    # inside the goal radius (0.141 < 0.3): F = -v / 0.5 = (-1.0, -0.4)
    F = desired_force(np.array([[0.0, 0.0]]), np.array([[0.5, 0.2]]), np.array([[0.1, 0.1]]), 1.0, CFG)
    assert F[0] == pytest.approx((-1.0, -0.4), abs=1e-12)


def test_obstacle_force_wall_and_robot():
    """lightsfm since 187f677: the obstacle-point forces summed, r = Agent::radius 0.35."""
    walls = np.array([[0.0, 0.0, 40.0, 0.0], [40.0, 0.0, 40.0, 6.0], [40.0, 6.0, 0.0, 6.0], [0.0, 6.0, 0.0, 0.0]])
    pos = np.array([[5.0, 0.6]])
    assert nearest_wall_point(pos, walls)[0] == pytest.approx((5.0, 0.0))
    assert CFG.agent_radius == 0.35 and CFG.obstacle_aggregation == "sum"
    # wall point (5,0): d = 0.6 - 0.35 = 0.25 -> 10 exp(-0.25 / 0.2) = 2.865048 along +y
    # robot (5.5,0.6): d = 0.5 - 0.35 = 0.15 -> 10 exp(-0.15 / 0.2) = 4.723666 along -x
    fw, fr = 2.865048, 4.723666
    f = total_force(pos, np.zeros((1, 2)), np.array([[30.0, 0.6]]), 1.0, walls, np.array([5.5, 0.6]),
                    CFG.agent_radius, CFG)
    assert f.obstacle[0] == pytest.approx((-fr, fw), abs=1e-6)  # lightsfm: summed
    assert f.social[0] == pytest.approx((0.0, 0.0))
    assert f.total[0] == pytest.approx(f.desired[0] + f.obstacle[0])
    # lightsfm before 187f677 (kept as an option): divided by the number of points (2)
    mean = total_force(pos, np.zeros((1, 2)), np.array([[30.0, 0.6]]), 1.0, walls, np.array([5.5, 0.6]),
                       CFG.agent_radius, SocialForceConfig(obstacle_aggregation="mean"))
    assert mean.obstacle[0] == pytest.approx((-fr / 2, fw / 2), abs=1e-6)
    # the array API with an explicit radius 0.25 (the body): d = 0.35, 0.25 -> 10 e^-1.75, 10 e^-1.25
    summed = obstacle_force(pos, np.array([[[5.0, 0.0], [5.5, 0.6]]]), 0.25, CFG)
    assert summed[0] == pytest.approx((-2.865048, 1.737739), abs=1e-6)
    # corner: nearest of the two walls
    assert nearest_wall_point(np.array([[0.3, 0.5]]), walls)[0] == pytest.approx((0.0, 0.5))


def test_cap_speed():
    v = cap_speed(np.array([[3.0, 4.0], [0.3, 0.4], [0.0, 0.0]]), 1.5)
    assert v[0] == pytest.approx((0.9, 1.2))
    assert v[1] == pytest.approx((0.3, 0.4))
    assert v[2] == pytest.approx((0.0, 0.0))


@pytest.mark.parametrize("agg", ["mean", "sum"])
def test_substep_velocities_is_total_force_then_cap_bitwise(agg):
    """The world's fused sub-step equals the array API's two steps to the last bit, so
    the compiled path changed no logged trajectory (random crowd, capped and uncapped)."""
    rng = np.random.default_rng(5)
    cfg = SocialForceConfig(obstacle_aggregation=agg)
    n = 9
    pos = rng.uniform([0.0, 0.5], [20.0, 5.5], (n, 2))
    vel = rng.normal(0.0, 1.5, (n, 2))
    goal = rng.uniform([0.0, 0.5], [20.0, 5.5], (n, 2))
    v0 = np.where(rng.random(n) < 0.3, 0.0, rng.uniform(0.8, 1.5, n))
    walls = np.array([[0.0, 0.0, 20.0, 0.0], [0.0, 6.0, 20.0, 6.0]])
    robot = np.array([10.0, 3.0])
    cap = rng.uniform(0.4, 1.4, n)
    ref = cap_speed(vel + total_force(pos, vel, goal, v0, walls, robot, 0.25, cfg).total * 0.005, cap)
    got = substep_velocities(pos, vel, goal, v0, walls, robot, 0.25, cfg, 0.005, cap)
    assert (np.linalg.norm(ref, axis=1) < cap - 1e-9).any() and np.isclose(np.linalg.norm(ref, axis=1), cap).any()
    np.testing.assert_array_equal(got, ref)
