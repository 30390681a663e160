"""Scene construction from a recorded run, without a browser: node counts, shapes, stepping."""

from __future__ import annotations

import numpy as np
import pytest

from viewer import geometry as g
from viewer.scene import LAYERS, NODES, PED_RING_N, Image, Lines, Points, Pose, ViewOptions, build_frame

R, T, P = 12, 20, 5  # the fixture's recorded rollouts, horizon, pedestrians


def test_run_data_shapes(run_data):
    assert run_data.n_steps == 80 and run_data.n_cycles == 40 and run_data.n_peds == P
    assert run_data.info.T == T and run_data.info.length == 40.0 and run_data.info.width == 6.0
    assert run_data.info.l_combined == pytest.approx(0.8)
    assert run_data.info.title == "ducct c9p9 seed 0"
    # the snapshot at an odd step uses the cycle recorded one step earlier
    snap = run_data.snapshot(11)
    assert snap.cycle.step == 10 and snap.trail.shape == (12, 2)
    assert run_data.snapshot(0).cycle.step == 0


def test_frame_nodes_counts_and_shapes(run_data):
    opts = ViewOptions(horizon=5, tube_stride=5, ellipse_n=24)
    snap = run_data.snapshot(30)
    frame = build_frame(snap, run_data.info, opts)
    assert set(frame.nodes) == set(NODES)
    kinds = {"lines": Lines, "points": Points, "pose": Pose, "image": Image}
    for name, (layer, kind) in NODES.items():
        assert layer in LAYERS
        assert isinstance(frame.nodes[name], kinds[kind]), name

    rollouts = frame.nodes["/plan/rollouts"]
    assert rollouts.points.shape == (R * T, 2, 3) and rollouts.colors.shape == (R * T, 2, 3)
    assert rollouts.points.dtype == np.float32 and rollouts.colors.dtype == np.uint8
    # rejected rollouts are red, the others on the weight ramp
    cyc = snap.cycle
    n_red = int(np.all(rollouts.colors[:, 0] == g.REJECTED, axis=1).sum())
    assert n_red == int(cyc.rejected.sum()) * T
    assert frame.nodes["/plan/nominal"].points.shape == (T, 2, 3)

    n_tube_steps = len(range(4, T, 5))  # horizon steps 5, 10, 15, 20
    n_present = int((cyc.tube_ids >= 0).sum())
    ped_tubes = frame.nodes["/peds/tubes"]
    assert len(ped_tubes) == n_present * n_tube_steps * 24 + n_present * (T - 1)
    assert len(frame.nodes["/peds/tube_h"]) == n_present * 24
    assert len(frame.nodes["/plan/robot_tube"]) == len(range(0, T + 1, 5)) * 24
    assert len(frame.nodes["/plan/footprint"]) == 8  # square + 1-sigma-grown outline
    assert len(frame.nodes["/estimate/cov"]) == 48
    assert frame.count("/peds/true") == int(np.isfinite(snap.ped_pos).all(1).sum()) * PED_RING_N  # one ring each

    field = frame.nodes["/field/p_joint"]
    assert field.values.shape == (120, 800) and field.rgba.shape == (120, 800, 4)   # 40 x 6 m at 5 cm
    assert (field.x0, field.x1, field.y0, field.y1) == (0.0, 40.0, 0.0, 6.0)
    assert 0.0 <= field.values.min() and field.values.max() <= 1.0
    assert frame.status["horizon"] == 5 and frame.status["n_tubes"] == n_present


def test_field_is_p_joint_of_the_tube_at_the_horizon_step(run_data):
    snap = run_data.snapshot(40)
    cyc = snap.cycle
    h = 7
    frame = build_frame(snap, run_data.info, ViewOptions(horizon=h))
    field = frame.nodes["/field/p_joint"]
    xs, ys = g.grid_centres(0, 40, 0, 6, 0.05)
    ok = cyc.tube_ids >= 0
    free = np.ones((len(ys), len(xs)))
    for mu, cov in zip(cyc.tube_mean[ok, h - 1], cyc.tube_cov[ok, h - 1]):
        free *= 1 - np.clip(g.gaussian_density(mu.astype(float), cov.astype(float), xs, ys), 0, 1)
    np.testing.assert_allclose(field.values, 1 - free, atol=1e-6)
    # each predicted mean of that step sits in a bright spot of the field
    for mu, cov in zip(cyc.tube_mean[ok, h - 1], cyc.tube_cov[ok, h - 1]):
        i, j = np.abs(xs - mu[0]).argmin(), np.abs(ys - mu[1]).argmin()
        peak = min(1.0, 1.0 / (2 * np.pi * np.sqrt(np.linalg.det(cov.astype(float)))))
        assert field.values[j, i] >= 0.9 * peak
    # row 0 of the image is the lowest y (viser draws row 0 at the image's -y edge)
    assert field.rgba[j, i, 3] > 0


def test_stepping_and_horizon_change_what_is_shown(run_data):
    opts = ViewOptions(horizon=1)
    f10 = build_frame(run_data.snapshot(10), run_data.info, opts)
    f50 = build_frame(run_data.snapshot(50), run_data.info, opts)
    assert f10.nodes["/robot/true"].x < f50.nodes["/robot/true"].x
    assert not np.allclose(f10.nodes["/plan/rollouts"].points, f50.nodes["/plan/rollouts"].points)
    assert len(f10.nodes["/robot/trail"]) < len(f50.nodes["/robot/trail"])
    f50h = build_frame(run_data.snapshot(50), run_data.info, ViewOptions(horizon=T))
    assert not np.allclose(f50.nodes["/field/p_joint"].values, f50h.nodes["/field/p_joint"].values)
    assert not np.allclose(f50.nodes["/plan/footprint"].points, f50h.nodes["/plan/footprint"].points)
    # prediction tubes grow along the horizon: the field is more spread at step T
    assert (f50h.nodes["/field/p_joint"].values > 0.01).sum() > (f50.nodes["/field/p_joint"].values > 0.01).sum()


def test_layers_off_hide_nodes(run_data):
    opts = ViewOptions(layers={k: False for k in LAYERS})
    frame = build_frame(run_data.snapshot(20), run_data.info, opts)
    assert all(v is None for v in frame.nodes.values())
    opts.layers["rollouts"] = True
    frame = build_frame(run_data.snapshot(20), run_data.info, opts)
    assert [k for k, v in frame.nodes.items() if v is not None] == ["/plan/rollouts"]


def test_ellipse_is_the_n_sigma_contour():
    mean = np.array([3.0, 1.0])
    cov = np.array([[0.5, 0.2], [0.2, 0.3]])
    poly = g.ellipse_polylines(mean[None], cov[None], n_sigma=2.0, n=36)[0]
    d = poly - mean
    m2 = np.einsum("ni,ij,nj->n", d, np.linalg.inv(cov), d)
    np.testing.assert_allclose(m2, 4.0, rtol=1e-9)
    assert g.ellipse_polylines(np.full((1, 2), np.nan), cov[None]).shape == (0, 24, 2)


@pytest.mark.parametrize("cov", [np.zeros((2, 2)), np.diag([0.04, 0.01]), np.array([[0.09, 0.05], [0.05, 0.04]])])
def test_robot_occupancy_integrates_to_the_footprint_area(cov):
    # the erf occupancy is the box indicator convolved with the belief: mass l^2, peak <= 1
    half = 0.4
    xs, ys = g.grid_centres(-3, 3, -3, 3, 0.01)
    p, rot = g.robot_occupancy(np.zeros(2), cov, half, xs, ys)
    assert p.sum() * 0.01 ** 2 == pytest.approx((2 * half) ** 2, rel=2e-3)
    assert p.max() <= 1.0 + 1e-12
    assert np.allclose(rot @ rot.T, np.eye(2))


def test_weight_colours():
    col = g.weight_colors(np.array([1e-9, 0.1, 0.9, 0.0]), np.array([False, False, False, True]))
    assert (col[3] == g.REJECTED).all()
    assert tuple(col[2]) == tuple(g.WEIGHT_STOPS[-1].astype(np.uint8))  # the best is the darkest
    assert tuple(col[0]) == tuple(g.WEIGHT_STOPS[0].astype(np.uint8))


def test_blank_screenshot_is_told_apart(tmp_path):
    # what the browser test relies on: a page without the scene has no pedestrian orange
    from PIL import Image as PILImage

    from viewer.browser import colour_share, image_stats
    from viewer.scene import COLORS

    blank = np.full((90, 160, 3), 255, np.uint8)
    PILImage.fromarray(blank).save(tmp_path / "blank.png")
    scene = blank.copy()
    scene[40:46, 70:76] = COLORS["peds"]
    PILImage.fromarray(scene).save(tmp_path / "scene.png")
    assert colour_share(tmp_path / "blank.png", COLORS["peds"]) == 0.0
    assert colour_share((tmp_path / "scene.png").read_bytes(), COLORS["peds"]) == pytest.approx(36 / (90 * 160))
    assert image_stats(tmp_path / "blank.png")["non_background"] == 0.0


def test_field_colours():
    p = np.array([[0.0, 0.005, 0.0101, 0.1, 0.5, 1.0, np.nan]])
    img = g.field_rgba(p, floor=0.01)
    assert img.shape == (1, 7, 4) and img.dtype == np.uint8
    assert (img[0, [0, 1, 6], 3] == 0).all()  # transparent below the floor and for NaN
    alpha = img[0, 2:6, 3].astype(int)
    assert (np.diff(alpha) > 0).all() and alpha[-1] == round(0.85 * 255)
    assert tuple(img[0, 5, :3]) == tuple(g.HEAT_STOPS[-1].astype(np.uint8))  # p = 1: the top colour


def test_rollouts_coloured_by_risk_on_a_log_scale():
    from viewer import geometry as g
    from viewer.scene import risk_colors

    risk = np.array([[1e-4, 1e-3, 0.0],     # peak 1e-3: half way on [1e-6, 1] -> between stops 2 and 3
                     [0.0, 0.0, 0.0],       # below the floor: the darkest stop
                     [np.nan] * 3,          # no risk: grey
                     [0.5, 2.0, 0.1]])      # clipped to 1: the top stop
    col = risk_colors(risk, np.array([False, False, False, False]))
    assert col[0].tolist() == [125, 124, 116]   # (102, 105, 112) / 2 + (148, 142, 119) / 2, rounded half to even
    assert col[1].tolist() == g.RISK_STOPS[0].tolist() and col[3].tolist() == g.RISK_STOPS[-1].tolist()
    assert col[2].tolist() == [150, 150, 150]
    assert risk_colors(risk, np.array([True, False, False, False]))[0].tolist() == g.REJECTED.tolist()


def test_the_belief_outline_is_drawn_above_the_robot_glyph():
    from viewer.scene import Z

    assert Z["est_cov"] > Z["robot"]


def test_global_plan_in_force_and_the_active_recovery(run_data):
    from viewer.app import status_line

    opts = ViewOptions()
    early, late = run_data.snapshot(10), run_data.snapshot(45)  # t = 0.5 s, 2.25 s (dt 0.05)
    assert len(early.global_plan) == 10 and len(late.global_plan) == 7  # the plans made at t = 0 and 1.0 s
    seg = build_frame(late, run_data.info, opts).nodes["/nav/global_plan"].points
    assert seg.shape == (6, 2, 3) and seg[:, :, 1].max() == pytest.approx(3.5)
    assert "navigator: SPIN" in status_line(build_frame(late, run_data.info, opts).status)
    assert "navigator" not in status_line(build_frame(early, run_data.info, opts).status)
    hidden = ViewOptions(layers={k: k != "global_plan" for k in LAYERS})
    assert build_frame(late, run_data.info, hidden).nodes["/nav/global_plan"] is None


def test_no_rollout_ramp_holds_the_rejected_red():
    """'rejected' is red; neither rollout ramp comes near it anywhere along its length
    (the old risk ramp ran through red and orange)."""
    v = np.linspace(0, 1, 501)
    for stops in (g.RISK_STOPS, g.WEIGHT_STOPS):
        ramp = g._lerp_colors(stops, v)
        assert np.abs(ramp - g.REJECTED.astype(float)).max(axis=1).min() > 90


def test_every_ramp_in_use_has_a_colour_bar_with_its_own_colours():
    from viewer.scene import WEIGHT_DECADES, colour_bars, risk_colors

    bars = {b.key: b for b in colour_bars(ViewOptions())}
    assert list(bars) == ["rollouts_weight", "p_joint", "p_occ"]
    w = bars["rollouts_weight"]
    # the weight bar's ends are the colours of a rollout 4 decades below the best and of the best
    ends = g.weight_colors(np.array([10.0 ** -WEIGHT_DECADES, 1.0]), np.zeros(2, bool))
    assert w.colours[0] == tuple(ends[0]) and w.colours[-1] == tuple(ends[1])
    assert [lab for _, lab in w.ticks] == ["1e-4", "1e-3", "1e-2", "1e-1", "1"]
    assert w.swatches[0] == (tuple(int(c) for c in g.REJECTED), "rejected")
    r = {b.key: b for b in colour_bars(ViewOptions(rollout_colour="risk"))}["rollouts_risk"]
    ends = risk_colors(np.array([[1e-6], [1.0]]), np.zeros(2, bool))
    assert r.colours[0] == tuple(ends[0]) and r.colours[-1] == tuple(ends[1])
    assert [f for f, _ in r.ticks] == pytest.approx([0, 1 / 3, 2 / 3, 1])
    # the field bar's top colour is a saturated field cell as drawn (composited over the floor)
    _, cols, _ = Image(g.field_rgba(np.ones((1, 1))), 0, 1, 0, 1, 0).cells()
    assert bars["p_joint"].colours[-1] == tuple(cols[0])
    opts = ViewOptions()
    opts.layers["field"] = opts.layers["rollouts"] = False
    assert [b.key for b in colour_bars(opts)] == ["p_occ"]


def test_rollouts_are_drawn_above_the_occupancy_fields():
    from viewer.scene import Z

    assert min(Z["rollouts"], Z["nominal"], Z["footprint"], Z["peds"]) > max(Z["field"], Z["robot_occ"]) + 0.02
    images = [k for k, (_, kind) in NODES.items() if kind == "image"]
    assert list(NODES)[: len(images)] == images  # created (and so drawn, where depths tie) first


def test_status_lines_carry_extra_overlay_lines():
    from viewer.app import status_lines

    s = {"t": 1.0, "step": 20, "p_hat": 0.00123, "c_t": False, "min_dist": 1.5, "horizon": 2, "horizon_s": 0.1,
         "n_rejected": 3, "all_rejected": False, "extra": [("recovery", "backup")]}
    lines = status_lines(s)
    assert lines[0] == "t = 1.00 s (step 20)" and "P̂_t = 0.00123" in lines[1] and lines[-1] == "recovery: backup"


def test_risk_chart_is_sized_for_the_panel_and_the_cursor_marks_the_time():
    from viewer.hud import CHART_CSS_PX, CHART_SCALE, risk_plot

    t = np.arange(0, 10, 0.05)
    plot = risk_plot(t, np.full(len(t), 1e-3), t > 8.0, t_end=10.0)
    assert plot.rgba.shape == (CHART_CSS_PX[1] * CHART_SCALE, CHART_CSS_PX[0] * CHART_SCALE, 4)
    # t = 5 s sits half way along the axes box
    assert plot.cursor_fraction(5.0) == pytest.approx(plot.ax_x0 + 0.5 * (plot.ax_x1 - plot.ax_x0))
    assert plot.cursor_fraction(-3.0) == pytest.approx(plot.ax_x0) and plot.cursor_fraction(99.0) == pytest.approx(plot.ax_x1)
    img = plot.with_cursor(5.0)
    changed = np.argwhere((img != plot.rgba).any(axis=-1))
    assert abs(np.median(changed[:, 1]) - plot.cursor_column(5.0)) <= 1
