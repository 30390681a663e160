"""A real browser: headless Chromium loads the replay page and the exported HTML, and the
screenshots show the scene (the WebGL canvas drew pedestrians and the corridor), not a
blank page. Skips when no Chromium is installed (``apt-get install -y chromium``)."""

from __future__ import annotations

import pytest

from viewer.browser import colour_share, find_chromium, image_stats
from viewer.scene import COLORS, ViewOptions

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(find_chromium() is None, reason="no Chromium binary (apt-get install -y chromium)"),
]

PED = COLORS["peds"]  # flat-shaded point clouds keep their colour; nothing in the GUI panel is orange
WALLS = COLORS["walls"]
PED_TOL = 45  # the rings are lines, which viser draws a little off their colour ((255, 140, 0) -> (238, 163, 38))


def _scene_drawn(png: bytes) -> bool:
    from viewer.browser import scene_drawn

    return colour_share(png, PED, tol=PED_TOL) > 1e-4 and scene_drawn(png)


def test_chromium_renders_the_replay_page(run_data, free_port, tmp_path):
    from viewer.app import ReplayApp
    from viewer.browser import screenshot

    app = ReplayApp(run_data, port=free_port, host="127.0.0.1", play_thread=False)
    try:
        app.show(40)
        res = screenshot(app.url, tmp_path / "replay.png", (1280, 720), wait_s=90, until=_scene_drawn)
    finally:
        app.close()
    stats = image_stats(tmp_path / "replay.png")
    assert res["ready"], stats
    assert stats["shape"] == (720, 1280, 3)
    assert stats["distinct_colours"] > 200 and stats["non_background"] > 0.05


def test_chromium_plays_the_exported_html(run_data, tmp_path):
    import io

    import numpy as np
    from PIL import Image

    from viewer.app import export_html
    from viewer.browser import screenshot

    export_html(run_data, tmp_path / "replay.html", ViewOptions(horizon=5), max_frames=20)
    drawn = []

    def plays(png: bytes) -> bool:
        """True once two drawn screenshots differ: the timeline moved the scene."""
        if not _scene_drawn(png):
            return False
        drawn.append(np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16))
        return len(drawn) > 1 and float((np.abs(drawn[-1] - drawn[0]).max(axis=-1) > 30).mean()) > 1e-3

    res = screenshot((tmp_path / "replay.html").as_uri(), tmp_path / "export.png", (1280, 720), wait_s=90,
                     until=plays)
    assert res["ready"], (len(drawn), image_stats(tmp_path / "export.png"))


# ----------------------------------------------------------------------------- the field sits on the pedestrians

def _heat_peak_rgb() -> tuple[int, int, int]:
    """The on-screen colour of a saturated field cell (P_joint = 1 composited over the floor)."""
    import numpy as np

    from viewer import geometry as g
    from viewer.scene import Image

    _, cols, _ = Image(g.field_rgba(np.ones((1, 1))), 0, 1, 0, 1, 0.0).cells()
    return tuple(int(c) for c in cols[0])


def _offsets_while_playing(url: str, m_per_px_of, tmp_path, n_shots: int = 4, x_max_frac: float = 1.0) -> list:
    """Screenshots taken while the page moves (up to ``n_shots`` in 120 s, at least 2); per
    shot the heat-peak -> ring distances [m] (each shot is saved in tmp_path for a look)."""
    import numpy as np

    from viewer.browser import heat_to_marker_offsets, screenshot

    peak, shots = _heat_peak_rgb(), []

    def enough(png: bytes) -> bool:
        if _scene_drawn(png):
            shots.append(png)
        return len(shots) >= n_shots

    res = screenshot(url, tmp_path / "shot.png", (1600, 900), wait_s=120, until=enough)
    for i, png in enumerate(shots):
        (tmp_path / f"playing-{i}.png").write_bytes(png)
    assert len(shots) >= 2 and res["canvas"], (len(shots), res)
    mpp = m_per_px_of(res["canvas"][1])
    out = [heat_to_marker_offsets(png, PED, peak, mpp, x_max_frac=x_max_frac) for png in shots]
    assert sum(len(o) for o in out) >= len(shots), ("too few field peaks on the page", out)
    return [np.round(o, 3).tolist() for o in out]


LAG_TOL_M = 0.08  # horizon step 1 is 0.05 s ahead (<= 4.5 cm at the synthetic 0.9 m/s) plus ~2 px of centroid


def test_exported_field_peaks_sit_on_the_pedestrians_while_playing(run_data, tmp_path):
    """In frames of the exported HTML taken during playback, every P_joint peak lies within a
    few cm of a pedestrian's ring (it lagged 1-3 m behind when the field was a texture)."""
    import math

    from viewer.app import CAMERA_FOV_DEG, PANEL_FRACTION, _distance_for_width, FOLLOW_SPAN_M, export_html
    from viewer.browser import metres_per_pixel

    opts = ViewOptions(horizon=1)
    for layer in ("robot", "estimate", "rollouts", "nominal", "robot_tube", "footprint", "ped_tubes"):
        opts.layers[layer] = False  # lines crossing a ring or the peak would move their centroids
    export_html(run_data, tmp_path / "replay.html", opts, follow=True, t_start=0.0)
    dist = _distance_for_width(FOLLOW_SPAN_M)
    # only the scene left of the export's side panel: its P_joint colour bar ends in the peak colour
    offsets = _offsets_while_playing((tmp_path / "replay.html").as_uri(),
                                     lambda h: metres_per_pixel(dist, math.radians(CAMERA_FOV_DEG), h), tmp_path,
                                     x_max_frac=PANEL_FRACTION + 0.05)  # the panel starts at ~0.81 of a 1600-px page
    print("export: heat-peak to ring offsets [m] per screenshot:", offsets)
    assert all(d <= LAG_TOL_M for shot in offsets for d in shot), offsets


def _walking_episode(step: int, dt: float = 0.05, T: int = 20):
    """A live episode stand-in: three pedestrians walking at 0.9 m/s and their exact prediction
    tube (mean h steps ahead, small covariance), the truth taken after the step as the loop does."""
    import numpy as np
    import torch
    from types import SimpleNamespace

    from ducct.messages import CorridorMap, CycleRecord, PredictionTube

    K = 16
    t = step * dt
    x = 2.0 + 0.5 * t
    start = np.array([[9.0, 1.5], [11.0, 3.0], [13.0, 4.5]])
    vel = np.array([[-0.9, 0.0], [-0.9, 0.0], [-0.9, 0.0]])
    now, after = start + vel * t, start + vel * (t + dt)
    k = np.arange(1, T + 1)[None, :, None]
    mean = torch.tensor(now[:, None, :] + vel[:, None, :] * dt * k, dtype=torch.float32)
    cov = torch.eye(2).repeat(3, T, 1, 1) * 0.004  # saturated within 0.17 m: the 0.25 m ring stays visible
    roll = torch.zeros(K, T + 1, 3)
    roll[:, :, 0] = x + torch.linspace(0, 1, T + 1)
    roll[:, :, 1] = 3.0
    record = CycleRecord(rollouts=roll, weights=torch.full((K,), 1.0 / K), rejected=torch.zeros(K, dtype=torch.bool),
                         critic_costs={"goal": torch.zeros(K)}, nominal=roll[0], u_star=torch.zeros(T, 2),
                         risk=torch.zeros(K, T), robot_tube_mean=None, robot_tube_cov=None, p_exec=0.0,
                         all_rejected=False)
    tube = PredictionTube(np.arange(3), torch.tensor(now, dtype=torch.float32), mean, cov)
    truth = SimpleNamespace(robot_pose=np.array([x, 3.0, 0.0]), ped_ids=np.arange(3), ped_pos=after)
    world = SimpleNamespace(truth=truth, map=CorridorMap.rectangle(40.0, 6.0))
    row = {"t": t, "x": x, "y": 3.0, "yaw": 0.0, "x_est": x, "y_est": 3.0, "yaw_est": 0.0, "cov_xx": 0.0,
           "cov_xy": 0.0, "cov_yy": 0.0, "p_hat": 0.0, "c_t": False, "min_dist": 3.0}
    return {"row": row, "episode": SimpleNamespace(last_record=record, last_tube=tube, world=world, l_combined=0.8,
                                                   goal=np.array([38.0, 3.0]))}


def test_live_field_peaks_sit_on_the_pedestrians(free_port, tmp_path):
    """The live page, fed a walking episode at 20 Hz while Chromium watches: every P_joint
    peak within a few cm of its pedestrian's ring."""
    import math
    import threading
    import time
    from types import SimpleNamespace

    from viewer.app import CAMERA_FOV_DEG, FOLLOW_SPAN_M, _distance_for_width
    from viewer.browser import metres_per_pixel
    from viewer.live import LiveViewer
    from viewer.data import WorldInfo

    live = LiveViewer(WorldInfo(T=20), port=free_port, host="127.0.0.1", pace=False, announce=False)
    for layer in ("robot", "estimate", "rollouts", "nominal", "robot_tube", "footprint", "ped_tubes"):
        live.opts.layers[layer] = live.nodes.layer_visible[layer] = False
    live.follow.value = True
    stop = threading.Event()

    def feed() -> None:
        step = 0
        while not stop.is_set():
            live(_walking_episode(step % 100))  # 5 s of walking, then again
            step += 1
            time.sleep(0.05)

    th = threading.Thread(target=feed, daemon=True)
    th.start()
    try:
        dist = _distance_for_width(FOLLOW_SPAN_M)
        offsets = _offsets_while_playing(live.url, lambda h: metres_per_pixel(dist, math.radians(CAMERA_FOV_DEG), h),
                                         tmp_path, x_max_frac=0.75)  # right of it: the panel
    finally:
        stop.set()
        th.join(10.0)
        live.close()
    print("live: heat-peak to ring offsets [m] per screenshot:", offsets)
    assert all(d <= LAG_TOL_M for shot in offsets for d in shot), offsets


def test_cli_screenshot_frames_the_whole_corridor_left_of_the_panel(synth_run_dir, tmp_path):
    """``ducct-view RUN --screenshot F.png --t S``: a 1400 x 900 PNG of the replay at t = S in
    which both end walls of the corridor are on the page and clear of the control panel."""
    import subprocess
    import sys
    from pathlib import Path

    import numpy as np
    from PIL import Image

    out = tmp_path / "shot.png"
    res = subprocess.run([sys.executable, "-m", "viewer.cli", str(synth_run_dir), "--screenshot", str(out), "--t", "2"],
                         cwd=Path(__file__).resolve().parents[2], capture_output=True, text=True, timeout=170)
    assert res.returncode == 0, res.stderr
    assert "(t = 2.00 s, step 40)" in res.stdout
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert img.shape == (900, 1400, 3)
    wall = (np.abs(img - np.asarray(WALLS)).max(axis=-1) <= 20).sum(axis=0) > 100  # columns of a vertical wall
    cols = np.flatnonzero(wall)
    assert len(cols), "no corridor end wall on the page"
    assert cols.min() > 5 and cols.max() < 0.74 * 1400, (cols.min(), cols.max())  # the panel starts at ~76 %


SHUTDOWN_SCRIPT = """
import shutil, subprocess, tempfile, time
from viewer.browser import FLAGS, find_chromium
from viewer.data import WorldInfo
from viewer.live import LiveViewer
live = LiveViewer(WorldInfo(), port={port}, host="127.0.0.1", announce=False)
profile = tempfile.mkdtemp()
browser = subprocess.Popen([find_chromium(), *FLAGS, "--user-data-dir=" + profile, live.url],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
t0 = time.time()
while not live.server.get_clients() and time.time() - t0 < 90:
    time.sleep(0.2)
print("clients", len(live.server.get_clients()), flush=True)
live.finish(keep_serving=False)  # the episode is over while the page is open
browser.terminate()
browser.wait(20)
shutil.rmtree(profile, ignore_errors=True)
print("closed", flush=True)
"""


def test_live_stops_without_a_traceback_while_a_browser_is_connected(free_port):
    import subprocess
    import sys
    from pathlib import Path

    res = subprocess.run([sys.executable, "-c", SHUTDOWN_SCRIPT.format(port=free_port)], capture_output=True,
                         text=True, timeout=150, cwd=Path(__file__).resolve().parents[2])
    assert res.returncode == 0, res.stderr
    assert "clients 1" in res.stdout and "closed" in res.stdout, res.stdout
    assert "Traceback" not in res.stderr and "RuntimeError" not in res.stderr, res.stderr


# ----------------------------------------------------------------------------- the side panel in the page

CHART_PROBE_JS = """(() => {
  const img = [...document.querySelectorAll('img')].find(i => i.naturalWidth === %d);
  if (!img) return null;
  const r = img.getBoundingClientRect();
  return {x: r.left, y: r.top, w: r.width, h: r.height, nw: img.naturalWidth, nh: img.naturalHeight,
          page_w: window.innerWidth};
})()"""


def _chart_probe() -> str:
    from viewer.hud import CHART_CSS_PX, CHART_SCALE

    return CHART_PROBE_JS % (CHART_CSS_PX[0] * CHART_SCALE)


def _check_chart_box(box: dict) -> None:
    """The chart is on the page, inside the side panel's column, wide enough, and its tick
    labels at least 9.5 CSS px tall (the in-scene plot's were about 5 px)."""
    from viewer.hud import CHART_FONT_PT, CHART_SCALE

    assert box is not None, "no risk chart image on the page"
    assert box["x"] >= 0.7 * box["page_w"] and box["x"] + box["w"] <= box["page_w"] + 1, box
    assert 240 <= box["w"] <= 340 and box["h"] > 0.6 * box["w"], box
    tick_px = CHART_FONT_PT * CHART_SCALE * box["w"] / box["nw"]
    assert tick_px >= 9.5, (tick_px, box)


def test_the_replay_panel_shows_status_chart_colour_bars_legend_and_metrics(run_data, free_port, tmp_path):
    from viewer.app import ReplayApp
    from viewer.browser import screenshot

    app = ReplayApp(run_data, port=free_port, host="127.0.0.1", play_thread=False, t_start=2.0,
                    opts=ViewOptions(rollout_colour="risk"))
    try:
        res = screenshot(app.url, tmp_path / "panel.png", (1400, 900), wait_s=120, until=_scene_drawn,
                         probe_js=_chart_probe())
    finally:
        app.close()
    assert res["ready"]
    text = res["text"]
    for want in ("t = 2.00 s (step 40)", "min dist = ", "rollouts: peak risk max_t P̂ (log)", "1e-6", "1e-2",
                 "rejected", "no risk", "P_joint, pedestrians (clipped density)", "P_occ, robot footprint",
                 "pedestrian, true (body outline)", "nominal trajectory", "APR [%]", "TD [s]"):
        assert want in text, (want, text[:2000])
    assert "weight / best weight" not in text  # the ramp not in use has no bar
    _check_chart_box(res["probe"])


def test_an_export_screenshot_shows_the_panel_and_its_frame(run_data, tmp_path):
    """The documented way to picture an export: ``python -m viewer.browser FILE.html OUT.png
    --at S`` pauses the player at S s of playback; the panel's status is that frame's, its
    time box says "s", and the chart has the panel's size."""
    import subprocess
    import sys
    from pathlib import Path

    from viewer.app import export_html
    from viewer.browser import scene_drawn, screenshot, seek_export_js

    export_html(run_data, tmp_path / "replay.html", ViewOptions(horizon=5), t_start=1.0)
    out = tmp_path / "export.png"
    res = subprocess.run([sys.executable, "-m", "viewer.browser", str(tmp_path / "replay.html"), str(out), "--at", "0"],
                         cwd=Path(__file__).resolve().parents[2], capture_output=True, text=True, timeout=170)
    assert res.returncode == 0, res.stderr
    assert scene_drawn(out.read_bytes())
    # the same page, read: paused at 1.5 s of playback = t 2.5 s of the run
    chart = _chart_probe().replace("document.querySelectorAll('img')", "document.querySelectorAll('#ducct-panel img')")
    probe = ("(() => ({unit: (document.getElementById('ducct-time-unit') || {}).textContent, "
             "status: document.getElementById('ducct-status').textContent, chart: " + chart + "}))()")
    res = screenshot((tmp_path / "replay.html").as_uri(), tmp_path / "read.png", (1400, 900), wait_s=120,
                     until=scene_drawn, js_after_load=seek_export_js(1.5), probe_js=probe)
    assert res["ready"] and res["probe"]["unit"] == "s", res["probe"]
    assert res["probe"]["status"].startswith("t = 2.50 s (step 50)"), res["probe"]
    for want in ("P_joint, pedestrians", "Legend", "APR [%]", "rollouts: weight / best weight (log)"):
        assert want in res["text"], want
    _check_chart_box(res["probe"]["chart"])
