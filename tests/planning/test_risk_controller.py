"""The risk critic inside ``Controller`` (DUCCT / DRA): rejection at 1 - sigma, the
all-rejected fallback, determinism."""

import numpy as np
import pytest
import torch

from ducct.messages import CorridorMap, PlannerInput, PoseBelief, PredictionTube
from ducct.planning.controller import Controller, ControllerConfig
from ducct.planning.mppi import MppiConfig, braking_sequence
from ducct.planning.risk import RiskConfig

GOAL, PATH = [38.0, 3.0], [[2.0, 3.0], [38.0, 3.0]]
CRITICS = {"goal": {"weight": 5.0, "threshold_to_consider": 1.4}, "path_follow": {"weight": 5.0},
           "prefer_forward": {"weight": 5.0}}




def make_controller(kind: str = "ducct", seed: int = 0, K: int = 64, T: int = 16, **risk) -> Controller:
    """A DUCCT (erf kernel, one-tube robot covariance) or DRA (disk kernel, deterministic
    robot) controller with Nav2-like critics, warm-started at 0.8 m/s."""
    rc = RiskConfig.ducct(**risk) if kind == "ducct" else RiskConfig.dra(**risk)
    cfg = ControllerConfig(name=kind, mppi=MppiConfig(K=K, T=T), critics=CRITICS, use_risk=True,
                           robot_uncertainty="tube" if kind == "ducct" else "none", risk=rc)
    c = Controller(cfg, CorridorMap.rectangle(40.0, 6.0), GOAL, PATH, generator=torch.Generator().manual_seed(seed))
    c.mppi.u_nominal[:, 0] = 0.8
    c.mppi.u_prev[0] = 0.8
    return c


def ped_input(ped_xy, sd: float = 0.15, T: int = 16, vel=(-0.5, 0.0), dt: float = 0.05) -> PlannerInput:
    """Robot at (10, 3) heading +x with a small AMCL-like belief; one pedestrian
    starting at ped_xy walking with vel, CV-like growing isotropic tube."""
    p0 = torch.tensor(ped_xy, dtype=torch.float32)
    ts = dt * torch.arange(1, T + 1, dtype=torch.float32)
    mean = p0 + torch.tensor(vel)[None] * ts[:, None]
    var = sd * sd + (0.3 * ts) ** 2
    cov = torch.eye(2)[None] * var[:, None, None]
    tube = PredictionTube(np.array([0]), p0[None], mean[None].contiguous(), cov[None].contiguous())
    belief = PoseBelief(np.array([10.0, 3.0, 0.0]), np.diag([0.01, 0.004, 0.002]))
    return PlannerInput(belief, p0[None], tube)


@pytest.mark.parametrize("kind,ped", [("ducct", [11.4, 3.3]), ("dra", [11.4, 3.9])])
def test_rejection_removes_exactly_the_rollouts_above_threshold(kind, ped):
    c = make_controller(kind)
    _, rec = c.step(ped_input(ped, vel=(0.0, 0.0)))  # a standing pedestrian beside the path
    over = (rec.risk > 1.0 - 0.95).any(dim=1)  # sigma = 0.95 -> threshold 0.05
    assert 0 < int(over.sum()) < rec.risk.shape[0]  # a mixed case
    assert torch.equal(rec.rejected, over)
    assert float(rec.weights[over].abs().max()) == 0.0
    assert float(rec.weights[~over].sum()) == pytest.approx(1.0, abs=1e-5)
    assert not rec.all_rejected
    # executed-step risk = sum_k w_k P_hat_{k,1}
    assert rec.p_exec == pytest.approx(float((rec.weights * rec.risk[:, 0]).sum()), rel=1e-6)


@pytest.mark.parametrize("fallback", ["least_risk", "brake"])
def test_all_rejected_gives_finite_clamped_command_and_flag(fallback):
    c = make_controller("ducct")
    c.cfg.mppi.all_rejected = fallback
    u_prev = c.mppi.u_prev.clone()
    u0, rec = c.step(ped_input([10.2, 3.0], sd=0.05, vel=(0.0, 0.0)))  # standing on the robot
    assert bool(rec.rejected.all()) and rec.all_rejected
    assert np.isfinite(u0).all() and np.isfinite(rec.p_exec)
    m = c.cfg.mppi
    assert m.v_min - 1e-6 <= u0[0] <= m.v_max + 1e-6 and abs(u0[1]) <= m.w_max + 1e-6
    assert abs(u0[0] - float(u_prev[0])) <= m.a_max * m.dt + 1e-5
    assert abs(u0[1] - float(u_prev[1])) <= m.alpha_max * m.dt + 1e-5
    if fallback == "brake":
        np.testing.assert_allclose(u0, braking_sequence(u_prev, m)[0].numpy(), atol=1e-6)
    else:  # the weights live on the fallback_keep least-risk rollouts
        keep = torch.topk(rec.risk.max(dim=1).values, m.fallback_keep, largest=False).indices
        assert set(torch.nonzero(rec.weights).flatten().tolist()) <= set(keep.tolist())


@pytest.mark.parametrize("kind,estimator", [("ducct", "grid"), ("ducct", "mc"), ("dra", "grid"), ("ducct", "exact")])
def test_same_seed_gives_same_command(kind, estimator):
    extra = {"model": "exact"} if estimator == "exact" else {"estimator": estimator, "n_mc": 4000}
    runs = []
    for seed in (3, 3, 4):
        c = make_controller(kind, seed=seed, **extra)
        cmds = [c.step(ped_input([11.8, 3.1]))[0] for _ in range(3)]
        runs.append(np.stack(cmds))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])
