"""Issue 13 §1: NaN / inf / huge / singular / negative-definite values in each input
channel, for each controller: finite, clamped commands; the refused inputs counted;
a complete run folder with no non-finite NEES."""

import json
import math

import numpy as np
import pandas as pd
import pytest
import torch
from faults import CASES, inject
from hydra import compose, initialize_config_dir

from ducct.messages import PlannerInput, PoseBelief
from sim.harness.app import CONF_DIR
from sim.harness.episode import Episode
from sim.harness.schema import register_configs, to_config

register_configs()
CONTROLLERS = ("vanilla", "dra", "ducct")
ALL = [(ch, k) for ch, kinds in CASES.items() for k in kinds]
# default run: every fault once, the controllers taking turns; the slow run: every pair
FAULTS = [(CONTROLLERS[i % 3], ch, k) for i, (ch, k) in enumerate(ALL)]
FAULTS += [pytest.param(c, ch, k, marks=pytest.mark.slow) for c in CONTROLLERS for ch, k in ALL
           if (c, ch, k) not in FAULTS]
WINDOW = range(6, 14)
# a short route past the first crossing pedestrian (x = 10 m), tracked from the start
SHORT = ["controller.mppi.K=64", "episode.time_limit_s=1.0", "localization.amcl.n_particles=200",
         "world.robot_start=[6.0,3.0,0.0]", "world.goal=[14.0,3.0]", "log.cycles=false"]


def _config(controller):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return to_config(compose(config_name="config", overrides=[f"controller={controller}", *SHORT]))


@pytest.mark.parametrize("controller,channel,kind", FAULTS)
def test_fault_gives_finite_clamped_commands(controller, channel, kind, tmp_path):
    cfg = _config(controller)
    ep = Episode(cfg, tmp_path)
    inject(ep, channel, kind, WINDOW)
    while not ep.done:
        ep.step()
    summary = ep.save()
    steps = pd.read_parquet(tmp_path / "steps.parquet")
    m = cfg.controller.mppi
    assert np.isfinite(steps[["v_cmd", "w_cmd"]].to_numpy()).all()
    assert steps["v_cmd"].between(m.v_min, m.v_max).all() and steps["w_cmd"].abs().le(m.w_max).all()
    in_window = steps.index.isin(WINDOW)
    if kind in ("nan", "inf") or (kind == "negdef" and channel == "belief_cov") \
            or (kind == "negdef" and channel == "tube_cov" and cfg.controller.use_risk):
        assert steps.loc[in_window, "n_nonfinite_inputs"].sum() > 0 or channel == "scan" and kind == "inf"
    assert steps.loc[~in_window & (steps.index > WINDOW.stop), "n_nonfinite_inputs"].sum() == 0
    # the run folder is complete and episode.json strictly valid JSON (no NaN/Infinity in counts/NEES)
    for name in ("episode.json", "steps.parquet", "nees.parquet"):
        assert (tmp_path / name).exists()
    stored = json.loads((tmp_path / "episode.json").read_text())
    for key in ("n_nonfinite_inputs", "n_nonfinite_rollouts", "n_warm_start_resets", "n_nonfinite_nees_pred"):
        assert isinstance(stored[key], int)
    for key in ("nees_loc_mean", "nees_pred_mean", "l2_loc", "l2_pred"):
        assert not math.isinf(summary[key])
    assert np.isfinite(pd.read_parquet(tmp_path / "nees.parquet")["value"]).all()


def test_broken_pedestrian_is_still_avoided_as_a_wide_disc():
    """A pedestrian whose tube turns NaN is kept as a disc at its position (not dropped)."""
    from ducct.guard import WIDE_SIGMA0, StackGuard
    from ducct.messages import PredictionTube

    g = StackGuard(T=4, dt=0.5, v_max=1.0)
    cur = torch.tensor([[1.0, 2.0], [5.0, 5.0]])
    mean = cur[:, None].expand(2, 4, 2).clone()
    cov = 0.01 * torch.eye(2).expand(2, 4, 2, 2).clone()
    cov[1, 2] = torch.tensor([[1.0, 2.0], [2.0, 1.0]])  # indefinite
    out = g.tube(PredictionTube(np.array([3, 4]), cur, mean, cov))
    assert out.n == 2 and g.counts["tube"] == 1
    assert torch.allclose(out.mean[1], torch.tensor([5.0, 5.0]).expand(4, 2))
    std = WIDE_SIGMA0 + 1.0 * 0.5 * torch.arange(1, 5)  # grows at v_max
    assert torch.allclose(out.cov[1, :, 0, 0], std**2) and torch.all(out.cov[1, :, 0, 1] == 0)
    assert torch.equal(out.mean[0], mean[0]) and torch.equal(out.cov[0], cov[0])  # the good one untouched


def test_nonfinite_warm_start_is_reset_to_braking():
    """A poisoned warm start gives a finite command within the acceleration limits of the last
    one, and the warm start is dropped: every rollout of a NaN sequence counts as colliding, so
    Nav2's fallback (reset the warm start, resample: ``retries``) catches it before the guard's
    own reset (``warm_start_reset``) would; either is a flagged reset."""
    cfg = _config("ducct")
    ep = Episode(cfg)
    for _ in range(5):
        ep.step()
    ctrl = ep.controller
    u_prev = ctrl.mppi.u_prev.clone()
    ctrl.mppi.set_warm_start(torch.full_like(ctrl.mppi.u_nominal, float("nan")), ctrl.mppi.u_prev)
    inp = PlannerInput(PoseBelief(np.array([6.0, 3.0, 0.0]), 1e-4 * np.eye(3)), torch.zeros(0, 2), ep.last_tube)
    u, rec = ctrl.step(inp)
    assert (rec.warm_start_reset or rec.retries >= 1) and np.isfinite(u).all()
    du = cfg.controller.mppi.a_max * cfg.controller.mppi.dt
    assert abs(u[0] - float(u_prev[0])) <= du + 1e-6  # from the last command, within the acceleration limit
    u2, rec2 = ctrl.step(inp)
    assert np.isfinite(u2).all() and not rec2.warm_start_reset and torch.isfinite(ctrl.mppi.u_nominal).all()
