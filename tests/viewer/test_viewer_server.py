"""The viser layer in a started server (no browser): node handles, stepping, ports, export, live."""

from __future__ import annotations

import base64
import math
import re
import socket
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from viewer.scene import NODES, ViewOptions


@pytest.fixture
def replay(run_data, free_port):
    from viewer.app import ReplayApp

    app = ReplayApp(run_data, port=free_port, host="127.0.0.1")
    yield app
    app.close()


def test_replay_creates_real_viser_nodes(replay):
    import viser

    replay.show(30)
    h = replay.nodes.handles
    for name in NODES:
        assert name in h, name
    assert isinstance(h["/plan/rollouts"], viser.LineSegmentsHandle)
    assert isinstance(h["/peds/true"], viser.LineSegmentsHandle)
    # heat maps are square point clouds (drawn in the frame they arrive; a texture decodes late)
    assert isinstance(h["/field/p_joint"], viser.PointCloudHandle)
    assert isinstance(h["/robot/true"], viser.MeshHandle)
    # the risk chart is a GUI image in the side panel (nothing textual is in the scene)
    assert isinstance(replay.panel.chart, viser.GuiImageHandle)
    assert not any(name.startswith("/hud") for name in h)
    assert h["/plan/rollouts"].points.shape == (12 * 20, 2, 3)
    field = replay.frame.nodes["/field/p_joint"]
    assert h["/field/p_joint"].points.shape == (int((field.rgba[..., 3] > 0).sum()), 3)
    assert h["/field/p_joint"].point_size == pytest.approx(0.5 * 0.05 * 1.08)
    assert replay.url == f"http://127.0.0.1:{replay.port}"


def test_replay_stepping_changes_the_nodes(replay):
    h = replay.nodes.handles
    replay.show(4)
    rollouts_a = h["/plan/rollouts"].points.copy()
    robot_a = np.array(h["/robot/true"].position)
    field_a = h["/field/p_joint"].points.copy()
    replay.show(60)
    assert not np.allclose(rollouts_a, h["/plan/rollouts"].points)
    assert np.array(h["/robot/true"].position)[0] > robot_a[0] + 1.0
    assert not np.array_equal(field_a, h["/field/p_joint"].points)
    assert replay.time_slider.value == pytest.approx(replay.run.t[60])
    # the GUI slider drives the frame shown
    replay.time_slider.value = float(replay.run.t[20])
    deadline = time.time() + 5
    while replay.step != 20 and time.time() < deadline:
        time.sleep(0.05)
    assert replay.step == 20
    # a layer toggle hides its nodes
    replay.layer_boxes["rollouts"].value = False
    deadline = time.time() + 5
    while h["/plan/rollouts"].visible and time.time() < deadline:
        time.sleep(0.05)
    assert not h["/plan/rollouts"].visible


def _wait_for(cond, timeout_s: float = 10.0) -> bool:
    """Poll ``cond`` until true or the timeout (never an unbounded wait)."""
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def test_playback_advances_by_speed_and_stops_at_the_end(run_data, free_port):
    from viewer.app import ReplayApp

    app = ReplayApp(run_data, port=free_port, host="127.0.0.1", play_thread=False)
    try:
        app.show(0)
        app.speed.value = "2x"
        assert app.advance(1.0) == 0  # paused: nothing moves
        app.set_playing(True)
        assert app.advance(0.5) == 20  # 0.5 s at 2x = 1 s = 20 steps of 50 ms
        assert app.advance(0.01) == 20 and app.advance(0.02) == 21  # the remainder carries over
        assert app.advance(100.0) == run_data.n_steps - 1 and not app.playing
        assert app.play_button.label == "Play"
        app.loop.value = True
        app.set_playing(True)  # at the end, play restarts from the beginning
        assert app.step == 0
    finally:
        app.close()


def test_replay_plays_in_its_thread(replay):
    replay.show(0)
    replay.speed.value = "8x"
    replay.set_playing(True)
    try:
        assert _wait_for(lambda: replay.step > 10)
    finally:
        replay.set_playing(False)


def test_busy_port_moves_to_the_next_free_one(run_data):
    from viewer.app import ReplayApp

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        busy = s.getsockname()[1]
        app = ReplayApp(run_data, port=busy, host="127.0.0.1")
        try:
            assert app.port != busy and app.port > busy
            assert app.url.endswith(f":{app.port}")
        finally:
            app.close()


def _decode_export(html: str) -> dict:
    import msgspec
    import zstandard

    b64 = re.search(r'window.__VISER_EMBED_DATA__="([^"]+)"', html).group(1)
    raw = base64.b64decode(b64)
    size = int.from_bytes(raw[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[8:], max_output_size=size)
    n = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8:8 + n])


def test_export_is_one_self_contained_html(run_data, tmp_path):
    from viewer.app import export_frames, export_html

    out = export_html(run_data, tmp_path / "replay.html", ViewOptions(horizon=5), max_frames=15)
    html = (tmp_path / "replay.html").read_text()
    assert out["frames"] == len(export_frames(run_data, 15)) and out["frames"] <= 16
    assert "<script" in html and "__VISER_EMBED_DATA__" in html
    assert not re.search(r'<script[^>]+src=', html)  # no external scripts
    rec = _decode_export(html)
    assert rec["durationSeconds"] == pytest.approx(float(run_data.t[-1] - run_data.t[0]) + 0.5, abs=0.2)
    names = {m[1].get("name") for m in rec["messages"] if isinstance(m[1], dict)}
    for name in ("/plan/rollouts", "/field/p_joint", "/peds/tubes", "/world/walls"):
        assert name in names
    assert not any(str(n).startswith("/hud") for n in names)
    times = [m[0] for m in rec["messages"]]
    assert times == sorted(times) and times[-1] > 1.0  # frames are spread over the timeline


def test_a_long_run_exports_at_most_150_frames_ending_on_its_last_step():
    """What keeps an export of a 90-s or longer run under 5 MB (issue 31: 4.1 MB for a
    110.6-s c6p6 run, docs/screenshots/issue31/README.md): at most EXPORT_MAX_FRAMES recorded
    cycles, evenly strided, plus the last step."""
    from viewer.app import EXPORT_MAX_FRAMES, export_frames

    n_steps = 2213  # 110.6 s at 20 Hz, a record every 2nd cycle
    run = SimpleNamespace(n_steps=n_steps, n_cycles=1107, cycle_step=np.arange(0, n_steps, 2),
                          t=np.arange(n_steps) * 0.05)
    steps = export_frames(run)
    assert EXPORT_MAX_FRAMES == 150 and len(steps) <= EXPORT_MAX_FRAMES + 1
    assert steps[0] == 0 and steps[-1] == n_steps - 1 and np.all(np.diff(steps) > 0)
    assert set(np.diff(steps[:-1])) == {16}  # ceil(1107 / 150) = 8 cycles of 2 steps: evenly strided
    late = export_frames(run, t_start=60.0)
    assert run.t[late[0]] >= 60.0 and len(late) <= EXPORT_MAX_FRAMES + 1


def test_cli_export(synth_run_dir, tmp_path):
    from viewer.cli import main

    assert main([str(synth_run_dir), "--export", str(tmp_path / "x.html"), "--max-frames", "5"]) == 0
    assert (tmp_path / "x.html").stat().st_size > 500_000


# ----------------------------------------------------------------------------- live

def _fake_episode(step: int, K: int = 64, T: int = 20, n_peds: int = 3):
    from ducct.messages import CorridorMap, CycleRecord, PredictionTube

    g = torch.Generator().manual_seed(step)
    x = 2.0 + 0.05 * step
    roll = torch.zeros(K, T + 1, 3)
    roll[:, :, 0] = x + torch.linspace(0, 1, T + 1)
    roll[:, :, 1] = 3.0 + torch.randn(K, 1, generator=g) * torch.linspace(0, 0.5, T + 1)
    w = torch.softmax(torch.randn(K, generator=g), 0)
    record = CycleRecord(rollouts=roll, weights=w, rejected=torch.arange(K) % 7 == 0,
                         critic_costs={"goal": torch.rand(K, generator=g)}, nominal=roll[0], u_star=torch.zeros(T, 2),
                         risk=torch.rand(K, T, generator=g) * 0.01, robot_tube_mean=roll[0].clone(),
                         robot_tube_cov=torch.eye(3).repeat(T + 1, 1, 1) * 0.01, p_exec=0.01, all_rejected=False)
    ped = torch.tensor([[10.0 + i, 1.0 + 2 * i] for i in range(n_peds)])
    mean = ped[:, None, :] + torch.linspace(0.05, 1.0, T)[None, :, None]
    cov = torch.eye(2).repeat(n_peds, T, 1, 1) * torch.linspace(0.01, 0.1, T)[None, :, None, None]
    tube = PredictionTube(np.arange(n_peds), ped, mean, cov)
    truth = SimpleNamespace(robot_pose=np.array([x, 3.0, 0.0]), ped_ids=np.arange(n_peds), ped_pos=ped.numpy())
    world = SimpleNamespace(truth=truth, map=CorridorMap.rectangle(40.0, 6.0))
    row = {"t": 0.05 * step, "x": x, "y": 3.0, "yaw": 0.0, "x_est": x + 0.1, "y_est": 3.0, "yaw_est": 0.0,
           "cov_xx": 0.02, "cov_xy": 0.0, "cov_xyaw": 0.0, "cov_yy": 0.01, "cov_yyaw": 0.0, "cov_yawyaw": 0.001,
           "p_hat": 0.01, "c_t": step % 10 == 0, "min_dist": 2.0}
    ep = SimpleNamespace(last_record=record, last_tube=tube, world=world, l_combined=0.8, goal=np.array([38.0, 3.0]))
    return {"row": row, "episode": ep}


def _live_cfg(port: int):
    return SimpleNamespace(viewer=SimpleNamespace(live=True, port=port), log=SimpleNamespace(n_rollouts=16),
                           world=SimpleNamespace(corridor_length=40.0, corridor_width=6.0, goal=[38.0, 3.0]),
                           controller=SimpleNamespace(name="ducct", mppi=SimpleNamespace(T=20, dt=0.05),
                                                      risk=SimpleNamespace(l_robot=0.3, l_person=0.5)))


def test_live_without_client_does_nothing_expensive(free_port, capsys, monkeypatch):
    import viewer.live as live_mod
    from viewer.live import make_live_callback

    live = make_live_callback(_live_cfg(free_port))
    try:
        assert f"http://127.0.0.1:{live.port}" in capsys.readouterr().out

        def boom(*a, **k):
            raise AssertionError("built a frame with no browser connected")

        monkeypatch.setattr(live_mod, "snapshot_from_episode", boom)
        monkeypatch.setattr(live_mod, "build_frame", boom)
        monkeypatch.setattr(live, "sleep", boom)  # no pacing either
        for s in range(50):
            live(_fake_episode(s))
        assert live.draws == 0 and live.frame is None
        assert len(live._trail) == 50 and live._t[-1] == pytest.approx(49 * 0.05)
    finally:
        live.close()


def _clicked(button) -> None:
    button._impl.update_cb[0](None)


def _call_in_thread(live, info) -> threading.Thread:
    th = threading.Thread(target=live, args=(info,), daemon=True)
    th.start()
    return th


def test_live_with_a_client_draws_the_episode(free_port, monkeypatch):
    from viewer.live import make_live_callback

    live = make_live_callback(_live_cfg(free_port))
    try:
        monkeypatch.setattr(live.server, "get_clients", lambda: {1: SimpleNamespace()})
        live.pace.value = False
        live.min_interval_s = 0.0
        live.plot_interval_s = 0.0
        for s in range(5):
            live(_fake_episode(s))
        assert live.draws == 5
        frame = live.frame
        assert frame.status["step"] == 4 and frame.status["t"] == pytest.approx(0.2)
        assert frame.nodes["/plan/rollouts"].points.shape == (16 * 20, 2, 3)  # strided to log.n_rollouts
        assert frame.count("/peds/true") == 3 * 32
        assert frame.count("/peds/tube_h") == 3 * 24
        h = live.nodes.handles
        assert h["/field/p_joint"].visible and h["/plan/rollouts"].points.shape == (320, 2, 3)
        assert len(live.uplot.data[0]) == 5
        # the horizon slider redraws the field at that step
        field_1 = h["/field/p_joint"].points.copy()
        live.horizon.value = 20
        assert _wait_for(lambda: live.opts.horizon == 20)
        assert not np.array_equal(field_1, h["/field/p_joint"].points)
    finally:
        live.close()


def test_live_pause_blocks_the_loop_and_step_lets_one_through(free_port, monkeypatch):
    from viewer.live import make_live_callback

    live = make_live_callback(_live_cfg(free_port))
    threads = []
    try:
        monkeypatch.setattr(live.server, "get_clients", lambda: {1: SimpleNamespace()})
        live.pace.value = False
        live(_fake_episode(0))
        _clicked(live.pause_button)
        assert live.pause_button.label == "Resume"
        threads.append(_call_in_thread(live, _fake_episode(1)))
        assert _wait_for(lambda: live.frame.status["step"] == 1)  # the paused step is shown ...
        threads[-1].join(0.3)
        assert threads[-1].is_alive() and "paused" in live.status_md.content  # ... and its hook does not return
        _clicked(live.step_button)  # one step: this call returns ...
        threads[-1].join(10.0)
        assert not threads[-1].is_alive()
        threads.append(_call_in_thread(live, _fake_episode(2)))  # ... and the next one pauses again
        assert _wait_for(lambda: live.frame.status["step"] == 2)
        threads[-1].join(0.3)
        assert threads[-1].is_alive()
        _clicked(live.pause_button)  # resume
        threads[-1].join(10.0)
        assert not threads[-1].is_alive() and live.pause_button.label == "Pause"
        live(_fake_episode(3))  # running again: returns at once
    finally:
        live.close()
        for th in threads:
            th.join(10.0)
    assert not any(th.is_alive() for th in threads)


def test_live_pause_is_released_when_the_last_browser_leaves(free_port, monkeypatch):
    from viewer.live import make_live_callback

    live = make_live_callback(_live_cfg(free_port))
    clients = {1: SimpleNamespace()}
    try:
        monkeypatch.setattr(live.server, "get_clients", lambda: dict(clients))
        live.pace.value = False
        _clicked(live.pause_button)
        th = _call_in_thread(live, _fake_episode(0))
        assert _wait_for(lambda: live.frame is not None and live.frame.status["step"] == 0)
        th.join(0.3)
        assert th.is_alive()
        clients.clear()
        th.join(10.0)
        assert not th.is_alive()
    finally:
        live.close()


class _FakeClock:
    def __init__(self):
        self.now, self.slept = 100.0, []

    def __call__(self) -> float:
        return self.now

    def sleep(self, dt: float) -> None:
        self.slept.append(dt)
        self.now += dt


def test_live_pacing_keeps_real_time(free_port, monkeypatch):
    from viewer.live import LiveViewer

    live = LiveViewer(port=free_port, announce=False)
    clock = _FakeClock()
    live.clock, live.sleep = clock, clock.sleep
    try:
        monkeypatch.setattr(live.server, "get_clients", lambda: {1: SimpleNamespace()})
        live.min_interval_s = math.inf
        live.plot_interval_s = math.inf
        for s in range(10):
            clock.now += 0.01  # each step computes in 10 ms of wall time
            live(_fake_episode(s))
        # the first step starts the clock; each later one waits out the rest of its 50 ms
        assert len(clock.slept) == 9 and clock.slept == pytest.approx([0.04] * 9)
        live.pace.value = False
        live(_fake_episode(10))
        assert len(clock.slept) == 9
    finally:
        live.close()


def test_live_redraws_the_risk_chart_image_less_often_than_the_uplot_chart(free_port, monkeypatch):
    import viewer.live as live_mod
    from viewer.live import LiveViewer

    live = LiveViewer(port=free_port, announce=False, plot_interval_s=0.0, hud_every=3)
    calls = []
    real = live_mod.risk_plot
    monkeypatch.setattr(live_mod, "risk_plot", lambda t, *a, **k: calls.append(len(t)) or real(t, *a, **k))
    try:
        monkeypatch.setattr(live.server, "get_clients", lambda: {1: SimpleNamespace()})
        live.pace.value = False
        for s in range(10):
            live(_fake_episode(s))
        assert len(live.uplot.data[0]) == 10  # the panel chart: every step here
        assert calls == [2, 5, 8]  # the matplotlib plot: every 3rd update (from the 2nd step on)
        assert live.panel.plot.t1 >= live._t[-1]  # the cursor stays inside the plot until the next redraw
    finally:
        live.close()


# ----------------------------------------------------------------------------- options, keep serving, shutdown

def test_export_and_replay_start_at_t(run_data, free_port, tmp_path):
    from viewer.app import ReplayApp, export_frames, follow_camera

    steps = export_frames(run_data, 300, t_start=2.0)
    assert run_data.t[steps[0]] == pytest.approx(2.0) and steps[-1] == run_data.n_steps - 1
    app = ReplayApp(run_data, port=free_port, host="127.0.0.1", play_thread=False, t_start=2.0, follow=True)
    try:
        assert app.step == 40 and app.follow.value
        pos, look = follow_camera(*map(float, run_data.robot_pose[40, :2]))
        assert np.allclose(app.server.initial_camera.look_at, look)
    finally:
        app.close()


def test_keep_serving_holds_the_page_until_told_then_stops(free_port):
    from viewer.live import make_live_callback

    live = make_live_callback(_live_cfg(free_port))
    waited = []
    live(_fake_episode(0))
    live.finish(keep_serving=True, wait=lambda: waited.append(_port_open(live.port)))
    assert waited == [True]  # still serving after the episode, while waiting
    assert not _port_open(live.port)  # then closed
    live.close()  # a second close is harmless


def _port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(2.0)
        return s.connect_ex(("127.0.0.1", port)) == 0


# ----------------------------------------------------------------------------- the side panel

def test_the_panel_chart_cursor_follows_the_frame_and_the_bars_follow_the_options(run_data, free_port):
    """The risk chart's cursor is drawn at the shown step's time (dark column inside the
    axes box), and the colour bars are those of the ramps in use."""
    from viewer.app import ReplayApp

    app = ReplayApp(run_data, port=free_port, host="127.0.0.1", play_thread=False)
    try:
        plot = app.panel.plot
        for step in (10, 60):
            app.show(step)
            img = np.asarray(app.panel.chart.image)
            col = plot.cursor_column(float(run_data.t[step]))
            H = img.shape[0]
            rows = slice(int((1 - plot.ax_y1) * H) + 2, int((1 - plot.ax_y0) * H) - 2)
            assert (img[rows, col, :3] == 20).all()  # the cursor's colour down the whole axes box
            assert not (plot.rgba[rows, col, :3] == 20).all()  # ... which the bare chart does not have there
        assert app.panel._bar_keys == ("rollouts_weight", "p_joint", "p_occ")
        app.rollout_colour.value = "risk"
        assert _wait_for(lambda: app.panel._bar_keys == ("rollouts_risk", "p_joint", "p_occ"))
        assert "peak risk" in app.panel.bars.content and "rejected" in app.panel.bars.content
        app.layer_boxes["field"].value = False
        assert _wait_for(lambda: app.panel._bar_keys == ("rollouts_risk", "p_occ"))
        assert "APR [%]" in app.panel.metrics.content and "| outcome | timeout |" in app.panel.metrics.content
    finally:
        app.close()


def test_export_carries_the_side_panel_with_each_frames_status(run_data, tmp_path):
    import json

    from viewer.app import export_frames, export_html

    export_html(run_data, tmp_path / "replay.html", ViewOptions(horizon=5), max_frames=15, t_start=1.0, speed=2.0)
    html = (tmp_path / "replay.html").read_text()
    assert html.count("id='ducct-panel'") == 1 and html.index("id='ducct-panel'") < html.rindex("</body>")
    data = json.loads(re.search(r"window.__DUCCT_PANEL__ = (\{.*?\});</script>", html).group(1))
    steps = export_frames(run_data, 15, t_start=1.0)
    assert len(data["times"]) == len(data["status"]) == len(data["cursor"]) == len(steps)
    # playback time of frame k: its run time since the start, at 2x
    np.testing.assert_allclose(data["times"], (run_data.t[steps] - run_data.t[steps[0]]) / 2.0, atol=1e-4)
    assert data["status"][0].startswith("t = 1.00 s (step 20)") and "min dist = " in data["status"][0]
    assert all(np.diff(data["cursor"]) >= 0) and data["t_start"] == pytest.approx(1.0) and data["speed"] == 2.0
    for text in ("P_joint, pedestrians", "rollouts: weight / best weight (log)", "1e-4", "Legend", "APR [%]",
                 "rejected rollout", "data:image/png;base64,"):
        assert text in html, text


def test_cli_refuses_to_picture_a_run_without_a_record(synth_run_dir, tmp_path, capsys):
    """A run logged with log.cycles=false has no pedestrians to draw: --screenshot and
    --export say so in one line and exit 2, writing nothing."""
    import shutil

    from viewer.cli import main

    run = tmp_path / "run"
    shutil.copytree(synth_run_dir, run)
    (run / "record.npz").unlink()
    cfg = run / ".hydra" / "config.yaml"
    cfg.write_text(cfg.read_text().replace("cycles: true", "cycles: false"))
    for flag, out in (("--screenshot", tmp_path / "x.png"), ("--export", tmp_path / "x.html")):
        with pytest.raises(SystemExit) as exc:
            main([str(run), flag, str(out)])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "no record.npz" in err and "log.cycles=false" in err, err
        assert not out.exists()
