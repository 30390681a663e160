"""DRA-MPPI with its official code's semantics (issue 11 §1): the unclipped density
option against a float64 brute force of the official integral, and the constraint as
the official running cost instead of a rejection."""

import math

import numpy as np
import pytest
import torch

from ducct.planning.critics.base import RolloutBatch
from ducct.planning.critics.risk import RiskCritic
from ducct.planning.risk import RiskConfig
from test_risk import one_step, static_tube
from test_risk_reference import rot_cov


def official_dra(pos, means, covs, r: float, n: int, rng: np.random.Generator):
    """The official estimator in float64 (dynamic_obstacles.py,
    integrate_one_shot_monte_carlo_circles): n points uniform in the rollout box
    inflated by r; per rollout pi r^2 x mean, over the points inside its disk, of
    1 - prod_o (1 - N(x; mu_o, Sigma_o)), unclipped; covariances used as given (the
    official code squares its input, which is a standard deviation there).
    -> (estimate (K,), standard error (K,))."""
    pos = np.asarray(pos, float)
    lo, hi = pos.min(0) - r, pos.max(0) + r
    x = lo + (hi - lo) * rng.random((n, 2))
    om = np.ones(n)
    for mu, S in zip(means, covs):
        d = x - mu
        q = np.einsum("ni,ij,nj->n", d, np.linalg.inv(S), d)
        om *= 1.0 - np.exp(-0.5 * q) / (2 * math.pi * math.sqrt(np.linalg.det(S)))
    pj = 1.0 - om
    est, se = [], []
    for p in pos:
        inside = ((x - p) ** 2).sum(-1) <= r * r
        v = pj[inside]
        est.append(math.pi * r * r * v.mean())
        se.append(math.pi * r * r * v.std(ddof=1) / math.sqrt(len(v)))
    return np.array(est), np.array(se)


def _scene(seed: int):
    rng = np.random.default_rng(seed)
    n_ped = int(rng.integers(1, 5))
    pos = rng.uniform(-0.6, 0.6, size=(5, 2))
    means = rng.uniform(-1.0, 1.0, size=(n_ped, 2))
    # stds 0.08..0.35 m: peak densities 1.3..25, so the clip matters
    covs = np.stack([rot_cov(*rng.uniform(0.08, 0.35, 2), rng.uniform(0, math.pi)) for _ in range(n_ped)])
    return pos, means, covs


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_unclipped_dra_matches_official_integral(seed):
    pos, means, covs = _scene(seed)
    r = 0.825
    ref, se = official_dra(pos, means, covs, r, 400_000, np.random.default_rng(100 + seed))
    cfg = RiskConfig.dra(clip_density=False, l_robot=0.3, l_person=0.525)
    got = one_step(cfg, pos, np.zeros((2, 2)), static_tube(means, covs)).p[:, 0].double().numpy()
    # MC noise of the reference plus the grid's O(h^2) quadrature error (< 0.5 %)
    assert np.all(np.abs(got - ref) <= 4 * se + 5e-3 * np.abs(ref) + 1e-6), (got, ref, se)


@pytest.mark.parametrize("sd,differs", [(0.1, True), (0.5, False)])
def test_clip_removes_mass_only_where_the_density_exceeds_one(sd, differs):
    # one pedestrian: P_joint = min(1, N) <= N pointwise, equal where the peak 1/(2 pi sd^2) <= 1
    pos, means, covs = np.array([[0.0, 0.0], [0.3, 0.1]]), np.array([[0.2, 0.0]]), rot_cov(sd, sd, 0.0)[None]
    tube = static_tube(means, covs)
    kw = dict(l_robot=0.3, l_person=0.525)
    bare = one_step(RiskConfig.dra(clip_density=False, **kw), pos, np.zeros((2, 2)), tube).p[:, 0]
    clipped = one_step(RiskConfig.dra(**kw), pos, np.zeros((2, 2)), tube).p[:, 0]
    if differs:
        # hand value: the pedestrian lies inside both disks; clipping removes the mass above 1,
        # inside rho = sd sqrt(2 ln c), c = 1/(2 pi sd^2): (1 - 1/c) - pi rho^2 = 0.7634
        c = 1.0 / (2 * math.pi * sd * sd)
        lost = (1 - 1 / c) - math.pi * 2 * sd * sd * math.log(c)
        assert (bare - clipped).tolist() == pytest.approx([lost, lost], rel=1e-2)
    else:
        assert torch.allclose(clipped, bare, rtol=1e-6, atol=1e-7)


def test_unclipped_mc_estimator_matches_official_integral():
    pos, means, covs = _scene(1)
    ref, se = official_dra(pos, means, covs, 0.825, 400_000, np.random.default_rng(7))
    cfg = RiskConfig.dra(estimator="mc", n_mc=100_000, clip_density=False, l_robot=0.3, l_person=0.525)
    res = one_step(cfg, pos, np.zeros((2, 2)), static_tube(means, covs), seed=3)
    got, se_got = res.p[:, 0].double().numpy(), res.stderr[:, 0].double().numpy()
    assert np.all(np.abs(got - ref) <= 4 * np.hypot(se, se_got) + 1e-6)


def _batch(P: torch.Tensor) -> RolloutBatch:
    K = P.shape[0]
    return RolloutBatch(states=torch.zeros(K, P.shape[1] + 1, 3), controls=None, noise=None, nominal=None,
                        noise_std=None, dt=0.05, inp=None, goal=None, robot_cov=None,
                        reject=torch.zeros(K, dtype=torch.bool))


def test_constraint_cost_is_the_official_running_cost(monkeypatch):
    # three rollouts, two steps; hand-computed: 100 P summed + 20000 per step above 0.05
    P = torch.tensor([[0.01, 0.02], [0.06, 0.01], [0.2, 0.3]])
    import ducct.planning.critics.risk as mod
    from ducct.planning.risk import RiskResult

    monkeypatch.setattr(mod, "estimate_risk", lambda *a, **k: RiskResult(P))
    for constraint, expect, rejected in (
        ("cost", [3.0, 20007.0, 40050.0], [False, False, False]),
        ("reject", [3.0, 7.0, 50.0], [False, True, True]),
    ):
        critic = RiskCritic(RiskConfig.dra(weight=100.0, constraint=constraint))
        b = _batch(P)
        cost = critic.score(b)
        assert cost.tolist() == pytest.approx(expect)
        assert b.reject.tolist() == rejected


def test_dra_official_preset_composes():
    import pathlib

    from hydra import compose, initialize_config_dir

    from sim.harness.schema import register_configs, to_config

    register_configs()
    conf = pathlib.Path(__file__).resolve().parents[2] / "conf"

    def risk_of(name):
        with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
            return to_config(compose("config", overrides=[f"controller={name}"])).controller.risk

    rc = risk_of("dra_official")
    assert (rc.clip_density, rc.constraint, rc.constraint_cost, rc.kernel, rc.normalisation) == (False, "cost", 20000.0, "disk", "self")
    assert rc.l_combined == pytest.approx(0.825) and rc.threshold == pytest.approx(0.05) and rc.weight == 100.0
    dra = risk_of("dra")  # the default stays the paper's clip and rejection
    assert (dra.clip_density, dra.constraint, dra.l_combined) == (True, "reject", pytest.approx(0.8))


@pytest.mark.parametrize("key,value", [("constraint", "soft"), ("constraint_cost", -1.0), ("clip_density", "yes")])
def test_bad_constraint_values_are_one_line_errors(key, value):
    with pytest.raises(ValueError, match=f"risk.{key}"):
        RiskConfig(**{key: value})
