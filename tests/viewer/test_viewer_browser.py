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
    return colour_share(png, PED, tol=PED_TOL) > 1e-4 and colour_share(png, WALLS, tol=20) > 1e-3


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


def _offsets_while_playing(url: str, m_per_px_of, tmp_path, n_shots: int = 6) -> list:
    """Screenshots taken while the page moves; per shot the heat-peak -> ring distances [m]."""
    import numpy as np

    from viewer.browser import heat_to_marker_offsets, screenshot

    peak, shots = _heat_peak_rgb(), []

    def enough(png: bytes) -> bool:
        if _scene_drawn(png):
            shots.append(png)
        return len(shots) >= n_shots

    res = screenshot(url, tmp_path / "shot.png", (1600, 900), wait_s=100, until=enough)
    assert res["ready"] and res["canvas"], res
    mpp = m_per_px_of(res["canvas"][1])
    out = [heat_to_marker_offsets(png, PED, peak, mpp) for png in shots]
    assert sum(len(o) for o in out) >= n_shots, "no field peaks found on the page"
    return [np.round(o, 3).tolist() for o in out]


LAG_TOL_M = 0.08  # horizon step 1 is 0.05 s ahead (<= 4.5 cm at the synthetic 0.9 m/s) plus ~2 px of centroid


def test_exported_field_peaks_sit_on_the_pedestrians_while_playing(run_data, tmp_path):
    """In frames of the exported HTML taken during playback, every P_joint peak lies within a
    few cm of a pedestrian's ring (it lagged 1-3 m behind when the field was a texture)."""
    import math

    from viewer.app import CAMERA_FOV_DEG, _distance_for_width, FOLLOW_SPAN_M, export_html
    from viewer.browser import metres_per_pixel

    opts = ViewOptions(horizon=1)
    for layer in ("robot", "estimate", "rollouts", "nominal", "robot_tube", "footprint", "ped_tubes"):
        opts.layers[layer] = False  # lines crossing a ring or the peak would move their centroids
    export_html(run_data, tmp_path / "replay.html", opts, follow=True, t_start=0.0)
    dist = _distance_for_width(FOLLOW_SPAN_M)
    offsets = _offsets_while_playing((tmp_path / "replay.html").as_uri(),
                                     lambda h: metres_per_pixel(dist, math.radians(CAMERA_FOV_DEG), h), tmp_path)
    assert all(d <= LAG_TOL_M for shot in offsets for d in shot), offsets
