"""Odometry motion models: samples reproduce the analytic (hand-computed) noise variances."""

import numpy as np
import pytest

from ducct.estimation.motion_model import (
    decompose,
    differential_variances,
    omni_variances,
    sample_differential,
    sample_omni,
)

N = 100_000
# relative std of a sample variance is sqrt(2 / N) = 0.45 %; 3 % is > 6 sigma
RTOL = 0.03


def _increment(rot1, trans, rot2):
    """odom_old at the origin, odom_new after rot1, trans, rot2."""
    return np.zeros(3), np.array([trans * np.cos(rot1), trans * np.sin(rot1), rot1 + rot2])


def test_decompose_recovers_the_increment():
    old = np.array([1.0, 2.0, 0.5])
    # rotate 0.3, drive 1.2, rotate -0.2 from `old`
    h = 0.5 + 0.3
    new = np.array([1.0 + 1.2 * np.cos(h), 2.0 + 1.2 * np.sin(h), 0.5 + 0.3 - 0.2])
    np.testing.assert_allclose(decompose(old, new), (0.3, 1.2, -0.2), atol=1e-12)
    # in place: no bearing from two (nearly) equal positions, Nav2
    assert decompose(old, old + np.array([0.001, 0.0, 0.15])) == pytest.approx((0.0, 0.001, 0.15))


def test_differential_variances_by_hand():
    a = [0.05, 0.02, 0.01, 0.02, 0.9]  # a5 must not matter
    v1, vt, v2 = differential_variances(0.3, 1.0, -0.2, a)
    assert v1 == pytest.approx(0.05 * 0.09 + 0.02 * 1.0)            # a1 rot1^2 + a2 trans^2
    assert vt == pytest.approx(0.01 * 1.0 + 0.02 * (0.09 + 0.04))    # a3 trans^2 + a4 (rot1^2 + rot2^2)
    assert v2 == pytest.approx(0.05 * 0.04 + 0.02 * 1.0)
    # backward motion: rot1 = pi - 0.1 folds to 0.1 in the noise terms (Nav2)
    v1b, vtb, _ = differential_variances(np.pi - 0.1, 1.0, 0.0, a)
    assert v1b == pytest.approx(0.05 * 0.01 + 0.02)
    assert vtb == pytest.approx(0.01 + 0.02 * 0.01)


def test_differential_samples_match_analytic_variances():
    rng = np.random.default_rng(0)
    a = [0.05, 0.02, 0.01, 0.02, 0.0]
    rot1, trans, rot2 = 0.3, 1.0, -0.2
    old, new = _increment(rot1, trans, rot2)
    out = sample_differential(np.zeros((N, 3)), old, new, a, rng)
    r1 = np.arctan2(out[:, 1], out[:, 0])
    t = np.hypot(out[:, 0], out[:, 1])
    r2 = out[:, 2] - r1
    v1, vt, v2 = 0.0245, 0.0126, 0.022  # hand-computed in test_differential_variances_by_hand
    for x, mean, var in ((r1, rot1, v1), (t, trans, vt), (r2, rot2, v2)):
        assert np.mean(x) == pytest.approx(mean, abs=4 * np.sqrt(var / N))
        assert np.var(x) == pytest.approx(var, rel=RTOL)
    # the three perturbations are independent
    assert abs(np.corrcoef(r1, t)[0, 1]) < 0.02 and abs(np.corrcoef(r1, r2)[0, 1]) < 0.02


def test_differential_is_relative_to_each_particle():
    """The same increment is applied in every particle's own frame."""
    rng = np.random.default_rng(1)
    old, new = _increment(0.0, 0.5, 0.0)
    p = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, np.pi / 2]])
    out = sample_differential(p, old, new, [0.0] * 5, rng)
    np.testing.assert_allclose(out, [[0.5, 0.0, 0.0], [1.0, 1.5, np.pi / 2]], atol=1e-12)


def test_omni_samples_match_analytic_variances_and_use_alpha5():
    rng = np.random.default_rng(2)
    a = [0.05, 0.02, 0.01, 0.02, 0.03]
    trans, rot = 1.0, 0.4
    vt, vr, vs = omni_variances(trans, rot, a)
    assert (vt, vr, vs) == pytest.approx((0.01 + 0.02 * 0.16, 0.05 * 0.16 + 0.02, 0.02 * 0.16 + 0.03))
    out = sample_omni(np.zeros((N, 3)), np.zeros(3), np.array([trans, 0.0, rot]), a, rng)
    # bearing 0 from the origin: x = trans_hat, y = -strafe_hat, yaw = rot_hat
    assert np.var(out[:, 0]) == pytest.approx(vt, rel=RTOL)
    assert np.var(out[:, 1]) == pytest.approx(vs, rel=RTOL)
    assert np.var(out[:, 2]) == pytest.approx(vr, rel=RTOL)
