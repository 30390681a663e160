"""Kalman tracking and the goal-directed predictor: velocity recovery, track life cycle,
waypoint walking and switching, the tube covariance by hand, NEES of the setups."""

import numpy as np
import pytest
import torch

from ducct.estimation.calibration import PredictionCalibration
from ducct.estimation.consistency import ConsistencyAccumulator, l2_divergence, nees
from ducct.estimation.prediction import GoalDirectedPredictor, PredictorConfig, infer_target
from ducct.estimation.tracking import PedestrianTracker, TrackerConfig, cv_process_noise
from ducct.messages import Detections, PedestrianPrior

DT = 0.05


def _det(t, ids, pos, std=0.05):
    return Detections(t=t, ids=np.asarray(ids, int), positions=np.asarray(pos, float).reshape(-1, 2), std=std)


# ----------------------------------------------------------------------------- tracking
def test_cv_process_noise_layout_by_hand():
    q, dt = 0.2, 0.05
    a, b, c = q * dt**3 / 3, q * dt**2 / 2, q * dt
    expect = np.array([[a, 0, b, 0], [0, a, 0, b], [b, 0, c, 0], [0, b, 0, c]])  # [x, y, vx, vy]
    np.testing.assert_allclose(cv_process_noise(dt, q), expect, rtol=1e-12)


@pytest.mark.parametrize("q,tol", [(0.2, 0.3), (0.01, 0.1)])
def test_tracker_recovers_constant_velocity(q, tol):
    """4 s of 20 Hz detections (std 0.05 m) of a pedestrian walking (0.8, -0.4) m/s. Over 20
    seeds the velocity error is 0.10 m/s rms per axis with the configured q = 0.2 (which
    allows for accelerations, so its own std, 0.20, is larger) and 0.03 with q = 0.01."""
    rng = np.random.default_rng(0)
    v = np.array([0.8, -0.4])
    trk = PedestrianTracker(TrackerConfig(process_noise=q))
    for k in range(81):
        t = k * DT
        p = np.array([1.0, 2.0]) + v * t
        trk.update(_det(t, [3], p + 0.05 * rng.standard_normal(2)))
    ids, x, P = trk.arrays()
    assert ids.tolist() == [3]
    err = x[0, 2:] - v
    assert np.all(np.abs(err) < 3 * np.sqrt(np.diag(P[0])[2:])), (err, np.diag(P[0]))
    assert np.linalg.norm(err) < tol, err
    assert np.linalg.norm(x[0, :2] - (np.array([1.0, 2.0]) + v * 4.0)) < 3 * np.sqrt(np.trace(P[0][:2, :2]))


def test_tracker_is_consistent_on_a_white_noise_acceleration_walker():
    """Truth drawn from the tracker's own model (q = 0.2, R = 0.05^2 I): the 4-dof NEES of
    the Kalman state averages 4. 2000 steps with error correlation ~20 steps leave ~100
    effective chi^2(4) samples, standard error ~0.3: band 4 +- 0.8 (measured 3.84)."""
    rng = np.random.default_rng(1)
    q = 0.2
    Q = cv_process_noise(DT, q)
    L = np.linalg.cholesky(Q + 1e-15 * np.eye(4))
    F = np.eye(4)
    F[0, 2] = F[1, 3] = DT
    s = np.array([0.0, 0.0, 1.0, 0.0])
    trk = PedestrianTracker(TrackerConfig(process_noise=q))
    vals = []
    for k in range(2100):
        s = F @ s + L @ rng.standard_normal(4)
        trk.update(_det(k * DT, [0], s[:2] + 0.05 * rng.standard_normal(2)))
        if k >= 100:  # after the start-up transient
            _, x, P = trk.arrays()
            e = x[0] - s
            vals.append(e @ np.linalg.solve(P[0], e))
    assert 3.2 < np.mean(vals) < 4.8, np.mean(vals)


def test_tracks_start_confirm_coast_and_end():
    trk = PedestrianTracker(TrackerConfig(min_hits=3, drop_timeout=0.5))
    trk.update(_det(0.00, [5], [[1.0, 1.0]]))
    trk.update(_det(0.05, [5], [[1.05, 1.0]]))
    assert 5 in trk.tracks() and trk.arrays()[0].size == 0  # born, not yet confirmed
    trk.update(_det(0.10, [5, 9], [[1.10, 1.0], [4.0, 4.0]]))
    assert trk.arrays()[0].tolist() == [5]  # 5 confirmed after 3 hits, 9 is new
    x5 = trk.tracks()[5].x
    for k in range(3, 12):  # id 5 leaves detection range at t = 0.10; id 9 stays
        trk.update(_det(k * DT, [9], [[4.0, 4.0]]))
    # t = 0.55: 0.45 s since id 5 was last seen -> still there, coasting at its velocity
    assert 5 in trk.tracks()
    np.testing.assert_allclose(trk.tracks()[5].x, x5 + 0.45 * np.array([x5[2], x5[3], 0, 0]), atol=1e-12)
    trk.update(_det(0.65, [9], [[4.0, 4.0]]))  # 0.55 s > drop_timeout 0.5 s
    assert 5 not in trk.tracks() and trk.arrays()[0].tolist() == [9]


# ----------------------------------------------------------------------------- prediction
SQUARE = PedestrianPrior(id=1, waypoints=np.array([[5.0, 0.0], [5.0, 5.0], [0.0, 5.0], [0.0, 0.0]]), cyclic=True)


def _predictor(T=40, r_goal=0.32, sigma=0.01, kappa=1.0, q=0.02, priors=(SQUARE,), **kw):
    return GoalDirectedPredictor(PredictorConfig(T=T, r_goal=r_goal, process_noise=q, **kw),
                                 PredictionCalibration(sigma_init=sigma, kappa_pred=kappa), list(priors))


def test_mean_walks_to_the_waypoint_and_switches_inside_r_goal():
    pred = _predictor()
    x = np.array([[4.0, 0.0, 1.0, 0.0]])  # heading +x for (5, 0) on the bottom edge
    mean = pred.propagate_mean(np.array([1]), x)[0]
    assert pred.last_targets[1] == 0
    # steps of |v| dt = 0.05 along +x: step h ends at x = 4 + 0.05 h
    np.testing.assert_allclose(mean[:14], np.column_stack([4.0 + 0.05 * np.arange(1, 15), np.zeros(14)]),
                               atol=1e-12)
    # at (4.70, 0) the waypoint is 0.30 < r_goal = 0.32 away: the next step heads to (5, 5)
    d = np.array([0.3, 5.0])
    np.testing.assert_allclose(mean[14], np.array([4.7, 0.0]) + 0.05 * d / np.linalg.norm(d), atol=1e-12)
    # the observed speed is kept throughout
    np.testing.assert_allclose(np.linalg.norm(np.diff(mean, axis=0), axis=1), 0.05, atol=1e-12)


def test_mean_switches_again_and_wraps_the_cyclic_route():
    pred = _predictor(T=240)
    x = np.array([[4.0, 0.0, 1.0, 0.0]])
    mean = pred.propagate_mean(np.array([1]), x)[0]  # 12 m: past (5, 5) and (0, 5)
    assert np.min(np.linalg.norm(mean - [5.0, 5.0], axis=1)) < 0.32
    assert np.min(np.linalg.norm(mean - [0.0, 5.0], axis=1)) < 0.32
    # after the second switch it walks -x along the top edge, then down towards (0, 0)
    top = mean[(mean[:, 1] > 4.6) & (mean[:, 0] < 4.5) & (mean[:, 0] > 0.5)]
    assert top.shape[0] > 50 and np.all(np.diff(top[:, 0]) < 0)
    assert mean[-1, 0] < 0.35 and mean[-1, 1] < 4.0


def test_speed_cap_and_cv_fallback_without_a_prior():
    pred = _predictor(T=10)
    x = np.array([[4.0, 0.0, 2.0, 0.0], [10.0, 10.0, 0.3, -0.4]])  # id 1 too fast; id 2 has no prior
    mean = pred.propagate_mean(np.array([1, 2]), x)
    np.testing.assert_allclose(mean[0, :, 0], 4.0 + 1.5 * DT * np.arange(1, 11), atol=1e-12)  # capped 1.5 m/s
    np.testing.assert_allclose(mean[1], [10.0, 10.0] + np.outer(np.arange(1, 11) * DT, [0.3, -0.4]), atol=1e-12)


def _walk_step_by_step(p, v, wp, cyclic, tgt, r, max_speed, T, dt):
    """The predictor's mean as its definition says, one step at a time: at the start of
    each step switch to the next waypoint once when within r of the target, then move
    min(|v| dt, distance) towards it."""
    q, m = np.array(p, float), len(wp)
    step = min(np.hypot(*v), max_speed) * dt
    out = np.empty((T, 2))
    for t in range(T):
        if m > 1 and (cyclic or tgt < m - 1) and np.hypot(*(wp[tgt] - q)) < r:
            tgt = (tgt + 1) % m
        d = wp[tgt] - q
        dist = np.hypot(*d)
        if dist > 1e-9:
            q = q + d / dist * min(step, dist)
        out[t] = q
    return out


def test_leg_walk_equals_the_step_by_step_walk():
    """The compiled leg-at-a-time walk against the step-by-step definition, on random
    routes (cyclic and not, 1-5 waypoints), positions (some inside r_goal) and speeds."""
    rng = np.random.default_rng(7)
    for trial in range(300):
        m = int(rng.integers(1, 6))
        wp = rng.uniform(0.0, 6.0, (m, 2))
        cyclic = bool(rng.random() < 0.5)
        prior = PedestrianPrior(id=1, waypoints=wp, cyclic=cyclic)
        pred = _predictor(T=40, r_goal=0.3, priors=(prior,))
        p = wp[rng.integers(m)] + rng.normal(0.0, 0.4 if trial % 4 else 0.1, 2)
        v = rng.normal(0.0, 1.0, 2) * (0.0 if trial % 10 == 0 else 1.0)
        mean = pred.propagate_mean(np.array([1]), np.array([[*p, *v]]))[0]
        ref = _walk_step_by_step(p, v, wp, cyclic, pred.last_targets[1], 0.3, 1.5, 40, DT)
        np.testing.assert_allclose(mean, ref, atol=1e-9, rtol=0, err_msg=f"trial {trial}")


def test_current_waypoint_from_position_and_heading():
    wp = np.array([[7.0, 5.5], [7.0, 0.5]])  # a c9p9 crossing pedestrian
    assert infer_target(np.array([7.0, 3.0]), np.array([0.0, 1.0]), wp, True, 0.3, 0.1, 2.0) == 0
    assert infer_target(np.array([7.0, 3.0]), np.array([0.0, -1.0]), wp, True, 0.3, 0.1, 2.0) == 1
    # inside r_goal of its waypoint it already heads to the next one
    assert infer_target(np.array([7.0, 5.35]), np.array([0.0, 1.0]), wp, True, 0.3, 0.1, 2.0) == 1


@pytest.mark.parametrize("sigma,kappa", [(0.01, 1.0), (0.01, 1.2), (0.05, 1.2), (1e-4, 1.0)])
def test_tube_covariance_by_hand(sigma, kappa):
    q, dt = 0.02, DT
    pred = _predictor(sigma=sigma, kappa=kappa, q=q)
    _, cov = pred.predict_arrays(np.array([1]), np.array([[4.0, 0.0, 1.0, 0.0]]), np.eye(4))
    # per axis (x and y decouple), Sigma' = kappa (F Sigma F^T + Q) from sigma I:
    pp1 = kappa * (sigma + dt**2 * sigma + q * dt**3 / 3)
    pv1 = kappa * (dt * sigma + q * dt**2 / 2)
    vv1 = kappa * (sigma + q * dt)
    pp2 = kappa * (pp1 + 2 * dt * pv1 + dt**2 * vv1 + q * dt**3 / 3)
    np.testing.assert_allclose(cov[0, 0], pp1 * np.eye(2), rtol=1e-12, atol=0)
    np.testing.assert_allclose(cov[0, 1], pp2 * np.eye(2), rtol=1e-12, atol=0)
    if (sigma, kappa) == (0.01, 1.2):  # the same numbers written out
        assert cov[0, 0, 0, 0] == pytest.approx(0.0120310, rel=1e-6)
        assert cov[0, 1, 0, 0] == pytest.approx(0.0145534, rel=1e-6)


def test_kappa_and_sigma_init_scale_the_tube():
    x, P = np.array([[4.0, 0.0, 1.0, 0.0]]), np.eye(4)
    std = _predictor().predict_arrays(np.array([1]), x, P)[1][0, :, 0, 0]
    k12 = _predictor(kappa=1.2).predict_arrays(np.array([1]), x, P)[1][0, :, 0, 0]
    s5 = _predictor(sigma=0.05).predict_arrays(np.array([1]), x, P)[1][0, :, 0, 0]
    h = np.arange(1, 41)
    # every term of Sigma_h picks up between kappa^1 and kappa^h
    assert np.all(k12 >= 1.2 * std * (1 - 1e-12)) and np.all(k12 <= 1.2**h * std * (1 + 1e-12))
    assert k12[-1] / std[-1] > 100  # 1.2^40 ~ 1.5e3 on the Sigma_init part
    # Sigma_init enters linearly: the Sigma_init part of Sigma_h is sigma (1 + (h dt)^2)
    np.testing.assert_allclose(s5 - std, 0.04 * (1 + (h * DT) ** 2), rtol=1e-9)


def test_posterior_tube_start_uses_the_kalman_covariance():
    P = np.diag([0.02, 0.03, 0.1, 0.2])[None]
    pred = _predictor(tube_start="posterior")
    _, cov = pred.predict_arrays(np.array([1]), np.array([[4.0, 0.0, 1.0, 0.0]]), P)
    q = 0.02
    np.testing.assert_allclose(np.diag(cov[0, 0]), [0.02 + DT**2 * 0.1 + q * DT**3 / 3,
                                                     0.03 + DT**2 * 0.2 + q * DT**3 / 3], rtol=1e-12)


def test_predict_returns_planner_tensors():
    trk = PedestrianTracker(TrackerConfig(min_hits=1))
    trk.update(_det(0.0, [1, 4], [[4.0, 0.0], [20.0, 3.0]]))
    tube = _predictor().predict(trk)
    assert tube.ids.tolist() == [1, 4]
    assert tube.mean.shape == (2, 40, 2) and tube.cov.shape == (2, 40, 2, 2)
    assert tube.mean.dtype == torch.float32 and tube.cov.dtype == torch.float32


# ----------------------------------------------------------------------------- consistency
def test_accumulator_scores_tube_steps_against_the_realised_positions():
    class Tube:
        ids = np.array([1, 2])
        n = 2
        mean = torch.tensor([[[1.0, 0.0], [2.0, 0.0]], [[5.0, 5.0], [5.0, 5.0]]], dtype=torch.float64)
        cov = torch.tensor(np.broadcast_to(np.diag([0.25, 1.0]), (2, 2, 2, 2)).copy())

    acc = ConsistencyAccumulator(T=2, dt=DT)
    acc.add_tube(0.0, Tube())
    acc.add_truth(DT, np.array([1, 7]), np.array([[1.5, 1.0], [0.0, 0.0]]))  # id 2 gone, 7 has no tube
    acc.add_truth(2 * DT, np.array([2, 1]), np.array([[5.0, 6.0], [2.0, -2.0]]))
    rows = acc.pred_rows()
    # rows (t0, h, id, NEES), cov diag(0.25, 1): h=1 id 1: e = (-0.5, -1): 0.25/0.25 + 1/1 = 2;
    # h=2 id 1: e = (0, 2): 4; h=2 id 2: e = (0, -1): 1
    np.testing.assert_allclose(rows, [[0, 1, 1, 2.0], [0, 2, 1, 4.0], [0, 2, 2, 1.0]])
    assert acc.summary()["nees_pred_mean"] == pytest.approx(7 / 3)


def test_l2_divergence_separates_consistent_from_shifted_samples():
    rng = np.random.default_rng(3)
    x = rng.chisquare(2, 20_000)
    assert l2_divergence(x) < 0.05
    assert l2_divergence(0.2 * x) > 0.3 and l2_divergence(5.0 * x) > 0.2
    e = rng.standard_normal((5, 2))
    C = np.array([[2.0, 0.5], [0.5, 1.0]])
    np.testing.assert_allclose(nees(e, np.broadcast_to(C, (5, 2, 2))),
                               np.einsum("ni,ij,nj->n", e, np.linalg.inv(C), e), rtol=1e-12)
