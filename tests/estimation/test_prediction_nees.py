"""Prediction NEES of the calibration setups on the sim's social-force pedestrians.

One c9p9 recording (the robot standing at its start for 10 s, 60-beam lidar: the lidar is
not used here), replayed through the Kalman tracker and one goal-directed predictor per
setup (common random numbers). Samples: every confirmed track's tube step h = 1..40 against
the pedestrian's realised position, pooled (1.4e4 samples, strongly correlated along each
pedestrian's path).
"""

import numpy as np
import pytest

from ducct.estimation.calibration import PredictionCalibration
from worldloop import record, replay_prediction

SETUPS = {"standard": (0.01, 1.0), "under": (0.05, 1.2), "over": (1e-4, 1.0)}


@pytest.fixture(scope="module")
def results():
    rec = record("c9p9", seed=0, v=0.0, max_steps=200, world_overrides={"lidar.beams": 60})
    return replay_prediction(rec, {k: PredictionCalibration(s, kp) for k, (s, kp) in SETUPS.items()})


def test_prediction_nees_of_the_setups(results):
    """standard in [1, 4] (measured 2.4 here, 1.8..2.0 on 60 s closed-loop c9p9 runs); under
    (Sigma_init x5, kappa 1.2 -> x1.5e3 at h = 40) below 0.2 (measured 0.03); over
    (Sigma_init / 100) above 5 x standard (measured 18)."""
    m = {k: float(np.mean(r.acc.pred_rows()[:, 3])) for k, r in results.items()}
    assert results["standard"].acc.pred_rows().shape[0] > 5000
    assert 1.0 <= m["standard"] <= 4.0, m
    assert m["under"] < 0.2, m
    assert m["over"] > 5 * m["standard"], m


def test_prediction_nees_grows_with_horizon_from_underconfident(results):
    """Sigma_init (0.01 m^2, the table's) exceeds the tracker's position error (~0.035 m rms
    per axis), so the first steps are underconfident; the CV growth then meets the realised
    error growth of the goal-directed mean."""
    by_h = results["standard"].acc.details()["nees_pred_mean_by_h"]
    assert by_h[0] < 0.6 and by_h[0] < by_h[19]
    assert 1.0 < np.mean(by_h[20:]) < 5.0


def test_tracked_velocities_of_the_pedestrians(results):
    """The tracker's velocity error on the social-force walkers (which turn at waypoints and
    avoid each other): rms per axis well below the 1 m/s walking speed (measured 0.16/0.23)."""
    err = results["standard"].vel_err
    assert err.shape[0] > 300
    assert np.all(np.sqrt(np.mean(err**2, axis=0)) < 0.35)
