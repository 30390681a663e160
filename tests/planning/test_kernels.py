"""controller.compile: the compiled kernels equal the eager functions to float rounding,
padding never changes a cost, and a compile failure falls back to eager with a warning."""

from __future__ import annotations

import pytest
import torch

from ducct.planning import kernels
from ducct.planning.critics.nav import PAD_FAR, costmap_cost
from ducct.planning.critics.path import align_cost
from ducct.planning.kernels import Kernel, pad_rows

WALLS = [(0.0, 0.0, 20.0, 0.0, 1.0 / 400.0), (0.0, 6.0, 20.0, 0.0, 1.0 / 400.0), (20.0, 0.0, 0.0, 6.0, 1.0 / 36.0)]
# obstacle radius, inscribed, inflation, scaling, window (part of the scene: some points outside), track unknown,
# scale = weight / 254 / points, collision, critical and near-collision costs, near goal
ARGS = (0.35, 0.22, 0.7, 3.0, torch.tensor([1.0, 0.2, 19.0, 5.8]), False, 3.81 / 254.0 / 12, 1.0e6, 300.0, 253.0,
        False)


def _scene(seed: int, K: int = 64, T: int = 12, N: int = 5):
    g = torch.Generator().manual_seed(seed)
    pts = torch.rand(K, T, 2, generator=g) * torch.tensor([20.0, 6.0])
    obs = torch.rand(N, 2, generator=g) * torch.tensor([20.0, 6.0])
    return pts, obs


def test_pad_rows_buckets_and_fill():
    x = torch.arange(10.0).view(5, 2)
    p = pad_rows(x, 8, PAD_FAR)
    assert p.shape == (8, 2) and torch.equal(p[:5], x) and bool((p[5:] == PAD_FAR).all())
    assert pad_rows(x[:0], 8, PAD_FAR).shape == (8, 2)  # no detection: one bucket of far rows
    assert pad_rows(torch.zeros(16, 2), 8, PAD_FAR).shape == (16, 2)


def test_padding_never_changes_the_costmap_cost():
    pts, obs = _scene(0)
    cost, collide = costmap_cost(pts, WALLS, obs, *ARGS)
    cost_p, collide_p = costmap_cost(pts, WALLS, pad_rows(obs, 8, PAD_FAR), *ARGS)
    assert torch.equal(cost, cost_p) and torch.equal(collide, collide_p)
    walls_only, _ = costmap_cost(pts, WALLS, obs[:0], *ARGS)
    padded_only, _ = costmap_cost(pts, WALLS, pad_rows(obs[:0], 8, PAD_FAR), *ARGS)
    assert torch.equal(walls_only, padded_only)


@pytest.mark.slow  # a cold Inductor compile: ~30 s on 2 cores
def test_compiled_costmap_equals_eager():
    pts, obs = _scene(1)
    pts = pts * 0.2 + pts[:, :1] * 0.8  # rollouts 20 % as spread: not every one leaves the window
    obs = pad_rows(obs, 8, PAD_FAR)
    cost, collide = costmap_cost(pts, WALLS, obs, *ARGS)
    cost_c, collide_c = costmap_cost(pts, WALLS, obs, *ARGS, compiled=True)
    assert torch.equal(collide, collide_c) and bool(collide.any()) and not bool(collide.all())
    torch.testing.assert_close(cost_c, cost, rtol=1e-5, atol=1e-6)


@pytest.mark.slow
def test_compiled_path_align_equals_eager():
    g = torch.Generator().manual_seed(3)
    states = torch.cumsum(torch.rand(64, 41, 3, generator=g) * 0.05, dim=1)
    pts = torch.stack((torch.linspace(0, 2.5, 51), torch.zeros(51)), -1)
    cum = torch.cat((pts.new_zeros(1), torch.cumsum(torch.linalg.norm(pts[1:] - pts[:-1], dim=-1), 0)))
    valid = torch.rand(51, generator=g) > 0.2
    torch.testing.assert_close(align_cost(states, pts, cum, valid, 4, compiled=True), align_cost(states, pts, cum, valid, 4),
                               rtol=1e-5, atol=1e-6)


def test_compile_failure_falls_back_to_eager(monkeypatch):
    def broken(fn, **kw):
        def call(*a):
            raise RuntimeError("no C++ compiler found\nmore detail")
        return call

    monkeypatch.setattr(torch, "compile", broken)
    monkeypatch.setattr(kernels, "_BROKEN", [])
    k = Kernel(lambda x: x * 2.0)
    x = torch.ones(3)
    with pytest.warns(RuntimeWarning, match="torch.compile failed .RuntimeError: no C.. compiler found.; running eagerly"):
        out = k(x, compiled=True)
    assert torch.equal(out, x * 2.0)
    assert torch.equal(k(x, compiled=True), x * 2.0)  # eager from then on, no second warning
