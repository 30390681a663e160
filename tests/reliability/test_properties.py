"""Issue 13 §6: hypothesis properties of occupancy, risk, the UT tube, the critics and
the guard's PSD test. Each property runs with few examples by default and 1000 in
the ``slow`` run (``pytest -m slow tests/reliability/test_properties.py``)."""

import math

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ducct.guard import is_psd, tube_ok
from ducct.messages import CorridorMap, PlannerInput, PoseBelief, PredictionTube
from ducct.planning.occupancy import box_occupancy, interval_prob
from ducct.planning.risk import RiskConfig, estimate_risk
from ducct.planning.tube import unscented_tube

FAST, LONG = 25, 1000
coord = st.floats(-5.0, 5.0, allow_nan=False, width=64)
entry = st.floats(-1.5, 1.5, allow_nan=False, width=64)


@st.composite
def psd2(draw, zero_ok=True):
    """A PSD 2x2 covariance A A^T (singular ones included)."""
    if zero_ok and draw(st.booleans()) and draw(st.booleans()):
        return np.zeros((2, 2))
    a = draw(arrays(np.float64, (2, 2), elements=entry))
    return a @ a.T


def both(fn, **strategies):
    """The property as a fast default test and a 1000-example slow test. Both are
    derandomized (examples drawn from a seed fixed by the test's name), so a run is
    reproducible and CI never meets an example the last local run did not."""
    common = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
    fast = settings(max_examples=FAST, **common)(given(**strategies)(fn))
    slow = pytest.mark.slow(settings(max_examples=LONG, **common)(given(**strategies)(fn)))
    return fast, slow


# ----------------------------------------------------------------------------- occupancy
def _occupancy(dx, dy, cov, L):
    d = torch.tensor([[dx, dy]], dtype=torch.float64)
    c = torch.tensor(cov, dtype=torch.float64)
    p = float(box_occupancy(d, c, L)[0])
    assert math.isfinite(p) and 0.0 <= p <= 1.0
    assert float(box_occupancy(d, c, L + 0.1)[0]) >= p - 1e-12  # a larger footprint occupies more
    if not cov.any():  # zero covariance: the indicator of the square in the map frame
        assert p == float(abs(dx) <= L and abs(dy) <= L)


test_occupancy_bounded, test_occupancy_bounded_long = both(
    _occupancy, dx=coord, dy=coord, cov=psd2(), L=st.floats(0.05, 2.0))


def _interval(lo, width, mu, sd):
    p = float(interval_prob(torch.tensor(lo), torch.tensor(lo + width), torch.tensor(mu), torch.tensor(sd)))
    assert math.isfinite(p) and 0.0 <= p <= 1.0


test_interval_prob_bounded, test_interval_prob_bounded_long = both(
    _interval, lo=coord, width=st.floats(-1.0, 5.0), mu=coord, sd=st.floats(0.0, 10.0))


# ----------------------------------------------------------------------------- risk
def _tube(mus, covs, T):
    mu = torch.tensor(np.asarray(mus), dtype=torch.float64).reshape(-1, 2)
    cov = torch.tensor(np.asarray(covs), dtype=torch.float64).reshape(-1, 2, 2)
    n = mu.shape[0]
    return PredictionTube(np.arange(n), mu, mu[:, None].expand(n, T, 2).contiguous(),
                          cov[:, None].expand(n, T, 2, 2).contiguous())


def _risk_exact(pos, ped, ped_cov, robot_cov, region, l_person):
    T = 3
    positions = torch.tensor(pos, dtype=torch.float64).reshape(1, 1, 2).expand(2, T, 2).contiguous()
    rc = torch.tensor(robot_cov, dtype=torch.float64).expand(T, 2, 2).contiguous()
    tube = _tube([ped], [ped_cov], T)
    cfg = RiskConfig(model="exact", region=region, l_person=l_person)
    p = estimate_risk(cfg, positions, rc, tube).p
    assert torch.isfinite(p).all() and (p >= 0).all() and (p <= 1 + 1e-9).all()
    bigger = estimate_risk(RiskConfig(model="exact", region=region, l_person=l_person + 0.2), positions, rc, tube).p
    assert (bigger >= p - 1e-6).all()  # monotone in the collision region's size
    for empty in (None, PredictionTube.empty(T)):
        assert torch.count_nonzero(estimate_risk(cfg, positions, rc, empty).p) == 0


test_risk_exact_properties, test_risk_exact_properties_long = both(
    _risk_exact, pos=st.tuples(coord, coord), ped=st.tuples(coord, coord), ped_cov=psd2(), robot_cov=psd2(),
    region=st.sampled_from(["square", "disk"]), l_person=st.floats(0.05, 1.0))


def _risk_paper(pos, ped, ped_cov, robot_cov, kernel):
    T = 2
    positions = torch.tensor(pos, dtype=torch.float32).reshape(1, 1, 2).expand(3, T, 2).contiguous()
    rc = torch.tensor(robot_cov, dtype=torch.float32).expand(T, 2, 2).contiguous()
    cfg = RiskConfig(kernel=kernel, normalisation="paper" if kernel == "erf" else "self")
    p = estimate_risk(cfg, positions, rc, _tube([ped], [ped_cov + 1e-4 * np.eye(2)], T)).p
    assert torch.isfinite(p).all() and (p >= 0).all()


test_risk_paper_finite, test_risk_paper_finite_long = both(
    _risk_paper, pos=st.tuples(coord, coord), ped=st.tuples(coord, coord), ped_cov=psd2(), robot_cov=psd2(),
    kernel=st.sampled_from(["erf", "disk"]))


# ----------------------------------------------------------------------------- UT tube
def _ut(x0, p_factor, controls):
    A = np.asarray(p_factor)
    P0 = torch.tensor(A @ A.T)
    u = torch.tensor(np.asarray(controls), dtype=torch.float64).reshape(-1, 2)
    mean, cov = unscented_tube(torch.tensor(x0, dtype=torch.float64), P0, u, 0.05)
    assert torch.isfinite(mean).all() and torch.isfinite(cov).all()
    assert torch.allclose(cov, cov.transpose(-1, -2), atol=1e-9)
    assert (torch.linalg.eigvalsh(cov).min(dim=-1).values >= -1e-8 * (1 + cov.abs().amax((-1, -2)))).all()
    assert torch.allclose(mean[0], torch.tensor(x0, dtype=torch.float64))


test_ut_tube_psd, test_ut_tube_psd_long = both(
    _ut, x0=st.tuples(coord, coord, st.floats(-math.pi, math.pi)),
    p_factor=arrays(np.float64, (3, 3), elements=st.floats(-0.5, 0.5)),
    controls=arrays(np.float64, (6, 2), elements=st.floats(-1.8, 1.8)))


# ----------------------------------------------------------------------------- critics
_CTRL = {}


def _controller(name):
    if name not in _CTRL:
        from hydra import compose, initialize_config_dir

        from ducct.planning.controller import Controller
        from sim.harness.app import CONF_DIR
        from sim.harness.schema import register_configs, to_config

        register_configs()
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = to_config(compose(config_name="config", overrides=[f"controller={name}", "controller.mppi.K=32"]))
        goal = np.array([38.0, 3.0])
        _CTRL[name] = (cfg.controller, Controller(cfg.controller, CorridorMap.rectangle(40.0, 6.0), goal,
                                                  np.array([[2.0, 3.0], [38.0, 3.0]])))
    return _CTRL[name]


def _critics(name, pose, P_factor, peds, ped_cov):
    cfg, ctrl = _controller(name)
    ctrl.reset()
    A = np.asarray(P_factor)
    belief = PoseBelief(np.array(pose), A @ A.T)
    pts = np.asarray(peds).reshape(-1, 2)
    tube = _tube(pts, [ped_cov + 1e-3 * np.eye(2)] * len(pts), cfg.mppi.T)
    tube = PredictionTube(tube.ids, tube.current.float(), tube.mean.float(), tube.cov.float())
    u, rec = ctrl.step(PlannerInput(belief, torch.tensor(pts, dtype=torch.float32), tube))
    assert np.isfinite(u).all() and cfg.mppi.v_min <= u[0] <= cfg.mppi.v_max and abs(u[1]) <= cfg.mppi.w_max
    for critic, c in rec.critic_costs.items():
        assert torch.isfinite(c).all(), critic
        if critic != "control":  # the control cost gamma u^T S^-1 eps is signed
            assert (c >= 0).all(), critic
    assert torch.isfinite(rec.weights).all()
    if rec.failed:  # every rollout in collision: Nav2 brakes, no rollout is weighted
        assert (rec.weights == 0).all() and math.isnan(rec.p_exec) and u[0] <= max(0.0, cfg.mppi.v_min) + 1e-6
    else:
        assert abs(float(rec.weights.sum()) - 1) < 1e-4


test_critics_finite, test_critics_finite_long = both(
    _critics, name=st.sampled_from(["vanilla", "dra", "ducct"]),
    pose=st.tuples(st.floats(0.5, 39.5), st.floats(0.5, 5.5), st.floats(-math.pi, math.pi)),
    P_factor=arrays(np.float64, (3, 3), elements=st.floats(-0.3, 0.3)),
    peds=arrays(np.float64, (st.integers(0, 3).map(lambda n: n * 2)), elements=st.floats(0.5, 5.5)),
    ped_cov=psd2())


# ----------------------------------------------------------------------------- guard
def _guard_psd(m):
    cov = torch.tensor(m).reshape(1, 1, 2, 2)
    closed = bool(tube_ok(torch.zeros(1, 2, dtype=cov.dtype), torch.zeros(1, 1, 2, dtype=cov.dtype), cov)[0])
    assert closed == is_psd(m)  # the closed-form 2x2 test agrees with eigvalsh


test_guard_psd_closed_form, test_guard_psd_closed_form_long = both(
    _guard_psd, m=st.one_of(psd2(), arrays(np.float64, (2, 2), elements=entry)))
