"""AMCL-like localization in the sim corridor: walls pin y and heading, x drifts; the
calibration setups are what they claim (NEES of the position block against chi^2(2)).

One recording per seed of the robot driving the `empty` corridor straight at 0.9 m/s
(worldloop.record: the command ignores the estimate), replayed through each setup with
common random numbers. The lidar has 60 beams: the filter uses 60 of 360 (every 6th,
beam_subset), so a 60-beam lidar gives it the same beam directions at 1/6 of the
ray-casting cost.
"""

import numpy as np
import pytest

from ducct.estimation.calibration import LocalizationCalibration
from ducct.estimation.likelihood_field import beam_subset
from ducct.estimation.localization import AmclConfig, AmclLocalizer, particle_stats
from ducct.messages import CorridorMap
from worldloop import record, replay_localization

SEEDS = (0, 1, 2, 3)
SETUPS = {"standard": 0.2, "under": 0.4, "over": 1e-3}
LIDAR60 = {"lidar.beams": 60}


@pytest.fixture(scope="module")
def runs():
    """{setup: [LocResult per seed]} plus the recordings."""
    recs = [record("empty", seed=s, v=0.9, world_overrides=LIDAR60) for s in SEEDS]
    out = {name: [replay_localization(rec, LocalizationCalibration([a] * 5), seed=s)
                  for s, rec in zip(SEEDS, recs)] for name, a in SETUPS.items()}
    out["recs"] = recs
    return out


def test_60_beam_lidar_is_the_filters_subset_of_360():
    a360 = -np.pi + np.arange(360) * (2 * np.pi / 360)
    a60 = -np.pi + np.arange(60) * (2 * np.pi / 60)
    np.testing.assert_allclose(a360[beam_subset(360, 60)], a60, atol=1e-12)


def test_walls_pin_y_and_heading_while_x_drifts(runs):
    res, recs = runs["standard"], runs["recs"]
    max_ey = max(np.abs(r.est_mean[:, 1] - r.true_pose[:, 1]).max() for r in res)
    max_eyaw = max(np.abs(np.angle(np.exp(1j * (r.est_mean[:, 2] - r.true_pose[:, 2])))).max() for r in res)
    # raw odometry drifts across the corridor too (heading random walk), the filter does not
    odo_ey = max(np.abs([f.odometry.pose[1] - t.robot_pose[1] for f, t in zip(rec.frames, rec.truths)]).max()
                 for rec in recs)
    assert max_ey < 0.15 and max_eyaw < 0.1
    assert odo_ey > 2 * max_ey
    # along the corridor the lidar (3.5 m) sees no end wall between x ~ 5.5 and 34.5: the
    # published x variance grows with distance (linear growth from 0.0025 at x = 2 would give
    # a ratio ~3 between x = 30 and x = 10; resampling's particle depletion trims it, 2.3
    # measured) and dwarfs the y variance
    for r in res:
        x = r.true_pose[:, 0]
        cxx = r.est_cov[:, 0, 0]
        at = lambda xq: cxx[np.searchsorted(x, xq)]  # noqa: E731
        assert at(30.0) > 1.8 * at(10.0) and at(30.0) > at(20.0) > at(10.0)
        assert at(30.0) > 5 * r.est_cov[np.searchsorted(x, 30.0), 1, 1]  # measured 9.5..16
    ex = np.concatenate([r.est_mean[:, 0] - r.true_pose[:, 0] for r in res])
    ey = np.concatenate([r.est_mean[:, 1] - r.true_pose[:, 1] for r in res])
    assert np.sqrt(np.mean(ex**2)) > 2 * np.sqrt(np.mean(ey**2))


def test_nees_of_the_setups(runs):
    """standard: pooled 2-D NEES mean in [1, 4]; under clearly lower; over clearly higher.

    The along-corridor error is one random-walk path per episode, so single episodes
    scatter (0.3..4.7 for standard); the band is for the mean over the four seeds (measured
    1.64). The setups share the recordings, so their ratios are much tighter than the band:
    under (twice the motion variance) is measured at 1.00 (0.61 x standard), over at 88.8.
    """
    mean = {k: float(np.mean(np.concatenate([r.acc.loc_values() for r in runs[k]]))) for k in SETUPS}
    assert 1.0 <= mean["standard"] <= 4.0, mean
    assert mean["under"] < 0.8 * mean["standard"], mean
    assert mean["over"] > 10 * mean["standard"], mean
    # every sample was scored (the AMCL covariance is never singular)
    assert all(r.acc.loc_values().size == r.true_pose.shape[0] for r in runs["standard"])


def _true_along_track_variance(rec):
    """Cumulative variance (S,) of the simulator's odometry along-track error: per step
    (a_vv |v| + sigma_v_floor)^2 dt^2 (sim/world/sensors.py), v the true forward speed."""
    from worldloop import world_config

    odo, dt = world_config(LIDAR60).odometry, world_config(LIDAR60).dt
    v = np.array([t.robot_twist[0] for t in rec.truths])
    step = (odo.a_vv * np.abs(v) + odo.sigma_v_floor) ** 2 * dt**2
    return np.concatenate([[0.0], np.cumsum(step[1:])])


def test_expected_along_track_nees_of_the_setups(runs):
    """A low-variance check of the alpha mapping: E[e_x^2] / cov_xx with E[e_x^2] the true
    odometry drift variance (the filter's x error is odometry drift where no end wall is in
    range), averaged over the unobservable middle of the corridor. conf/localization/amcl.yaml
    sets standard's along-track variance to about half the truth (measured 1.9 here, 1.7..1.9
    on closed-loop c9p9 runs) to offset the underconfident cross-corridor part (~0.2-0.4)."""
    ratio = {}
    for name in SETUPS:
        vals = []
        for r, rec in zip(runs[name], runs["recs"]):
            mid = (r.true_pose[:, 0] > 8.0) & (r.true_pose[:, 0] < 32.0)
            vals.append(np.mean(_true_along_track_variance(rec)[mid] / r.est_cov[mid, 0, 0]))
        ratio[name] = float(np.mean(vals))
    assert 1.2 < ratio["standard"] < 2.6, ratio
    assert 0.4 < ratio["under"] / ratio["standard"] < 0.65, ratio  # twice the variance: half
    assert ratio["over"] > 10 * ratio["standard"], ratio


def test_filter_updates_follow_nav2_thresholds(runs):
    r, rec = runs["standard"][0], runs["recs"][0]
    dist = rec.truths[-1].robot_pose[0] - rec.truths[0].robot_pose[0]
    # one forced first update, then one per > 0.25 m of odometry, on a scan (every 2nd step).
    # At 0.045 m per step with odometry noise std 0.011 m per step, 6 steps (0.27 m) cross
    # the threshold with probability Phi(0.02 / 0.028) = 0.76, else 8 steps (0.36 m):
    # 0.292 m per update on average
    assert r.n_updates == pytest.approx(1 + dist / 0.292, rel=0.05)


def test_particle_stats_by_hand():
    p = np.array([[0.0, 0.0, 0.1], [2.0, 0.0, -0.1], [0.0, 1.0, 0.1], [2.0, 1.0, -0.1]])
    mean, cov = particle_stats(p, np.ones(4))
    np.testing.assert_allclose(mean, [1.0, 0.5, 0.0], atol=1e-12)
    # weighted (population) xy covariance; circular variance -2 ln R, R = cos(0.1); no xy-yaw terms
    np.testing.assert_allclose(cov, np.diag([1.0, 0.25, -2.0 * np.log(np.cos(0.1))]), atol=1e-12)


def test_between_updates_the_pose_follows_odometry():
    from ducct.messages import Odometry

    cfg = AmclConfig(n_particles=50)
    loc = AmclLocalizer(cfg, LocalizationCalibration(), CorridorMap.rectangle(40.0, 6.0),
                        np.array([2.0, 3.0, 0.0]), np.random.default_rng(0))
    loc.update(Odometry(0.0, np.array([5.0, 1.0, np.pi / 2]), np.zeros(2)), None)  # no scan: no update
    est = loc.est_mean.copy()
    # odometry moved 0.1 m along its own heading (+y in the odom frame) and turned 0.05 rad:
    # in the estimate's frame that is 0.1 m forward
    b = loc.update(Odometry(0.05, np.array([5.0, 1.1, np.pi / 2 + 0.05]), np.zeros(2)), None)
    assert not loc.updated
    np.testing.assert_allclose(b.mean, est + [0.1 * np.cos(est[2]), 0.1 * np.sin(est[2]), 0.05], atol=1e-12)
