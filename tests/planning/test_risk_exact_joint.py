"""The exact model's joint conditioned on the robot position (issue 11 §3): with a
robot covariance the pedestrians' collision events are coupled through the shared
robot position; P = E_p[1 - prod_o (1 - P_o(p))] by the error-controlled rule of issue 30
(Gauss-Hermite or adaptive cubature), against a float64 brute-force sampler of robot and
pedestrian positions. The whole accuracy class: test_risk_exact_class.py."""

import math

import numpy as np
import pytest
import torch

from ducct.messages import PredictionTube
from ducct.planning.risk import RiskConfig, estimate_risk
from test_risk_reference import _frame, rot_cov


def brute_joint(p_hat, rc, mus, covs, region: str, side: float, r: float, n: int, rng):
    """P(any pedestrian's centre minus the robot's lies in the region), one shared robot
    sample per draw. -> (probability, standard error)."""
    p = rng.multivariate_normal(p_hat, rc, size=n, method="eigh")
    _, V = _frame(rc)
    hit = np.zeros(n, dtype=bool)
    for mu, c in zip(mus, covs):
        d = rng.multivariate_normal(mu, c, size=n, method="eigh") - p
        hit |= ((d * d).sum(-1) <= r * r) if region == "disk" else (np.abs(d @ V) <= 0.5 * side).all(-1)
    q = hit.mean()
    return q, math.sqrt(max(q * (1 - q), 1.0 / n) / n)


def scene(seed: int, n_min: int = 1, n_max: int = 4):
    """Robot at the origin with stds 0.05-0.3 m, 1-4 pedestrians within 1 m, stds 0.08-0.5 m."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(n_min, n_max + 1))
    rc = rot_cov(*rng.uniform(0.05, 0.3, 2), rng.uniform(0, math.pi))
    mus = rng.uniform(-1.0, 1.0, (n, 2))
    covs = np.stack([rot_cov(*rng.uniform(0.08, 0.5, 2), rng.uniform(0, math.pi)) for _ in range(n)])
    return np.zeros(2), rc, mus, covs


def exact(region, p_hat, rc, mus, covs, **kw) -> float:
    mu, cov = torch.tensor(mus), torch.tensor(covs)
    tube = PredictionTube(np.arange(len(mus)), mu, mu[:, None].contiguous(), cov[:, None].contiguous())
    cfg = RiskConfig(model="exact", region=region, **kw)
    return float(estimate_risk(cfg, torch.tensor(p_hat).view(1, 1, 2), torch.tensor(rc).view(1, 2, 2), tube).p[0, 0])


@pytest.mark.parametrize("region", ["disk", "square"])
def test_conditioned_joint_matches_brute_force(region):
    """20 scenes with 1-4 pedestrians: within 0.005 + 3 se (the issue-30 bound) for both
    regions, and far closer than the independent product on average."""
    err_c, err_i = [], []
    for seed in range(20):
        p_hat, rc, mus, covs = scene(seed)
        q, se = brute_joint(p_hat, rc, mus, covs, region, 0.8, 0.8, 200_000, np.random.default_rng(50 + seed))
        c = exact(region, p_hat, rc, mus, covs)
        err_c.append(abs(c - q) - 3 * se)
        err_i.append(abs(exact(region, p_hat, rc, mus, covs, exact_tolerance=1.0) - q) - 3 * se)
        if len(mus) == 1:  # one pedestrian: nothing to condition, the closed form is exact
            assert abs(c - q) <= 3 * se
    err_c, err_i = np.clip(err_c, 0, None), np.clip(err_i, 0, None)
    assert err_c.max() <= 0.005, err_c
    # the coupling the independent product misses (excess over 3 se, seeds 0-19: 0.35 square, < 0.1 disk)
    assert err_c.mean() <= (0.25 if region == "disk" else 0.5) * err_i.mean(), (err_c.mean(), err_i.mean())


def test_order_zero_and_deterministic_robot_keep_the_independent_product():
    p_hat, rc, mus, covs = scene(10, 3, 3)
    for region in ("disk", "square"):
        # Sigma_p = 0: conditioning is the identity
        assert exact(region, p_hat, np.zeros((2, 2)), mus, covs) == exact(region, p_hat, np.zeros((2, 2)), mus, covs, exact_tolerance=1.0)
        # the rule converges: tolerances 2e-3 and 1e-4 agree within 2e-3, tolerance 1 (independent) does not
        hi = exact(region, p_hat, rc, mus, covs, exact_tolerance=1e-4)
        assert abs(exact(region, p_hat, rc, mus, covs) - hi) < 2e-3
        assert abs(exact(region, p_hat, rc, mus, covs, exact_tolerance=1.0) - hi) > 1e-2


def test_conditioned_joint_is_batched_and_bounded():
    """(K, T) with mixed steps (coupled / not), values in [0, 1], same as one-by-one."""
    K, T = 5, 3
    g = torch.Generator().manual_seed(0)
    pos = torch.rand(K, T, 2, generator=g, dtype=torch.float64)
    mu = torch.tensor([[0.5, 0.5], [1.0, 0.2], [5.0, 5.0]], dtype=torch.float64)
    means = mu[:, None].expand(3, T, 2).contiguous()
    covs = torch.tensor(rot_cov(0.2, 0.1, 0.4)).expand(3, T, 2, 2).contiguous()
    tube = PredictionTube(np.arange(3), mu, means, covs)
    rc = torch.stack([torch.zeros(2, 2, dtype=torch.float64), torch.tensor(rot_cov(0.2, 0.1, 1.0)), torch.tensor(rot_cov(0.1, 0.1, 0.0))])
    cfg = RiskConfig(model="exact", region="disk")
    P = estimate_risk(cfg, pos, rc, tube).p
    assert P.shape == (K, T) and bool(((P >= 0) & (P <= 1)).all())
    for k in range(K):
        for t in range(T):
            one = estimate_risk(cfg, pos[k : k + 1, t : t + 1], rc[t : t + 1], PredictionTube(np.arange(3), mu, means[:, t : t + 1], covs[:, t : t + 1])).p
            assert float(one) == pytest.approx(float(P[k, t]), abs=1e-12)


@pytest.mark.parametrize("key,value", [("exact_tolerance", 0.0), ("exact_couple_tol", 1.5)])
def test_bad_values_are_one_line_errors(key, value):
    with pytest.raises(ValueError, match=f"risk.{key}"):
        RiskConfig(**{key: value})
