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


def _scene_drawn(png: bytes) -> bool:
    return colour_share(png, PED, tol=30) > 1e-4 and colour_share(png, WALLS, tol=20) > 1e-3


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
