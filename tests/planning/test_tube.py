"""One-tube unscented transform of the localization belief (paper Sec. IV-A)."""

import math

import numpy as np
import pytest
import torch

from ducct.messages import PoseBelief
from ducct.planning import dynamics
from ducct.planning.tube import robot_position_cov, robot_tube, unscented_tube

T, DT = 40, 0.05


def _controls():
    t = torch.linspace(0, 3, T, dtype=torch.float64)
    return torch.stack((0.9 + 0.1 * torch.cos(t), 0.8 * torch.sin(t)), -1)


def _mc_moments(x0, P0, U, n=200_000, seed=0):
    g = torch.Generator().manual_seed(seed)
    C = torch.linalg.cholesky(P0)
    xs = x0 + torch.randn(n, 3, generator=g, dtype=torch.float64) @ C.T
    traj = dynamics.rollout(xs, U.expand(n, T, 2), DT)[:, :, :2]
    m = traj.mean(0)
    d = traj - m
    return m, torch.einsum("ntk,ntl->tkl", d, d) / (n - 1)


@pytest.mark.parametrize("resample,cov_tol", [(False, 0.02), (True, 0.03)])
def test_ut_matches_large_monte_carlo(resample, cov_tol):
    """Position block mean within 2 mm and covariance within 2 % (Frobenius, relative)
    of a 200k-sample MC propagation of the same Gaussian, at every step; heading std
    0.39 rad, strongly nonlinear. (MC's own relative error on the covariance ~0.3 %.)"""
    x0 = torch.tensor([1.0, 2.0, 0.3], dtype=torch.float64)
    A = torch.tensor([[0.3, 0.05, 0.02], [0.05, 0.2, -0.03], [0.02, -0.03, 0.15]], dtype=torch.float64)
    P0 = A @ A.T
    U = _controls()
    mean, cov = unscented_tube(x0, P0, U, DT, resample=resample)
    assert mean.shape == (T + 1, 3) and cov.shape == (T + 1, 3, 3)
    m_ref, c_ref = _mc_moments(x0, P0, U)
    assert float((mean[:, :2] - m_ref).norm(dim=-1).max()) < 2e-3
    rel = (cov[:, :2, :2] - c_ref).flatten(1).norm(dim=1) / c_ref.flatten(1).norm(dim=1)
    assert float(rel.max()) < cov_tol
    torch.testing.assert_close(cov[0], P0)
    torch.testing.assert_close(mean[0], x0)


def test_ut_realistic_amcl_belief_float32():
    """AMCL-like belief (0.2 m along, 0.08 m across, 0.05 rad): float32 in and out, 1 %."""
    x0 = torch.tensor([10.0, 3.0, 0.1])
    P0 = torch.diag(torch.tensor([0.04, 0.0064, 0.0025]))
    U = _controls().float()
    mean, cov = unscented_tube(x0, P0, U, DT)
    assert mean.dtype == torch.float32 and cov.dtype == torch.float32
    m_ref, c_ref = _mc_moments(x0.double(), P0.double(), U.double())
    rel = (cov[:, :2, :2].double() - c_ref).flatten(1).norm(dim=1) / c_ref.flatten(1).norm(dim=1)
    assert float(rel.max()) < 0.01


def test_zero_covariance_gives_zero_tube_and_the_nominal_rollout():
    x0 = torch.tensor([1.0, 2.0, 0.3])
    U = _controls().float()
    mean, cov = unscented_tube(x0, torch.zeros(3, 3), U, DT)
    assert torch.isfinite(mean).all() and torch.isfinite(cov).all()
    assert float(cov.abs().max()) == 0.0
    torch.testing.assert_close(mean, dynamics.rollout(x0, U[None], DT)[0], atol=1e-5, rtol=0)


@pytest.mark.parametrize(
    "P0",
    [
        torch.diag(torch.tensor([0.0, 0.0, 0.1])),  # heading only
        torch.diag(torch.tensor([0.04, 0.0, 0.0])),  # one position axis only
        torch.tensor([[0.04, 0.04, 0.0], [0.04, 0.04, 0.0], [0.0, 0.0, 0.0]]),  # rank 1, correlated
        torch.tensor([[0.04, 0.0, 0.0], [0.0, -1e-9, 0.0], [0.0, 0.0, 0.01]]),  # slightly indefinite
    ],
)
def test_singular_covariances_stay_finite_and_psd(P0):
    mean, cov = unscented_tube(torch.tensor([0.0, 0.0, 0.0]), P0, _controls().float(), DT)
    assert torch.isfinite(mean).all() and torch.isfinite(cov).all()
    ev = torch.linalg.eigvalsh(cov.double())
    assert float(ev.min()) > -1e-6


def test_heading_is_circular_near_pi():
    """Belief straddling +-pi: the mean heading stays near pi (not 0) and the heading
    variance is not inflated by the wrap."""
    x0 = torch.tensor([0.0, 0.0, math.pi - 0.01], dtype=torch.float64)
    P0 = torch.diag(torch.tensor([0.01, 0.01, 0.05**2], dtype=torch.float64))
    U = torch.zeros(T, 2, dtype=torch.float64)
    U[:, 0] = 1.0
    mean, cov = unscented_tube(x0, P0, U, DT)
    assert float(torch.cos(mean[:, 2] - math.pi).min()) > 0.999
    torch.testing.assert_close(cov[:, 2, 2], torch.full((T + 1,), 0.05**2, dtype=torch.float64))
    # driving straight along -x: along-track variance unchanged, cross-track grows with the heading spread
    assert float(cov[-1, 1, 1]) > float(cov[0, 1, 1])


def test_small_alpha_scaling_agrees():
    x0 = torch.tensor([1.0, 2.0, 0.3], dtype=torch.float64)
    P0 = torch.diag(torch.tensor([0.02, 0.01, 0.01], dtype=torch.float64))
    U = _controls()
    _, c1 = unscented_tube(x0, P0, U, DT)
    _, c2 = unscented_tube(x0, P0, U, DT, alpha=1e-3, beta=2.0, kappa=0.0)
    torch.testing.assert_close(c1[:, :2, :2], c2[:, :2, :2], rtol=2e-2, atol=1e-6)
    with pytest.raises(ValueError):
        unscented_tube(x0, P0, U, DT, alpha=1.0, kappa=-3.0)


def test_robot_position_cov_helper():
    belief = PoseBelief(mean=np.array([1.0, 2.0, 0.3]), cov=np.diag([0.04, 0.01, 0.0025]))
    U = _controls().float()
    pc = robot_position_cov(belief, U, DT)
    assert pc.shape == (T + 1, 2, 2) and pc.dtype == torch.float32 and pc.device == U.device
    mean, cov = robot_tube(belief, U, DT)
    torch.testing.assert_close(pc, cov[:, :2, :2])
    torch.testing.assert_close(pc[0], torch.tensor([[0.04, 0.0], [0.0, 0.01]]))
    zero = robot_position_cov(PoseBelief(np.zeros(3), np.zeros((3, 3))), U, DT)
    assert float(zero.abs().max()) == 0.0


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu():
    x0 = torch.tensor([1.0, 2.0, 0.3])
    P0 = torch.diag(torch.tensor([0.04, 0.01, 0.01]))
    U = _controls().float()
    m, c = unscented_tube(x0, P0, U, DT)
    mg, cg = unscented_tube(x0.cuda(), P0.cuda(), U.cuda(), DT)
    assert mg.device.type == "cuda"
    torch.testing.assert_close(cg.cpu(), c, atol=1e-6, rtol=1e-5)
