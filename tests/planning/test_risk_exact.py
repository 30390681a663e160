"""``risk.model=exact`` (issue 7): the collision probability under both uncertainties,
against brute-force Monte Carlo of robot and pedestrian positions, scipy's
non-central chi^2, and the indicator of the region for zero covariances."""

import math

import numpy as np
import pytest
import torch
from scipy.stats import ncx2

from ducct.messages import PredictionTube
from ducct.planning.risk import RiskConfig, estimate_risk, ncx2_cdf_2dof
from test_risk_reference import mc_both, rot_cov

P_HAT = np.array([10.0, 3.0])




def exact(region, mu_list, cov_list, robot_cov, p_hat=P_HAT, footprint="paper", dtype=torch.float64):
    """Exact-model risk of one rollout position p_hat at one step -> float."""
    mu = torch.tensor(np.asarray(mu_list), dtype=dtype)
    cov = torch.tensor(np.asarray(cov_list), dtype=dtype)
    n = mu.shape[0]
    tube = PredictionTube(np.arange(n), mu, mu[:, None].contiguous(), cov[:, None].contiguous())
    pos = torch.tensor(np.asarray(p_hat), dtype=dtype).view(1, 1, 2)
    rc = torch.tensor(np.asarray(robot_cov), dtype=dtype).view(1, 2, 2)
    cfg = RiskConfig(model="exact", region=region, footprint=footprint)
    return float(estimate_risk(cfg, pos, rc, tube).p[0, 0])


# (name, pedestrian offset from p_hat, pedestrian cov, robot cov)
CASES = [
    ("iso-near-sharp", [0.5, 0.3], rot_cov(0.03, 0.03, 0.0), rot_cov(0.05, 0.05, 0.0)),
    ("iso-far-wide", [1.6, -0.9], rot_cov(0.6, 0.6, 0.0), rot_cov(0.2, 0.1, 0.4)),
    ("aniso-near-sharp", [0.45, -0.35], rot_cov(0.12, 0.02, 1.0), rot_cov(0.15, 0.04, -0.5)),
    ("aniso-far-wide", [-1.5, 1.2], rot_cov(0.8, 0.25, 2.2), rot_cov(0.3, 0.1, 0.9)),
    ("aniso-edge-det-robot", [0.4, 0.42], rot_cov(0.2, 0.03, 0.6), np.zeros((2, 2))),
    ("iso-centre-wide", [0.0, 0.1], rot_cov(0.4, 0.4, 0.0), rot_cov(0.1, 0.1, 0.0)),
]


@pytest.mark.parametrize("region", ["square", "disk"])
@pytest.mark.parametrize("name,off,cov,rc", CASES, ids=[c[0] for c in CASES])
def test_exact_matches_brute_force_mc_of_both_uncertainties(region, name, off, cov, rc):
    """400k samples of (robot, pedestrian), counting centre pairs whose difference lies in
    the region (square: side 0.8 along Sigma_p's principal axes; disk: radius 0.8)."""
    got = exact(region, [P_HAT + off], [cov], rc)
    rng = np.random.default_rng([["square", "disk"].index(region), [c[0] for c in CASES].index(name)])
    q, se = mc_both(P_HAT, rc, P_HAT + off, cov, region, 0.8, 0.8, 400_000, rng)
    assert abs(got - q) <= 3 * se, (got, q, se)


def test_exact_footprint_variants_match_mc():
    """The square side follows risk.footprint (circumscribed 1.6, equal_area sqrt(pi) 0.8)."""
    off, cov, rc = [0.9, -0.6], rot_cov(0.3, 0.1, 0.8), rot_cov(0.2, 0.05, -0.3)
    rng = np.random.default_rng(11)
    for fp, side in (("circumscribed", 1.6), ("equal_area", math.sqrt(math.pi) * 0.8)):
        got = exact("square", [P_HAT + off], [cov], rc, footprint=fp)
        q, se = mc_both(P_HAT, rc, P_HAT + off, cov, "square", side, 0.8, 400_000, rng)
        assert abs(got - q) <= 3 * se, (fp, got, q, se)


def test_joint_of_independent_pedestrians_with_deterministic_robot():
    """Sigma_p = 0: the pedestrians' collision events are independent, so
    1 - prod(1 - P_o) is exact; brute force counts 'any pedestrian in the disk'."""
    mus = [P_HAT + [0.6, 0.2], P_HAT + [-0.3, -0.9], P_HAT + [1.1, 0.8]]
    covs = [rot_cov(0.2, 0.2, 0.0), rot_cov(0.3, 0.1, 0.5), rot_cov(0.15, 0.4, -1.0)]
    got = exact("disk", mus, covs, np.zeros((2, 2)))
    rng = np.random.default_rng(5)
    n = 400_000
    hit = np.zeros(n, dtype=bool)
    for mu, c in zip(mus, covs):
        x = rng.multivariate_normal(mu, c, size=n, method="eigh")
        hit |= ((x - P_HAT) ** 2).sum(-1) <= 0.64
    q = hit.mean()
    assert abs(got - q) <= 3 * math.sqrt(q * (1 - q) / n)


@pytest.mark.parametrize("s_ped,s_rob", [(0.01, 0.0), (0.05, 0.03), (0.2, 0.1), (0.6, 0.3), (1.5, 0.0)])
def test_disk_isotropic_is_noncentral_chi2(s_ped, s_rob):
    """Isotropic S = (s_ped^2 + s_rob^2) I: P = ncx2.cdf(R^2 / s^2, 2, |m|^2 / s^2), at
    distances from 0 to past the edge (float64; the quadrature's own error < 1e-6)."""
    s2 = s_ped**2 + s_rob**2
    for d in (0.0, 0.3, 0.75, 0.79, 0.81, 1.0, 1.6, 3.0):
        got = exact("disk", [P_HAT + [d * 0.6, d * 0.8]], [s_ped**2 * np.eye(2)], s_rob**2 * np.eye(2))
        ref = ncx2.cdf(0.64 / s2, 2, d * d / s2)
        assert got == pytest.approx(ref, abs=1e-6), (d, got, ref)
    # the public helper, float32
    x = torch.tensor([0.5, 2.0, 8.0, 30.0])
    nc = torch.tensor([0.0, 1.0, 5.0, 20.0])
    np.testing.assert_allclose(ncx2_cdf_2dof(x, nc).numpy(), ncx2.cdf(x.numpy(), 2, nc.numpy()), atol=2e-6)


def test_disk_table_matches_noncentral_chi2_on_a_dense_grid():
    """The per-std table with cubic Hermite reads (what the exact disk model evaluates)
    against scipy's ncx2 CDF on 2,501 distances x 10 stds from 5 mm to 1.2 m, including
    stds below the 1e-5 floor (the indicator): float64 within 3e-7 (interpolation), float32
    within 3e-6 (float32 arithmetic, as the direct quadrature), both at the rounded inputs."""
    from ducct.planning.risk.exact import ncx2_disk_table

    a = torch.linspace(0.0, 2.5, 2501, dtype=torch.float64)
    s = torch.tensor([1e-6, 0.005, 0.01, 0.02, 0.05, 0.1, 0.3, 0.5, 0.8, 1.2], dtype=torch.float64)
    A, S = (g.reshape(-1) for g in torch.meshgrid(a, s, indexing="ij"))
    for dt, tol in ((torch.float64, 3e-7), (torch.float32, 3e-6)):
        a_, s_ = A.to(dt), S.to(dt)
        an, sn = a_.double().numpy(), s_.double().numpy()  # the reference at the rounded inputs
        ref = np.where(sn < 1e-5, (an <= np.float32(0.8) if dt == torch.float32 else an <= 0.8).astype(float), ncx2.cdf(0.64 / sn**2, 2, an**2 / sn**2))
        got = ncx2_disk_table(a_, s_, 0.8).double().numpy()
        assert np.abs(got - ref).max() < tol, dt


@pytest.mark.parametrize("region", ["square", "disk"])
def test_zero_covariances_give_the_region_indicator(region):
    """Sigma_o = 0 and Sigma_p = 0 (ground-truth localization, a degenerate tube): P is
    1 inside the region and 0 outside, in float32 and float64, never NaN; a tiny robot
    covariance (1e-14) is the same."""
    inside = [[0.0, 0.0], [0.3, 0.3], [0.39, -0.2], [-0.1, 0.39]] if region == "square" else [[0.0, 0.0], [0.5, 0.5], [0.0, 0.79]]
    outside = [[0.41, 0.0], [0.5, 0.5], [1.0, -2.0]] if region == "square" else [[0.6, 0.6], [0.0, 0.81], [2.0, 0.0]]
    for dtype in (torch.float32, torch.float64):
        for rc in (np.zeros((2, 2)), 1e-14 * np.eye(2)):
            for off, want in [(o, 1.0) for o in inside] + [(o, 0.0) for o in outside]:
                got = exact(region, [P_HAT + off], [np.zeros((2, 2))], rc, dtype=dtype)
                assert got == want, (region, off, got, dtype)
    # one of the two zero: the other's Gaussian alone, still finite
    got = exact(region, [P_HAT + [0.3, 0.0]], [np.zeros((2, 2))], rot_cov(0.1, 0.0, 0.3))
    assert math.isfinite(got) and 0.0 < got < 1.0


def test_exact_is_batched_and_bounded():
    """(K, T) output for many rollouts and steps, within [0, 1], monotone in distance."""
    K, T = 7, 5
    pos = torch.zeros(K, T, 2)
    pos[..., 0] = 10.0 + torch.linspace(0.0, 3.0, K).view(K, 1)
    pos[..., 1] = 3.0
    mu = torch.tensor([[10.0, 3.0]]).expand(T, 2).unsqueeze(0).contiguous()
    cov = (0.05 * torch.eye(2)).expand(1, T, 2, 2).contiguous()
    tube = PredictionTube(np.array([0]), mu[:, 0], mu, cov)
    rc = (0.01 * torch.eye(2)).expand(T, 2, 2).contiguous()
    for region in ("square", "disk"):
        p = estimate_risk(RiskConfig(model="exact", region=region), pos, rc, tube).p
        assert p.shape == (K, T) and bool(((p >= 0) & (p <= 1)).all())
        assert bool((p[1:] <= p[:-1]).all())
