"""Issue 30: the exact model within 0.005 absolute on the whole accuracy class, against a
float64 brute force of robot and pedestrian positions (400k draws; the error is judged
as |model - brute| <= 0.005 + Z_SE standard errors).

The class (tests/planning/exact_scenes.py): 1-8 pedestrians, stds 0.005-0.5 m, any
orientation, elongation up to 50:1, means within 2 m of the robot, robot stds 0-0.5 m in
any orientation, disk and square regions. Hypothesis draws the scenes (derandomized:
the same examples every run); CI runs a few, ``-m slow`` many."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from exact_scenes import WORST, brute, model, rot_cov

BOUND = 0.005  # the issue's absolute error bound
Z_SE = 4.5  # brute-force noise allowance: P(|z| > 4.5) = 7e-6 per example
N_BRUTE = 400_000
FAST, LONG = 3, 150

log_sd = st.floats(math.log(0.005), math.log(0.5))
angle = st.floats(0.0, math.pi)
pedestrian = st.tuples(st.floats(0.0, 2.0), st.floats(0.0, 2 * math.pi), log_sd, st.floats(0.0, math.log(50.0)), angle)


def build(robot, peds):
    """Hypothesis draws -> (robot cov, means (n, 2), covs (n, 2, 2))."""
    rs1, rs2, rth = robot
    mus, covs = [], []
    for r, a, lmaj, lel, th in peds:
        major = math.exp(lmaj)
        mus.append([r * math.cos(a), r * math.sin(a)])
        covs.append(rot_cov(major, max(major / math.exp(lel), 0.005), th))
    return rot_cov(rs1, rs2, rth), np.array(mus), np.stack(covs)


def check(rc, mus, covs, region, seed):
    got = model(rc, mus, covs, region)
    q, se = brute(rc, mus, covs, region, N_BRUTE, np.random.default_rng(seed))
    assert abs(got - q) <= BOUND + Z_SE * se, (region, got, q, se)
    return got, q


def _class(robot, peds, region):
    rc, mus, covs = build(robot, peds)
    check(rc, mus, covs, region, seed=len(peds) * 7919 + int(1e6 * robot[0]))


_strategies = dict(
    robot=st.tuples(st.floats(0.0, 0.5), st.floats(0.0, 0.5), angle),
    peds=st.lists(pedestrian, min_size=1, max_size=8),
    region=st.sampled_from(["disk", "square"]),
)
_common = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
test_exact_within_bound_on_the_class = settings(max_examples=FAST, **_common)(given(**_strategies)(_class))
test_exact_within_bound_on_the_class_long = pytest.mark.slow(settings(max_examples=LONG, **_common)(given(**_strategies)(_class)))


def test_issue_worst_scene():
    """The issue's worst scene (reconstructed, see exact_scenes.WORST): 2 pedestrians, robot
    eigen-stds (0.08, 0.26) m, disk probability 0.728; the old 4 x 4 rule was 0.13 off."""
    rc, mus, covs = WORST
    got, q = check(rc, mus, covs, "disk", seed=30)
    assert abs(q - 0.728) < 0.01
    assert np.allclose(np.sqrt(np.linalg.eigvalsh(rc)), [0.08, 0.26])


def test_sharp_pedestrians_against_a_wide_robot():
    """The hardest corner: 8 pedestrians with stds down to 5 mm (some 50:1) around a robot
    of 0.5 m std, where the union probability is almost an indicator of 8 overlapping
    regions in the robot's position."""
    rng = np.random.default_rng(3)
    mus = rng.uniform(-1.4, 1.4, (8, 2))
    covs = np.stack([rot_cov(0.25 if i % 2 else 0.005, 0.005, rng.uniform(0, math.pi)) for i in range(8)])
    rc = rot_cov(0.5, 0.45, 0.3)
    for region in ("disk", "square"):
        check(rc, mus, covs, region, seed=31)


@pytest.mark.parametrize("tol", [0.0, -0.1, 1.5])
def test_bad_tolerance_is_a_one_line_error(tol):
    from ducct.planning.risk import RiskConfig

    with pytest.raises(ValueError, match="risk.exact_tolerance"):
        RiskConfig(exact_tolerance=tol)
