"""Headless-Chromium screenshots of a viewer page over the DevTools protocol.

Used by the browser test and to make the docs screenshots; needs only a Chromium
binary (``apt-get install -y chromium``) and the ``websockets`` package viser already
depends on. Chromium renders WebGL with SwiftShader (no GPU needed).

    python -m viewer.browser URL_OR_EXPORT.html OUT.png [--wait 60] [--size 1400x900]

waits until the scene is drawn (the walls' grey is on the page), hides viser's
notifications (the WebGL toast) and writes the PNG: the way to picture an export, whose
player never lets a plain ``chromium --headless --screenshot`` page go idle.
"""

from __future__ import annotations

import argparse
import base64
import itertools
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars", "--mute-audio")


def find_chromium() -> str | None:
    env = os.environ.get("DUCCT_CHROMIUM")
    for path in ((env,) if env else ()) + CHROMIUM_CANDIDATES:
        if path and Path(path).exists():
            return path
    return shutil.which("chromium")


class _Cdp:
    def __init__(self, ws_url: str):
        from websockets.sync.client import connect

        self.ws = connect(ws_url, max_size=None, open_timeout=20)
        self.ids = itertools.count(1)

    def call(self, method: str, timeout: float = 60.0, **params):
        msg_id = next(self.ids)
        self.ws.send(json.dumps({"id": msg_id, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while True:
            raw = self.ws.recv(timeout=max(0.1, deadline - time.monotonic()))
            msg = json.loads(raw)
            if msg.get("id") == msg_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    def evaluate(self, expr: str):
        res = self.call("Runtime.evaluate", expression=expr, returnByValue=True)
        return res.get("result", {}).get("value")

    def close(self):
        self.ws.close()


CANVAS_SIZE_JS = """(() => { const c = document.querySelector('canvas');
  return c ? [c.clientWidth, c.clientHeight] : null; })()"""

HIDE_NOTIFICATIONS_JS = """(() => { const s = document.createElement('style');
  s.textContent = '[class*="mantine-Notification"], [class*="mantine-Notifications"] { display: none !important; }';
  document.head.appendChild(s); return true; })()"""


def screenshot(url: str, out_png: str | Path, size: tuple[int, int] = (1600, 900), wait_s: float = 10.0,
               chromium: str | None = None, timeout_s: float = 120.0, js_after_load: str | None = None,
               until=None, hide_notifications: bool = True, probe_js: str | None = None) -> dict:
    """Load ``url`` in headless Chromium and save a PNG of the page.

    viser streams the scene over its websocket and renders with requestAnimationFrame,
    so there is no load event that means "drawn": without ``until`` the page gets
    ``wait_s`` seconds of real time; with ``until`` (a predicate on the PNG bytes) a
    screenshot is taken every second until it holds or ``wait_s`` has passed
    (``"ready"`` in the result says which). Every wait is bounded; Chromium is killed
    in any case. Returns {"path", "title", "ready", "waited_s", "canvas", "text", "probe"}:
    the WebGL canvas's [width, height] in CSS pixels (to turn pixels into metres), the
    page's visible text (``document.body.innerText``) and the value of ``probe_js``
    evaluated just before the last capture.
    """
    chromium = chromium or find_chromium()
    if chromium is None:
        raise FileNotFoundError("no Chromium binary (apt-get install -y chromium)")
    profile = tempfile.mkdtemp(prefix="ducct-chromium-")
    proc = subprocess.Popen(
        [chromium, *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-port=0",
         f"--window-size={size[0]},{size[1]}", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        ws_url = _devtools_url(proc, timeout_s=60.0)
        browser = _Cdp(ws_url)
        target = browser.call("Target.createTarget", url="about:blank")["targetId"]
        page_ws = re.sub(r"/devtools/browser/.*$", f"/devtools/page/{target}", ws_url)
        page = _Cdp(page_ws)
        page.call("Page.enable")
        page.call("Runtime.enable")
        page.call("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1], deviceScaleFactor=1,
                  mobile=False)
        t0 = time.monotonic()
        page.call("Page.navigate", url=url, timeout=timeout_s)
        ready, png, hidden = until is None, b"", False
        while True:
            time.sleep(1.0 if until is not None else max(0.0, wait_s - (time.monotonic() - t0)))
            if hide_notifications and not hidden:
                hidden = bool(page.evaluate(HIDE_NOTIFICATIONS_JS))
            if until is None or time.monotonic() - t0 >= wait_s:
                break
            png = base64.b64decode(page.call("Page.captureScreenshot", format="png", timeout=timeout_s)["data"])
            if until(png):
                ready = True
                break
        if js_after_load:
            page.evaluate(js_after_load)
            time.sleep(1.0)
        if hide_notifications:
            page.evaluate(HIDE_NOTIFICATIONS_JS)
            time.sleep(0.3)
        title = page.evaluate("document.title")
        canvas = page.evaluate(CANVAS_SIZE_JS)
        text = page.evaluate("document.body.innerText")
        probe = page.evaluate(probe_js) if probe_js else None
        png = base64.b64decode(page.call("Page.captureScreenshot", format="png", timeout=timeout_s)["data"])
        if until is not None and not ready:
            ready = bool(until(png))
        out_png = Path(out_png)
        out_png.write_bytes(png)
        page.close()
        browser.close()
        return {"path": str(out_png), "title": title, "ready": ready, "waited_s": time.monotonic() - t0,
                "canvas": canvas, "text": text, "probe": probe}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
        shutil.rmtree(profile, ignore_errors=True)


def _devtools_url(proc: subprocess.Popen, timeout_s: float) -> str:
    """The browser's DevTools websocket URL from its stderr (read in a thread: bounded)."""
    import queue
    import threading

    lines: queue.Queue = queue.Queue()

    def pump() -> None:
        for line in proc.stderr:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=max(0.1, deadline - time.monotonic()))
        except queue.Empty:
            break
        if line is None:
            break
        m = re.search(r"DevTools listening on (ws://\S+)", line)
        if m:
            return m.group(1)
    raise RuntimeError("Chromium did not open a DevTools port")


def colour_share(png: bytes | str | Path, rgb: tuple[int, int, int], tol: int = 40) -> float:
    """Share of pixels within ``tol`` (per channel) of ``rgb``."""
    import io

    import numpy as np
    from PIL import Image

    src = io.BytesIO(png) if isinstance(png, (bytes, bytearray)) else png
    img = np.asarray(Image.open(src).convert("RGB")).astype(int)
    return float((np.abs(img - np.asarray(rgb)).max(axis=-1) <= tol).mean())


def metres_per_pixel(camera_distance: float, fov_rad: float, canvas_height_px: int) -> float:
    """Ground-plane scale of a (near) top-down perspective view: the vertical field of view
    spans 2 d tan(fov / 2) metres at distance d over the canvas height."""
    import math

    return 2.0 * camera_distance * math.tan(0.5 * fov_rad) / float(canvas_height_px)


def colour_blobs(png, rgb: tuple[int, int, int], tol: int, min_px: int = 4):
    """Centroids (n, 2) [px: column, row] and sizes (n,) of the 8-connected blobs of
    pixels within ``tol`` of ``rgb``, blobs under ``min_px`` pixels dropped."""
    import io

    import numpy as np
    from PIL import Image
    from scipy import ndimage

    src = io.BytesIO(png) if isinstance(png, (bytes, bytearray)) else png
    img = np.asarray(Image.open(src).convert("RGB")).astype(int)
    mask = np.abs(img - np.asarray(rgb)).max(axis=-1) <= tol
    lab, n = ndimage.label(mask, structure=np.ones((3, 3)))
    if n == 0:
        return np.zeros((0, 2)), np.zeros(0, int)
    idx = np.arange(1, n + 1)
    sizes = np.asarray(ndimage.sum(mask, lab, idx), dtype=int)
    rc = np.asarray(ndimage.center_of_mass(mask, lab, idx), dtype=float).reshape(-1, 2)
    keep = sizes >= min_px
    return rc[keep][:, ::-1], sizes[keep]


def heat_to_marker_offsets(png, marker_rgb, heat_rgb, m_per_px: float, marker_tol: int = 45,
                           heat_tol: int = 25, join_px: int = 12, x_max_frac: float = 1.0,
                           min_peak_px: int = 30) -> np.ndarray:
    """Per pedestrian whose field peak is on the page: the distance [m] between the centroid
    of its peak-colour pixels and the centroid of its marker ring (the ring's centre).

    Marker and peak pixels closer than ``join_px`` form one group (a ring crossing the
    peak splits it into pieces; the pieces' joint centroid is still the peak's centre); a
    group of peak pixels with no ring in it (a field drawn away from every pedestrian)
    counts as infinitely far. Only columns left of ``x_max_frac`` of the width are read
    (the control panel covers the rest); groups cut by an edge, and specks under
    ``min_peak_px`` pixels (the axes gizmo's yellow), are skipped.
    """
    import io

    import numpy as np
    from PIL import Image
    from scipy import ndimage

    src = io.BytesIO(png) if isinstance(png, (bytes, bytearray)) else png
    img = np.asarray(Image.open(src).convert("RGB")).astype(int)
    img = img[:, : int(round(x_max_frac * img.shape[1]))]
    ring = np.abs(img - np.asarray(marker_rgb)).max(axis=-1) <= marker_tol
    peak = np.abs(img - np.asarray(heat_rgb)).max(axis=-1) <= heat_tol
    grown = ndimage.binary_dilation(ring | peak, iterations=join_px)
    lab, n = ndimage.label(grown, structure=np.ones((3, 3)))
    out = []
    for k in range(1, n + 1):
        member = lab == k
        pk, rg = peak & member, ring & member
        if pk.sum() < min_peak_px or member[:, -1].any() or member[:, 0].any() or member[0].any() or member[-1].any():
            continue
        if rg.sum() < 20:
            out.append(np.inf)
            continue
        c_pk = np.array(ndimage.center_of_mass(pk))
        c_rg = np.array(ndimage.center_of_mass(rg))
        out.append(float(np.linalg.norm(c_pk - c_rg)) * m_per_px)
    return np.asarray(out)


def image_stats(png: str | Path) -> dict:
    """How far from blank a screenshot is: distinct colours and the share of pixels that
    differ from the most common colour (the background)."""
    import numpy as np
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB"))
    flat = img.reshape(-1, 3)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    bg = colours[counts.argmax()]
    non_bg = float((np.abs(flat.astype(int) - bg).sum(axis=1) > 30).mean())
    return {"distinct_colours": int(len(colours)), "non_background": non_bg, "shape": img.shape}


WALLS_RGB = (60, 60, 60)  # viewer.scene.COLORS["walls"] (not imported: this module needs no viewer/torch)


def scene_drawn(png: bytes, x_max_frac: float = 0.74) -> bool:
    """The viewer's WebGL scene is on the page: the corridor walls show in their own grey
    left of the side panel (whose legend has a swatch of that grey); a page still fading
    in, or a blank one, has none."""
    import io

    import numpy as np
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    img = img[:, : int(round(x_max_frac * img.shape[1]))]
    return float((np.abs(img - np.asarray(WALLS_RGB)).max(axis=-1) <= 20).mean()) > 1e-4


def seek_export_js(t: float) -> str:
    """JavaScript that pauses an export's player and moves it to ``t`` seconds of playback
    (through its time box, as typing there does)."""
    return f"""(() => {{
  const box = document.querySelector('input.mantine-NumberInput-input');
  if (!box) return false;
  const bar = box.closest('.mantine-Paper-root') || box.parentElement.parentElement;
  const play = bar.querySelector('button');
  if (play && play.querySelector('svg') && !play.dataset.ducctPaused) {{ play.click(); play.dataset.ducctPaused = '1'; }}
  const set = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
  set.call(box, '{float(t):.3f}');
  box.dispatchEvent(new Event('input', {{ bubbles: true }}));
  box.dispatchEvent(new Event('change', {{ bubbles: true }}));
  box.blur();
  return true; }})()"""


def main(argv: list[str] | None = None) -> int:
    """``python -m viewer.browser URL_OR_FILE.html OUT.png [--at S]``: a PNG of a viewer page or
    of an exported HTML, taken once the scene is drawn (an export paused at S s of playback
    with ``--at``), with viser's notifications (the WebGL toast) hidden."""
    p = argparse.ArgumentParser(prog="python -m viewer.browser", description=main.__doc__.splitlines()[0])
    p.add_argument("url", help="http(s):// URL of a viewer, or an exported .html file")
    p.add_argument("out", help="PNG to write")
    p.add_argument("--wait", type=float, default=60.0, help="seconds to wait for the scene at most (default 60)")
    p.add_argument("--size", default="1400x900", help="page size WxH in CSS pixels (default 1400x900)")
    p.add_argument("--at", type=float, default=None, metavar="S",
                   help="an export: pause its player at S seconds of playback first (0: its first frame, --t)")
    a = p.parse_args(argv)
    try:
        w, h = (int(v) for v in a.size.lower().split("x"))
    except ValueError:
        print(f"viewer.browser: error: --size {a.size!r} is not WxH", file=sys.stderr)
        return 2
    url = a.url
    if "://" not in url:
        path = Path(url)
        if not path.is_file():
            print(f"viewer.browser: error: {url}: no such file", file=sys.stderr)
            return 2
        url = path.resolve().as_uri()
    if find_chromium() is None:
        print("viewer.browser: error: no Chromium binary (apt-get install -y chromium, or DUCCT_CHROMIUM=/path)",
              file=sys.stderr)
        return 2
    res = screenshot(url, a.out, (w, h), a.wait, until=scene_drawn,
                     js_after_load=None if a.at is None else seek_export_js(a.at))
    note = "" if res["ready"] else " (the scene had not been drawn when the wait ran out)"
    print(f"viewer.browser: wrote {res['path']} ({w}x{h}, after {res['waited_s']:.1f} s){note}")
    return 0 if res["ready"] else 1


if __name__ == "__main__":
    sys.exit(main())
