"""The viewer draws the collision geometry the planner scored (issue 11 §3): its field is
the planner's P_joint on a recorded cycle, its region the run's controller.risk region."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from ducct.messages import PlannerInput, PoseBelief
from ducct.planning.controller import Controller, ControllerConfig
from ducct.planning.risk import CollisionGeometry, RiskConfig, joint_occupancy_field
from sim.harness.bench import synthetic_tube
from sim.world.world import CorridorMap
from viewer import geometry as g
from viewer.scene import ViewOptions, build_frame

DRA = dict(kernel="disk", normalisation="self", weight=100.0)


def recorded_cycle(risk: dict, n_peds: int = 6):
    """One controller cycle with pedestrian tubes ahead of the robot -> (record, tube, cfg)."""
    cfg = ControllerConfig(use_risk=True, risk=RiskConfig.from_any(risk))
    cfg.mppi.K, cfg.mppi.T = 64, 20
    tube = synthetic_tube(n_peds, 20, cfg.mppi.dt, 0.01, 0.2, "cpu", np.random.default_rng(3))
    ctrl = Controller(cfg, CorridorMap.rectangle(40, 6), [38.0, 3.0], [[2.0, 3.0], [38.0, 3.0]],
                      generator=torch.Generator().manual_seed(0))
    belief = PoseBelief(np.array([12.0, 3.0, 0.0]), np.diag([0.05, 0.01, 0.003]))
    _, rec = ctrl.step(PlannerInput(belief, tube.current, tube))
    return rec, tube, cfg


@pytest.mark.parametrize("risk", [dict(kernel="erf"), DRA, dict(DRA, clip_density=False)], ids=["ducct", "dra", "dra_unclipped"])
def test_viewer_field_is_the_planners_on_a_recorded_cycle(risk):
    rec, tube, cfg = recorded_cycle(risk)
    info = SimpleNamespace(risk=risk, l_combined=0.8)
    geo = g.collision_geometry(info)
    assert geo == CollisionGeometry.from_config(cfg.risk)
    t = 9
    xs, ys = g.grid_centres(8.0, 20.0, 0.0, 6.0, 0.02)
    field = g.joint_occupancy(tube.mean[:, t].numpy(), tube.cov[:, t].numpy(), xs, ys, geo)
    planner = joint_occupancy_field(tube, t, torch.as_tensor(xs), torch.as_tensor(ys), cfg.risk)
    # the viewer leaves out each pedestrian's density below FIELD_TOL (its window): P_joint's
    # truncation error is at most the sum of the left-out densities, P x FIELD_TOL
    np.testing.assert_allclose(field, planner.double().numpy(), rtol=1e-5, atol=len(tube.mean) * g.FIELD_TOL)
    if risk["kernel"] == "disk":
        # the recorded risk of a rollout is the drawn field integrated over its drawn disk
        # (self normalisation: pi r^2 x the mean inside; the 2 cm midpoint rule is ~1e-3 off)
        pos = rec.rollouts[:, t + 1, :2].double().numpy()
        X, Y = np.meshgrid(xs, ys, indexing="xy")
        for k in np.argsort(-rec.risk[:, t].numpy())[:3]:
            inside = (X - pos[k, 0]) ** 2 + (Y - pos[k, 1]) ** 2 <= 0.64
            drawn = math.pi * 0.64 * field[inside].mean()
            assert drawn == pytest.approx(float(rec.risk[k, t]), rel=2e-2, abs=1e-4)


@pytest.mark.parametrize("risk,n,size", [
    (dict(kernel="erf"), 4, 0.8), (dict(kernel="erf", footprint="circumscribed"), 4, 1.6),
    (DRA, 64, 0.8), (dict(DRA, l_person=0.525), 64, 0.825), (dict(model="exact", region="disk"), 64, 0.8),
])
def test_region_outline_is_the_configured_region(risk, n, size):
    cov = np.array([[0.04, 0.015], [0.015, 0.01]])
    geo = g.collision_geometry(SimpleNamespace(risk=risk, l_combined=0.8))
    outline, grown = g.region_outlines(geo, np.array([5.0, 3.0]), cov)
    assert outline.shape == (n, 2)
    d = outline - [5.0, 3.0]
    if n == 64:  # a disk of radius size
        np.testing.assert_allclose(np.hypot(d[:, 0], d[:, 1]), size, rtol=1e-12)
    else:  # a square of side size along Sigma_p's major axis
        w, V = np.linalg.eigh(cov)
        xi = d @ V
        np.testing.assert_allclose(np.abs(xi), size / 2, rtol=1e-9)
        occ = geo.occupancy(torch.tensor([[0.0, 0.0]]), torch.zeros(2, 2))
        assert float(occ) == 1.0
    assert np.all(np.hypot(*(grown - [5.0, 3.0]).T) > np.hypot(*d.T) - 1e-12)  # grown by the robot's sigma


def test_scene_draws_the_runs_region_and_field(run_data):
    snap = run_data.snapshot(40)
    h = 5
    info = run_data.info
    for risk, n_vertices in ((None, 4), (DRA, 64)):
        info2 = SimpleNamespace(**{**vars(info), "risk": risk})
        frame = build_frame(snap, info2, ViewOptions(horizon=h))
        assert frame.nodes["/plan/footprint"].points.shape[0] == 2 * n_vertices  # region + 1-sigma outline segments
        cyc = snap.cycle
        ok = cyc.tube_ids >= 0
        xs, ys = g.grid_centres(0.0, info.length, 0.0, info.width, ViewOptions().field_res)
        want = g.joint_occupancy(cyc.tube_mean[ok, h - 1], cyc.tube_cov[ok, h - 1], xs, ys, g.collision_geometry(info2))
        np.testing.assert_array_equal(frame.nodes["/field/p_joint"].values, want)
