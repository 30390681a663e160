"""Issue 30: the exact model within 0.005 absolute on the whole accuracy class, against a
float64 brute force of robot and pedestrian positions (400k draws; the error is judged
as |model - brute| <= 0.005 + Z_SE standard errors).

The class (tests/planning/exact_scenes.py): 1-8 pedestrians, stds 0.005-0.5 m, any
orientation, elongation up to 50:1, means within 2 m of the robot, robot stds 0-0.5 m in
any orientation, disk and square regions. Hypothesis draws the scenes (derandomized:
the same examples every run); CI runs the fixed corners _CORNERS and FAST drawn scenes,
``-m slow`` LONG drawn scenes."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from exact_scenes import LOG_ELONG, LOG_SD, N_MAX, REACH, ROBOT_SD, WORST, brute, build, model, rot_cov

BOUND = 0.005  # the issue's absolute error bound
Z_SE = 4.5  # brute-force noise allowance: P(|z| > 4.5) = 7e-6 per example
N_BRUTE = 400_000
FAST, LONG = 3, 150

angle = st.floats(0.0, math.pi)
pedestrian = st.tuples(st.floats(0.0, REACH), st.floats(0.0, 2 * math.pi), st.floats(*LOG_SD), st.floats(*LOG_ELONG), angle)


def check(rc, mus, covs, region, seed):
    got = model(rc, mus, covs, region)
    q, se = brute(rc, mus, covs, region, N_BRUTE, np.random.default_rng(seed))
    assert abs(got - q) <= BOUND + Z_SE * se, (region, got, q, se)
    return got, q


def _class(robot, peds, region):
    rc, mus, covs = build(robot, peds)
    check(rc, mus, covs, region, seed=len(peds) * 7919 + int(1e6 * robot[0]))


_strategies = dict(
    robot=st.tuples(st.floats(0.0, ROBOT_SD), st.floats(0.0, ROBOT_SD), angle),
    peds=st.lists(pedestrian, min_size=1, max_size=N_MAX),
    region=st.sampled_from(["disk", "square"]),
)
_common = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
# fixed corners of the class, run before the drawn examples: two 5-mm pedestrians on the
# disk's edge either side of a 0.5-m robot; a 50:1 pedestrian, a sharp one and an
# isotropic one against a thin robot belief, square; a deterministic robot
_CORNERS = (
    dict(robot=(0.5, 0.5, 0.0), peds=[(0.8, 0.0, math.log(0.005), 0.0, 0.0), (0.8, math.pi, math.log(0.005), 0.0, 0.0)], region="disk"),
    dict(robot=(0.05, 0.45, 1.0), peds=[(0.5, 1.0, math.log(0.5), math.log(50.0), 0.3), (1.2, 2.0, math.log(0.02), math.log(4.0), 1.2),
                                        (0.3, 4.0, math.log(0.1), 0.0, 0.0)], region="square"),
    dict(robot=(0.0, 0.0, 0.0), peds=[(0.9, 0.5, math.log(0.3), math.log(10.0), 2.0)] * 3, region="disk"),
)


def _with_corners(test):
    for kw in _CORNERS:
        test = example(**kw)(test)
    return test


test_exact_within_bound_on_the_class = settings(max_examples=FAST, **_common)(_with_corners(given(**_strategies)(_class)))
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
