"""The exact model's compiled CPU passes (``ducct/planning/risk/exact_passes.py``) against
their torch twins: the same float32 results bitwise, on random disk scenes that reach
every branch (isotropic and elongated pairs, far / deep / negligible triples, each line
order, the 1-D reduction, point-mass stds), and against hand values."""

import math

import numpy as np
import pytest
import torch

import ducct.planning.risk.exact as ex
from ducct.messages import PredictionTube
from ducct.planning.risk import RiskConfig, estimate_risk


def _torch_only(monkeypatch):
    monkeypatch.setattr(ex, "cpu_pass", lambda x: False)


def _cov(major, minor, ang):
    c, s = math.cos(ang), math.sin(ang)
    V = np.array([[c, -s], [s, c]])
    return V @ np.diag([major**2, minor**2]) @ V.T


def test_disk_lookup_pass_equals_the_torch_ops(monkeypatch):
    """Random distances over and beyond the tables' ranges, one row per distance and one
    per a-row, a point-mass std included; by hand: far outside reads 0 (< 1e-9), the centre 1 - exp(-R^2 / 2 s^2), the
    point-mass row the indicator of a <= R."""
    g = torch.Generator().manual_seed(0)
    s = torch.tensor([0.0, 0.01, 0.05, 0.2, 0.7], dtype=torch.float64)
    tabs = ex.disk_tables(s, 0.8)
    a = torch.rand(5, 333, generator=g) * 6.0
    row = torch.arange(5).view(-1, 1)
    row_flat = torch.randint(0, 5, (5, 333), generator=g)
    got = ex.disk_lookup(tabs, a, row), ex.disk_lookup(tabs, a, row_flat)
    _torch_only(monkeypatch)
    want = ex.disk_lookup(tabs, a, row), ex.disk_lookup(tabs, a, row_flat)
    for x, y in zip(got, want):
        assert torch.equal(x, y)
    assert torch.equal(got[0][0], (a[0] <= 0.8).float())
    hand = ex.disk_lookup(tabs, torch.tensor([[5.0, 0.0]]), torch.tensor([[3]]))
    assert float(hand[0, 0]) < 1e-9 and abs(float(hand[0, 1]) - (1.0 - math.exp(-8.0))) < 1e-6


def _scene(seed, n_peds=9, K=64, T=6, wide=False):
    """Pedestrians within 1.6 m (every third isotropic, one point-mass minor std); wide:
    stds 0.1-0.5 m against a robot of 0.01-0.1 m (the conditioned stage's Gauss-Hermite
    rules), else 5 mm-0.5 m against 0.01-0.4 m (mostly its adaptive cubature)."""
    rng = np.random.default_rng(seed)
    mean = rng.uniform(-1.6, 1.6, (n_peds, T, 2))
    cov = np.zeros((n_peds, T, 2, 2))
    for o in range(n_peds):
        for t in range(T):
            major = 10 ** rng.uniform(-1.0 if wide else -2.3, -0.3)
            kind = o % 3
            minor = major if kind == 0 else major / 10 ** rng.uniform(0.0, 0.3 if wide else 1.7)
            cov[o, t] = _cov(major, 0.0 if (o == 4 and t == 0) else minor, rng.uniform(0, math.pi))
    pos = rng.uniform(-0.5, 0.5, (K, T, 2))
    top = 0.1 if wide else 0.4
    rc = np.stack([_cov(rng.uniform(0.01, top), rng.uniform(0.0, top / 2), rng.uniform(0, math.pi)) for _ in range(T)])
    f = lambda x: torch.tensor(x, dtype=torch.float32)  # noqa: E731
    return f(pos), f(rc), f(mean), f(cov)


@pytest.mark.parametrize("seed,wide", [(0, False), (1, False), (2, False), (3, True), (4, True)])
def test_pair_probabilities_pass_equals_the_torch_ops(seed, wide, monkeypatch):
    """``_pair_probs`` on the disk (elongated S: the triple tests, every line order and the
    1-D reduction; isotropic S: the table) and the whole model (the conditioned stage's
    relative means and table reads, Gauss-Hermite and adaptive) agree bitwise with the
    torch twins."""
    pos, rc, mean, cov = _scene(seed, wide=wide)
    S = cov + rc.unsqueeze(0)
    lamS = ex.principal_frame(S)[0]
    rel = torch.ones(pos.shape[1], mean.shape[0], dtype=torch.bool)
    R = 0.8
    fcs = torch.ones(pos.shape[1])
    fsn = torch.zeros(pos.shape[1])
    orders = ex._line_order(lamS.reshape(-1, 2))
    assert {0, 4, 6}.issubset(set(orders.tolist())) or wide, orders.unique()
    tube = PredictionTube(np.arange(mean.shape[0]), mean[:, 0], mean, cov)
    cfg = RiskConfig(model="exact", region="disk")
    few = pos if wide else pos[:6].contiguous()  # the whole model on a few rollouts (its adaptive cubature is slow in torch)
    got = ex._pair_probs(pos, mean, S, rel, "disk", 0.0, R, fcs, fsn, 20), estimate_risk(cfg, few, rc, tube)
    assert got[1].info["gh_nodes" if wide else "adaptive"] > 0, got[1].info
    got = got[0], got[1].p
    _torch_only(monkeypatch)
    want = ex._pair_probs(pos, mean, S, rel, "disk", 0.0, R, fcs, fsn, 20), estimate_risk(cfg, few, rc, tube).p
    assert torch.equal(got[0][0], want[0][0]) and torch.equal(got[0][1], want[0][1])
    assert torch.equal(got[1], want[1])
    assert float(got[0][0].max()) > 0.99 and float(got[0][0].min()) == 0.0


def test_line_pass_by_hand():
    """One elongated pair along x (minor std 0.1, major 0.5) at the disk's centre and far
    out: the pass gives the float64 line rule's value to float32 rounding, and 0 beyond
    the negligible bound."""
    S = torch.tensor([[[0.25, 0.0], [0.0, 0.01]]])
    m = torch.tensor([[[0.0, 0.0], [0.3, 0.2], [9.0, 0.0]]])
    got = ex._pairwise(m, S, "disk", 0.0, 0.8, torch.ones(1), torch.zeros(1), 20)
    ref = ex._pairwise(m.double(), S.double(), "disk", 0.0, 0.8, torch.ones(1, dtype=torch.float64),
                       torch.zeros(1, dtype=torch.float64), 20)
    assert torch.allclose(got.double(), ref, atol=2e-6)
    assert got[0, 2] == 0.0 and 0.85 < float(got[0, 0]) < 0.95
