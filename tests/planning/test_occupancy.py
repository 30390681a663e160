"""Analytic robot occupancy (paper eq:occ_closed_form) and the grid kernels."""

import math

import numpy as np
import pytest
import torch
from scipy import integrate

from ducct.planning.occupancy import (
    box_kernel_cell_average,
    box_kernel_cell_integral,
    box_occupancy,
    box_occupancy_1d,
    disk_rect_area,
    footprint_side,
    principal_frame,
)


def _cov(s1, s2, theta):
    R = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    return R @ np.diag([s1**2, s2**2]) @ R.T


def _brute_force_occ(d, S, L):
    """P(d - y in the square of half side L oriented along S's principal axes),
    y ~ N(0, S): integrate the map-frame Gaussian density over the (rotated) square
    around d, parametrised by the square's own coordinates (numpy eigh frame)."""
    w, V = np.linalg.eigh(S)
    e1 = V[:, 1]  # major axis (the square's axes are the principal axes; sign/order irrelevant)
    e2 = np.array([-e1[1], e1[0]])
    Si = np.linalg.inv(S)
    c = 1.0 / (2 * math.pi * math.sqrt(np.linalg.det(S)))

    def f(b, a):
        y = d - (a * e1 + b * e2)
        return c * math.exp(-0.5 * y @ Si @ y)

    v, _ = integrate.dblquad(f, -L, L, -L, L, epsabs=1e-10, epsrel=1e-9)
    return v


@pytest.mark.parametrize("s1,s2,theta", [(0.3, 0.1, 0.6), (0.2, 0.05, -1.1), (0.15, 0.15, 0.0), (0.5, 0.02, 2.3)])
def test_closed_form_matches_brute_force_integration(s1, s2, theta):
    S = _cov(s1, s2, theta)
    L = 0.4
    pts = np.array([[0.0, 0.0], [0.3, -0.2], [0.6, 0.5], [-0.45, 0.1], [1.0, -0.9]])
    got = box_occupancy(torch.tensor(pts), torch.tensor(S), L).numpy()
    ref = np.array([_brute_force_occ(p, S, L) for p in pts])
    np.testing.assert_allclose(got, ref, atol=2e-7)
    # float32 path agrees
    got32 = box_occupancy(torch.tensor(pts, dtype=torch.float32), torch.tensor(S, dtype=torch.float32), L).numpy()
    np.testing.assert_allclose(got32, ref, atol=2e-6)


@pytest.mark.parametrize("footprint", ["paper", "circumscribed", "equal_area"])
@pytest.mark.parametrize("S", [_cov(0.3, 0.1, 0.6), _cov(0.05, 0.01, 2.0), np.zeros((2, 2))])
def test_integral_over_plane_is_footprint_area(footprint, S):
    side = footprint_side(footprint)
    L = side / 2
    h = 0.004
    ext = L + 6 * math.sqrt(max(np.linalg.eigvalsh(S).max(), 1e-12)) + 0.1
    g = torch.arange(-ext, ext, h, dtype=torch.float64) + h / 2  # cell centres
    X, Y = torch.meshgrid(g, g, indexing="ij")
    occ = box_occupancy(torch.stack((X, Y), -1), torch.tensor(S), L)
    # a zero covariance is the (rotated-by-0) box: the midpoint sum is exact up to edge cells
    assert float(occ.sum()) * h * h == pytest.approx(side**2, rel=5e-3)


def test_footprint_sides():
    assert footprint_side("paper") == pytest.approx(0.8)
    assert footprint_side("circumscribed") == pytest.approx(1.6)
    assert footprint_side("equal_area") == pytest.approx(math.sqrt(math.pi) * 0.8)
    with pytest.raises(ValueError, match="footprint"):
        footprint_side("round")


def test_zero_and_near_singular_covariance_give_box_indicator():
    L = 0.4
    pts = torch.tensor([[0.0, 0.0], [0.39, -0.39], [0.41, 0.0], [0.0, -0.41], [0.399, 0.399], [2.0, 2.0]])
    box = ((pts.abs() <= L).all(-1)).double()
    for S in (torch.zeros(2, 2), torch.diag(torch.tensor([1e-14, 0.0])), torch.full((2, 2), 1e-13)):
        for dt in (torch.float32, torch.float64):
            occ = box_occupancy(pts.to(dt), S.to(dt), L)
            assert torch.isfinite(occ).all()
            torch.testing.assert_close(occ.double(), box, atol=0, rtol=0)
    # one degenerate axis: indicator along it, erf along the other
    S = torch.diag(torch.tensor([0.04, 0.0], dtype=torch.float64))
    pts = pts.double()
    occ = box_occupancy(pts, S, L)
    expect = box_occupancy_1d(pts[:, 0], L, torch.tensor(0.04, dtype=torch.float64)) * (pts[:, 1].abs() <= L).double()
    torch.testing.assert_close(occ, expect)
    assert torch.isfinite(box_occupancy(pts, torch.tensor([[1e-30, 1e-30], [1e-30, 1e-30]]), L)).all()
    # exactly on the edge / corner: finite, in [0, 1]
    edge = torch.tensor([[0.4, 0.0], [0.4, 0.4], [-0.4, 0.4]], dtype=torch.float64)
    for S in (torch.zeros(2, 2, dtype=torch.float64), torch.eye(2, dtype=torch.float64) * 1e-12):
        occ = box_occupancy(edge, S, L)
        assert torch.isfinite(occ).all() and bool(((occ >= 0) & (occ <= 1)).all())


def test_batched_covariances_broadcast():
    S = torch.stack([torch.tensor(_cov(0.3, 0.1, a)) for a in (0.0, 0.5, 1.0)])  # (3, 2, 2)
    d = torch.tensor([[0.2, 0.1]]).double().expand(3, 4, 2) * torch.arange(1, 5).double().view(1, 4, 1)
    out = box_occupancy(d, S[:, None], 0.4)
    assert out.shape == (3, 4)
    for i in range(3):
        torch.testing.assert_close(out[i], box_occupancy(d[i], S[i], 0.4))


def test_principal_frame_matches_eigh():
    g = torch.Generator().manual_seed(0)
    A = torch.randn(50, 2, 2, generator=g, dtype=torch.float64)
    S = A @ A.transpose(-1, -2)
    lam, c, s = principal_frame(S)
    w = torch.linalg.eigvalsh(S)
    torch.testing.assert_close(lam, w.flip(-1))
    e1 = torch.stack((c, s), -1)
    torch.testing.assert_close((S @ e1.unsqueeze(-1)).squeeze(-1), lam[:, :1] * e1)
    # isotropic -> the map frame
    lam, c, s = principal_frame(torch.eye(2, dtype=torch.float64) * 0.3)
    assert float(c) == 1.0 and float(s) == 0.0


@pytest.mark.parametrize("lam", [0.0, 1e-12, 1e-4, 0.01, 0.2])
def test_cell_integrated_kernel_matches_quadrature(lam):
    L = 0.4
    edges = [(-1.0, -0.5), (-0.45, -0.35), (-0.1, 0.05), (0.38, 0.41), (0.3, 0.6), (0.7, 1.9)]
    a = torch.tensor([e[0] for e in edges], dtype=torch.float64)
    b = torch.tensor([e[1] for e in edges], dtype=torch.float64)
    got = box_kernel_cell_average(a, b, L, torch.tensor(lam, dtype=torch.float64)).numpy()
    for (lo, hi), v in zip(edges, got):
        if lam < 1e-10:  # lam -> 0: overlap length of [lo, hi] with [-L, L] over the width
            ref = max(0.0, min(hi, L) - max(lo, -L)) / (hi - lo)
        else:
            f = lambda x: float(box_occupancy_1d(torch.tensor(x, dtype=torch.float64), L, torch.tensor(lam, dtype=torch.float64)))
            ref = integrate.quad(f, lo, hi, points=[-L, L], epsabs=1e-13, limit=200)[0] / (hi - lo)
        assert v == pytest.approx(ref, abs=1e-9)


def test_cell_kernel_partition_integrates_to_side_and_is_continuous_at_zero_variance():
    L = 0.4
    e = torch.linspace(-3, 3, 601, dtype=torch.float64)
    for lam in (0.0, 1e-11, 1e-6, 0.05):
        tot = box_kernel_cell_integral(e[:-1], e[1:], L, torch.tensor(lam, dtype=torch.float64)).sum()
        assert float(tot) == pytest.approx(2 * L, abs=1e-9)
    k0 = box_kernel_cell_average(e[:-1], e[1:], L, torch.tensor(0.0, dtype=torch.float64))
    lam = 1e-9  # sigma = 3e-5 m: only the edge cells change, by at most sigma / (sqrt(2 pi) h)
    k1 = box_kernel_cell_average(e[:-1], e[1:], L, torch.tensor(lam, dtype=torch.float64))
    assert float((k0 - k1).abs().max()) <= math.sqrt(lam) / math.sqrt(2 * math.pi) / 0.01 * 1.001
    assert torch.isfinite(box_kernel_cell_average(e[:-1].float(), e[1:].float(), L, torch.tensor(0.0))).all()


def test_disk_rect_area_exact():
    r = 0.8
    big = disk_rect_area(*(torch.tensor(v, dtype=torch.float64) for v in (-1.0, 1.0, -1.0, 1.0)), r)
    assert float(big) == pytest.approx(math.pi * r * r, rel=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(10):
        x0, y0 = rng.uniform(-1.0, 0.8, 2)
        x1, y1 = x0 + rng.uniform(0.01, 0.9), y0 + rng.uniform(0.01, 0.9)
        ref = integrate.quad(lambda x: max(0.0, min(y1, math.sqrt(max(r * r - x * x, 0))) - max(y0, -math.sqrt(max(r * r - x * x, 0)))),
                             max(x0, -r), min(x1, r), limit=200, epsabs=1e-12)[0] if x1 > -r and x0 < r else 0.0
        got = disk_rect_area(*(torch.tensor(v, dtype=torch.float64) for v in (x0, x1, y0, y1)), r)
        assert float(got) == pytest.approx(ref, abs=1e-8)
    # a partition into cells sums to the disk area
    e = torch.linspace(-1, 1, 41, dtype=torch.float64)
    A = disk_rect_area(e[:-1].view(-1, 1), e[1:].view(-1, 1), e[:-1].view(1, -1), e[1:].view(1, -1), r)
    assert float(A.sum()) == pytest.approx(math.pi * r * r, rel=1e-12)
