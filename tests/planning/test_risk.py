"""Risk estimators of the paper model (DUCCT / DRA, issue 4): grid and mc against a
brute-force float64 integral, against each other, against the exact disk probability;
the footprint and normalisation options by their defining properties."""

import math

import numpy as np
import pytest
import torch
from scipy.stats import ncx2

from ducct.messages import PredictionTube
from ducct.planning.risk import RiskConfig, estimate_risk
from ducct.planning.risk.bench import make_scenario
from test_risk_reference import brute_force_paper, rot_cov

# three pedestrians: a sharp one (peak density 15.9 -> clipped to 1), a wide rotated
# one, a medium rotated one; five rollout positions around them
MEANS = np.array([[10.5, 3.2], [9.6, 2.5], [10.2, 3.9]])
COVS = np.stack([rot_cov(0.1, 0.1, 0.0), rot_cov(0.5, 0.2, 0.7), rot_cov(0.25, 0.12, -1.2)])
POS = np.array([[10.0, 3.0], [10.3, 3.1], [9.8, 2.8], [10.6, 3.5], [9.5, 3.3]])




def static_tube(means, covs, T: int = 1) -> PredictionTube:
    """Pedestrians standing still: mean (N, T, 2), cov (N, T, 2, 2) constant in t."""
    m = torch.tensor(np.asarray(means), dtype=torch.float32)
    c = torch.tensor(np.asarray(covs), dtype=torch.float32)
    n = m.shape[0]
    return PredictionTube(np.arange(n), m, m[:, None].expand(n, T, 2).contiguous(), c[:, None].expand(n, T, 2, 2).contiguous())


def one_step(cfg, pos, robot_cov, tube, seed=0):
    """estimate_risk for rollouts of one step: pos (K, 2), robot_cov (2, 2) -> RiskResult."""
    P = torch.tensor(np.asarray(pos), dtype=torch.float32)[:, None]
    rc = torch.tensor(np.asarray(robot_cov), dtype=torch.float32)[None]
    return estimate_risk(cfg, P, rc, tube, torch.Generator().manual_seed(seed))


CASES = [  # (kernel, robot covariance, footprint)
    ("erf", rot_cov(0.2, 0.06, 0.5), "paper"),
    ("erf", rot_cov(0.12, 0.12, 0.0), "equal_area"),
    ("erf", np.zeros((2, 2)), "circumscribed"),
    ("disk", np.zeros((2, 2)), "paper"),
]


@pytest.mark.parametrize("kernel,rc,footprint", CASES, ids=["erf-rot", "erf-iso-eqarea", "erf-zero-circ", "disk"])
def test_grid_and_mc_match_brute_force_integral(kernel, rc, footprint):
    """All three normalisations: grid within 1 % (+1e-4) of a 4-mm float64 midpoint
    integral (measured: <= 0.55 %, mostly the reference's own error at the square's
    edge for a deterministic robot), mc within 3 of its standard errors."""
    tube = static_tube(MEANS, COVS)
    probe = RiskConfig(kernel=kernel, footprint=footprint)
    ref = brute_force_paper(POS, rc, MEANS, COVS, kernel, probe.side, probe.l_combined)
    for norm in ("paper", "area", "self"):
        cfg = RiskConfig(kernel=kernel, footprint=footprint, normalisation=norm)
        grid = one_step(cfg, POS, rc, tube).p[:, 0].numpy()
        np.testing.assert_allclose(grid, ref[norm], rtol=1e-2, atol=1e-4, err_msg=norm)
        mc = one_step(RiskConfig.from_any(cfg, estimator="mc"), POS, rc, tube, seed=1)
        z = (mc.p[:, 0].numpy() - ref[norm]) / mc.stderr[:, 0].numpy()
        assert np.abs(z).max() < 3.0, (norm, z)


@pytest.mark.parametrize("kernel,aniso,seed", [("erf", False, 0), ("erf", True, 2), ("disk", False, 3), ("disk", True, 0)])
def test_grid_agrees_with_mc_on_random_scenarios(kernel, aniso, seed):
    """Seeded corridor-like scenes (8 pedestrians, K = 48, T = 12, rotated one-tube
    robot covariance): over the (k, t) entries with se > 0, |grid - mc| <= 3 se for at
    least 99 % and <= 4.5 se for all, and the mean of z^2 is <= 1.6 (1 if grid were
    exact and se exact; entries share mc's samples, so they are correlated).
    Measured on 16 scenes: mean z^2 0.8-1.5, max |z| <= 3.6."""
    pos, rc, tube = make_scenario(K=48, T=12, n_ped=8, seed=seed, anisotropic=aniso, sd0=0.08, spread=3.0)
    base = RiskConfig.ducct() if kernel == "erf" else RiskConfig.dra()
    grid = estimate_risk(base, pos, rc, tube).p
    mc = estimate_risk(RiskConfig.from_any(base, estimator="mc"), pos, rc, tube, torch.Generator().manual_seed(100 + seed))
    assert float(grid.max()) > 0.02  # the scene has real risk
    ok = mc.stderr > 0
    z = ((grid - mc.p) / mc.stderr)[ok]
    assert float((z.abs() <= 3).float().mean()) >= 0.99
    assert float(z.abs().max()) <= 4.5
    assert float((z * z).mean()) <= 1.6


@pytest.mark.parametrize("d", [0.0, 0.6, 1.2, 2.0])
def test_dra_matches_exact_probability_of_gaussian_centre_in_disk(d):
    """DRA (disk kernel, mean-in-disk normalisation, deterministic robot) with one
    isotropic pedestrian whose density never reaches the clip (sigma 0.45 m: peak
    0.79) estimates P(|x_o - p| <= r) = ncx2.cdf(r^2/s^2, 2, d^2/s^2)."""
    s, r = 0.45, 0.8
    tube = static_tube([[10.0 + d, 3.0]], [s * s * np.eye(2)])
    ref = ncx2.cdf(r * r / (s * s), 2, d * d / (s * s))
    pos, zero = [[10.0, 3.0]], np.zeros((2, 2))
    grid = float(one_step(RiskConfig.dra(), pos, zero, tube).p[0, 0])
    assert grid == pytest.approx(ref, rel=1e-2, abs=1e-5)  # measured -0.16 % (d = 0) .. -0.65 % (d = 2)
    mc = one_step(RiskConfig.dra(estimator="mc"), pos, zero, tube, seed=3)
    assert abs(float(mc.p[0, 0]) - ref) <= 3 * float(mc.stderr[0, 0]) + 1e-6


def test_normalisation_defining_properties():
    """paper = area * M / A_t (A_t the box area) for the same samples / cells; with a
    disk kernel self = area (int_B k = pi r^2 = M); with unclipped densities and a
    deterministic robot, area = the probability of the pedestrian centre in the
    footprint (the unbiased integral) for one pedestrian, here the exact model's square."""
    tube = static_tube(MEANS, COVS)
    zero = np.zeros((2, 2))
    box = np.ptp(POS, axis=0) + 0.8  # rollout box inflated by L = 0.4 on each side
    for est in ("grid", "mc"):
        r = {n: one_step(RiskConfig(estimator=est, normalisation=n), POS, zero, tube, seed=4).p[:, 0] for n in ("paper", "area")}
        torch.testing.assert_close(r["paper"], r["area"] * 0.64 / float(box[0] * box[1]), rtol=1e-5, atol=1e-7)
        d = {n: one_step(RiskConfig.dra(estimator=est, normalisation=n), POS, zero, tube, seed=4).p[:, 0] for n in ("self", "area")}
        torch.testing.assert_close(d["self"], d["area"], rtol=2e-3 if est == "grid" else 0.05, atol=1e-4)
    one = static_tube(MEANS[1:2], [rot_cov(0.5, 0.4, 0.7)])  # peak density 0.80: never clipped
    area = one_step(RiskConfig(normalisation="area"), POS, zero, one).p[:, 0]
    exact = one_step(RiskConfig(model="exact", region="square"), POS, zero, one).p[:, 0]
    torch.testing.assert_close(area, exact, rtol=3e-3, atol=1e-4)


def test_footprint_options_by_their_defining_property():
    """Against a nearly uniform pedestrian density c (sigma 4 m), the area-normalised
    risk of a deterministic robot is c * (footprint area): circumscribed / paper = 4
    (side 2 l vs l) and equal_area = the disk's (area pi l^2). (sigma 20 m: the density
    varies by < 0.2 % over the 1.6-m square.)"""
    tube = static_tube([[10.0, 3.0]], [400.0 * np.eye(2)])
    pos, zero = [[10.0, 3.0]], np.zeros((2, 2))
    risk = {fp: float(one_step(RiskConfig(footprint=fp, normalisation="area"), pos, zero, tube).p[0, 0])
            for fp in ("paper", "circumscribed", "equal_area")}
    disk = float(one_step(RiskConfig.dra(normalisation="area"), pos, zero, tube).p[0, 0])
    c = 1.0 / (2 * math.pi * 400.0)
    assert risk["paper"] == pytest.approx(c * 0.64, rel=1e-2)
    assert risk["circumscribed"] / risk["paper"] == pytest.approx(4.0, rel=2e-3)
    assert risk["equal_area"] == pytest.approx(disk, rel=2e-3)


@pytest.mark.parametrize("cfg", [RiskConfig.ducct(), RiskConfig.ducct(estimator="mc"), RiskConfig.dra(), RiskConfig.dra(estimator="mc"),
                                 RiskConfig(model="exact", region="disk")], ids=["ducct-grid", "ducct-mc", "dra-grid", "dra-mc", "exact"])
def test_risk_is_zero_without_pedestrians_and_grows_as_one_approaches(cfg):
    pos = torch.tensor([[[10.0, 3.0]] * 3])  # (1, 3, 2)
    rc = torch.diag(torch.tensor([0.01, 0.004])).expand(3, 2, 2).contiguous()
    gen = torch.Generator().manual_seed(0)
    for tube in (None, PredictionTube.empty(3)):
        res = estimate_risk(cfg, pos, rc, tube, gen)
        assert res.p.shape == (1, 3) and float(res.p.abs().max()) == 0.0
    ps = []
    for d in (4.0, 2.0, 1.5, 1.0, 0.5, 0.0):
        tube = static_tube([[10.0 + d, 3.0]], [0.04 * np.eye(2)], T=3)
        ps.append(float(estimate_risk(cfg, pos, rc, tube, gen).p[0, 0]))
    assert ps[0] < 1e-9, ps
    assert all(b > a for a, b in zip(ps[1:], ps[2:])), ps
    assert ps[-1] > 0.05, ps  # above the rejection threshold when on top of the robot


def test_zero_covariances_never_nan():
    """Ground-truth localization (Sigma_p = 0) and a degenerate pedestrian covariance."""
    tube = static_tube([[10.3, 3.0], [9.9, 3.1]], [np.zeros((2, 2)), np.diag([0.04, 0.0])], T=2)
    pos = torch.tensor([[[10.0, 3.0], [10.1, 3.0]], [[10.2, 3.2], [10.4, 3.1]]])
    for cfg in (RiskConfig.ducct(), RiskConfig.ducct(grid_eval="direct"), RiskConfig.dra(), RiskConfig.ducct(estimator="mc"),
                RiskConfig(model="exact"), RiskConfig(model="exact", region="disk")):
        for rc in (torch.zeros(2, 2, 2), torch.full((2, 2, 2), 1e-14)):
            p = estimate_risk(cfg, pos, rc, tube, torch.Generator().manual_seed(0)).p
            assert torch.isfinite(p).all() and (p >= 0).all(), (cfg, p)


def test_mc_is_reproducible_and_independent_of_chunking():
    pos, rc, tube = make_scenario(K=16, T=6, n_ped=4, seed=5)
    a = estimate_risk(RiskConfig.ducct(estimator="mc", n_mc=3000), pos, rc, tube, torch.Generator().manual_seed(9))
    b = estimate_risk(RiskConfig.ducct(estimator="mc", n_mc=3000, mc_chunk=700), pos, rc, tube, torch.Generator().manual_seed(9))
    torch.testing.assert_close(a.p, b.p, rtol=1e-5, atol=1e-7)
    with pytest.raises(ValueError, match="Generator"):
        estimate_risk(RiskConfig.ducct(estimator="mc"), pos, rc, tube, None)


@pytest.mark.parametrize("key,value", [("estimator", "sobol"), ("kernel", "box"), ("footprint", "inscribed"), ("normalisation", "mean"),
                                       ("model", "true"), ("region", "circle"), ("sigma", 1.5), ("n_mc", 0), ("grid_h_min", -1.0)])
def test_bad_risk_values_are_one_line_errors(key, value):
    with pytest.raises(ValueError, match=f"risk.{key}") as e:
        RiskConfig(**{key: value})
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="unknown config key"):
        RiskConfig.from_any({"n_samples": 5})


def test_disk_kernel_cache_does_not_change_results():
    """The DRA grid caches its kernel spectra: a cold cache, a warm one, and one warmed by
    other scenes give bitwise-identical estimates."""
    from ducct.planning.risk import grid

    pos, rc, tube = make_scenario(K=32, T=8, n_ped=5, seed=7)
    grid._DISK_SPECTRA.clear()
    cold = estimate_risk(RiskConfig.dra(), pos, rc, tube).p
    warm = estimate_risk(RiskConfig.dra(), pos, rc, tube).p
    for s in (1, 2):
        other = make_scenario(K=32, T=8, n_ped=5, seed=s)
        estimate_risk(RiskConfig.dra(), *other)
    after = estimate_risk(RiskConfig.dra(), pos, rc, tube).p
    assert torch.equal(cold, warm) and torch.equal(cold, after) and float(cold.max()) > 0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rotated_cover_cpu_pass_equals_the_torch_ops(seed):
    """The CPU pass of the rotated grid's coverage (compiled) and the torch ops (every
    other device) agree bitwise; hand-checked cells: one well inside B_t covers 1, one
    centred on a slab edge of an unrotated grid covers 1/2, one far outside 0."""
    from ducct.planning.risk.grid import _rotated_cover, _rotated_cover_torch

    g = torch.Generator().manual_seed(seed)
    Ta, H, W = 5, 23, 31
    th = torch.rand(Ta, generator=g) * math.pi - math.pi / 2
    cs, sn = th.cos(), th.sin()
    half = 0.5 + torch.rand(Ta, 2, generator=g)
    h1, h2 = 0.03 + 0.05 * torch.rand(Ta, generator=g), 0.03 + 0.05 * torch.rand(Ta, generator=g)
    e1 = cs.abs() * half[:, 0] + sn.abs() * half[:, 1]
    e2 = sn.abs() * half[:, 0] + cs.abs() * half[:, 1]
    u1 = -e1.view(-1, 1) + (torch.arange(H) + 0.5) * (2 * e1 / H).view(-1, 1)
    u2 = -e2.view(-1, 1) + (torch.arange(W) + 0.5) * (2 * e2 / W).view(-1, 1)
    got = _rotated_cover(cs, sn, u1, u2, half, h1, h2)
    assert torch.equal(got, _rotated_cover_torch(cs, sn, u1, u2, half, h1, h2))
    u1[1, 2], u2[3, 4] = float("nan"), float("inf")  # non-finite input: the same NaNs
    torch.testing.assert_close(_rotated_cover(cs, sn, u1, u2, half, h1, h2),
                               _rotated_cover_torch(cs, sn, u1, u2, half, h1, h2), rtol=0, atol=0, equal_nan=True)
    assert float(got.min()) >= 0.0 and float(got.max()) <= 1.0 and float(got.max()) == 1.0
    one = torch.ones(1)
    edge = _rotated_cover(one, 0 * one, torch.tensor([[0.0, 1.0, 5.0]]), torch.tensor([[0.0]]),
                          torch.tensor([[1.0, 1.0]]), 0.1 * one, 0.1 * one)
    assert edge.flatten().tolist() == pytest.approx([1.0, 0.5, 0.0], abs=1e-6)


def test_footprint_corner_reads_cpu_pass_equals_the_torch_gather():
    """The 16 corner reads per rollout of the DUCCT footprint integral: the CPU pass equals
    torch's gather bitwise (a hand-read corner too); it declines an index off the lattice
    or NaN, which torch's gather then refuses with an error, as before the pass."""
    from ducct.planning.risk.grid import _corner_values, _corner_values_cpu, _corner_values_torch

    g = torch.Generator().manual_seed(6)
    Ta, Ch, Hn, Wn, K = 4, 2, 9, 13, 30
    C = torch.randn(Ta, Ch, Hn, Wn, generator=g)
    i0 = torch.floor(torch.rand(Ta, 2, K, generator=g) * (Hn - 1))
    j0 = torch.floor(torch.rand(Ta, 2, K, generator=g) * (Wn - 1))
    got = _corner_values(C, i0, j0)
    assert got.shape == (Ta, Ch, 4, 2, 2, K) and torch.equal(got, _corner_values_torch(C, i0, j0))
    t, k = 2, 7  # node 3 (i + 1, j + 1) of the (j edge 1, i edge 0) corner
    assert float(got[t, 1, 3, 1, 0, k]) == float(C[t, 1, int(i0[t, 0, k]) + 1, int(j0[t, 1, k]) + 1])
    v = torch.empty_like(got)
    for bad in (float("nan"), Hn - 1.0, -1.0):
        i_bad = i0.clone()
        i_bad[1, 1, 3] = bad
        assert not _corner_values_cpu(C.numpy(), i_bad.numpy(), j0.numpy(), v.numpy())
    with pytest.raises(RuntimeError):
        _corner_values(C, i_bad, j0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bucket_ped_terms_and_pack_cpu_passes_equal_the_torch_ops(seed):
    """The pedestrians' grid terms of a bucket (gather of the relevant ones, packed first,
    and their mean / precision in the grid frame, log norm) and the repacking of a subset:
    the CPU passes equal the torch ops bitwise; by hand, an isotropic pedestrian of
    variance 0.25 at the grid centre has terms (0, 0, 4, 0, 4, log norm)."""
    from ducct.planning.risk.common import PedGaussians
    from ducct.planning.risk.grid import _bucket_ped_terms, _bucket_ped_terms_torch, _pack, _pack_torch

    g = torch.Generator().manual_seed(seed)
    N, T, Ta = 7, 12, 5
    cov = torch.randn(N, T, 2, 2, generator=g)
    cov = cov @ cov.transpose(-1, -2) * 0.1 + 0.01 * torch.eye(2)
    peds = PedGaussians.from_tube(torch.randn(N, T, 2, generator=g) * 3.0, cov)
    ta = torch.sort(torch.randperm(T, generator=g)[:Ta]).values
    rel_a = torch.rand(Ta, N, generator=g) < 0.5
    rel_a[:, seed] = True  # every step has a relevant pedestrian, as in grid_risk
    ctr = torch.randn(Ta, 2, generator=g)
    th = torch.rand(Ta, generator=g) * 3.0
    args = (peds, rel_a, ta, ctr, torch.cos(th), torch.sin(th))
    terms, pv = _bucket_ped_terms(*args)
    ref, pv_ref = _bucket_ped_terms_torch(*args)
    assert terms.shape == (Ta, int(rel_a.sum(1).max()), 6) and torch.equal(pv, pv_ref)
    torch.testing.assert_close(terms, ref, rtol=0, atol=0)
    sub = pv & (torch.rand(pv.shape, generator=g) < 0.5)
    sub[:, 0] = pv[:, 0]
    for got, want in zip(_pack(terms, sub), _pack_torch(terms, sub)):
        assert torch.equal(got, want)
    iso = PedGaussians.from_tube(torch.zeros(1, 1, 2), 0.25 * torch.eye(2).expand(1, 1, 2, 2))
    one, _ = _bucket_ped_terms(iso, torch.ones(1, 1, dtype=torch.bool), torch.zeros(1, dtype=torch.long),
                               torch.zeros(1, 2), torch.ones(1), torch.zeros(1))
    assert one[0, 0].tolist() == pytest.approx([0.0, 0.0, 4.0, 0.0, 4.0, math.log(1.0 / (2 * math.pi * 0.25))], abs=1e-6)


@pytest.mark.parametrize("separable", [True, False])
def test_one_minus_on_grid_cpu_exponents_equal_the_torch_ops(separable):
    """prod_o (1 - N_o) on the grid from the CPU pass of the exponents (and the bmm for the
    non-separable pedestrians) equals the torch ops bitwise, padded entries included; by
    hand, one pedestrian with density e^{-1/2} at a node gives 1 - e^{-1/2}."""
    from ducct.planning.risk.grid import _one_minus_on_grid, _one_minus_on_grid_torch

    g = torch.Generator().manual_seed(int(separable))
    Ta, Nr, H, W = 3, 4, 9, 11
    terms = torch.randn(Ta, Nr, 6, generator=g)
    terms[..., 2] = terms[..., 2].abs() + 0.5  # M11, M22 > 0
    terms[..., 4] = terms[..., 4].abs() + 0.5
    terms[..., 3] = 0.0 if separable else 0.3 * terms[..., 3]
    terms[..., 5] = -terms[..., 5].abs()  # log norm <= 0: densities <= 1
    pv = torch.rand(Ta, Nr, generator=g) < 0.7
    pv[:, 0] = True
    u1, u2 = torch.randn(Ta, H, generator=g), torch.randn(Ta, W, generator=g)
    for clip in (True, False):
        got = _one_minus_on_grid(terms, pv, u1, u2, separable, clip)
        torch.testing.assert_close(got, _one_minus_on_grid_torch(terms, pv, u1, u2, separable, clip), rtol=0, atol=0)
    one = torch.tensor([[[0.0, 0.0, 1.0, 0.0, 1.0, 0.0]]])  # unit precision, norm 1, at (0, 0)
    at = _one_minus_on_grid(one, torch.ones(1, 1, dtype=torch.bool), torch.tensor([[1.0]]), torch.tensor([[0.0]]),
                            separable)
    assert float(at) == pytest.approx(1.0 - math.exp(-0.5), abs=1e-7)


@pytest.mark.parametrize("up", [1, 2])
def test_cumulative_matrix_cpu_passes_equal_the_torch_ops(up, monkeypatch):
    """The DUCCT grid's cumulative matrices: the CPU passes around torch's erf and exp give
    the torch ops' values bitwise, a zero-variance step (the box limit max(x, 0)) included;
    and a row sums its cells' Phi integrals, Gs(z) - Gs(z - H h): at the top edge z = H h,
    for sigma = 1e-4, H h - sigma phi(0)."""
    import ducct.planning.risk.grid as grid

    g = torch.Generator().manual_seed(up)
    H = 17
    h = 0.02 + 0.05 * torch.rand(4, generator=g)
    lam = 0.01 * torch.rand(4, generator=g)
    lam[1] = 0.0
    got = grid._cumulative_matrix(H, up, h, lam)
    monkeypatch.setattr(grid, "cpu_pass", lambda x: False)
    ref = grid._cumulative_matrix(H, up, h, lam)
    assert got.shape == (4, up * H + 1, H)
    torch.testing.assert_close(got, ref, rtol=0, atol=0)
    tight = grid._cumulative_matrix(H, up, h, torch.full((4,), 1e-8))
    torch.testing.assert_close(tight[:, -1].sum(-1), H * h - 1e-4 / math.sqrt(2.0 * math.pi), rtol=1e-5, atol=0)


def test_bilinear_sublattice_cpu_pass_equals_the_torch_ops():
    """The DRA grid's interpolation on its fine lattice: the CPU pass (compiled) and the
    torch ops agree bitwise, on the whole lattice and on a window of node rows starting at
    row0 (what grid_risk passes: the same values); zero weights read the node itself."""
    from ducct.planning.risk.grid import _bilinear_sublattice, _bilinear_sublattice_torch, _lerp_index

    g = torch.Generator().manual_seed(4)
    Ta, C, up, H, W, K = 3, 2, 2, 9, 11, 50
    J = torch.randn(Ta, C, up, up, H, W, generator=g)
    i0, wi = _lerp_index(3.0 + torch.rand(Ta, K, generator=g) * 10.0, up, H)  # fine rows 3..13: nodes 1..7
    j0, wj = _lerp_index(torch.rand(Ta, K, generator=g) * up * W, up, W)
    full = _bilinear_sublattice(J, i0, wi, j0, wj, up, torch.zeros(Ta))
    assert full.shape == (Ta, C, K) and torch.equal(full, _bilinear_sublattice_torch(J, i0, wi, j0, wj, up, torch.zeros(Ta)))
    row0 = torch.floor(i0.amin(dim=1) / up)
    R = int((torch.floor((i0.amax(dim=1) + 1) / up) - row0).max()) + 1
    window = torch.stack([J[t, :, :, :, int(row0[t]):int(row0[t]) + R] for t in range(Ta)])
    assert R < H and torch.equal(_bilinear_sublattice(window, i0, wi, j0, wj, up, row0), full)
    z = torch.zeros(1, 1)  # fine index (3, 4) -> node (1, 2), sub-shift (1, 0)
    exact = _bilinear_sublattice(J[:1], z + 3, z, z + 4, z, up, torch.zeros(1))
    assert float(exact[0, 0, 0]) == float(J[0, 0, 1, 0, 1, 2])


@pytest.mark.parametrize("n_ped", [1, 3, 20])
@pytest.mark.parametrize("clip", [True, False])
def test_separable_joint_cpu_pass_equals_the_torch_ops(n_ped, clip):
    """prod_o (1 - p_o) of separable pedestrian densities on the grid: the CPU pass
    (compiled) and the torch ops (outer products, clamp, torch.prod) agree bitwise,
    densities above 1 (clipped or not) included."""
    from ducct.planning.risk.grid import _product_of_factors, _separable_one_minus

    g = torch.Generator().manual_seed(n_ped)
    E1 = torch.rand(4, n_ped, 17, generator=g) * 1.6
    E2 = torch.rand(4, n_ped, 13, generator=g) * 1.3
    ref = _product_of_factors(torch.mul(E1.unsqueeze(-1), E2.unsqueeze(-2)).neg_().add_(1.0), clip)
    got = _separable_one_minus(E1, E2, clip)
    assert got.shape == (4, 17, 13) and torch.equal(got, ref)
    if clip:  # a density above 1 clips its factor to 0
        assert bool((got >= 0).all()) and bool((got == 0).any())
