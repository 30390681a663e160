"""The thin viser layer: nodes from :class:`~viewer.scene.SceneFrame`, the replay GUI, the HTML export.

:class:`SceneNodes` owns the scene tree (static corridor + one node per
:data:`viewer.scene.NODES` name + the in-scene risk plot) and uploads a frame inside
``server.atomic()``; nodes are created once and then only updated (or hidden).
:class:`ReplayApp` adds the GUI panel (playback, layers, horizon, risk plot, metrics)
over a :class:`~viewer.data.RunData`. :func:`export_html` records the replay with
viser's scene serializer and writes one self-contained HTML file.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from pathlib import Path

import numpy as np

from viewer import geometry as g
from viewer.data import RunData, WorldInfo
from viewer.hud import (RiskPlot, colour_bar_html, export_panel_html, legend_html, metrics_html, metrics_markdown,
                        risk_plot)
from viewer.scene import (COLORS, FLOOR_RGB, LAYERS, LEGEND, NODES, ROLLOUT_COLOURINGS, Z, Image, Lines, Points, Pose,
                          SceneFrame, ViewOptions, build_frame, colour_bars, export_options, static_walls)

HEAT_CELL_OVERLAP = 1.08  # a heat cell's square a little wider than the grid step: no seams between cells
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x", "8x")


def _viser():
    import viser

    return viser


def start_server(host: str = "127.0.0.1", port: int = 8080, label: str | None = None):
    """A ViserServer without viser's own banner (we print one line with the real port).

    viser binds the next free port when ``port`` is busy; ``server.get_port()`` says which.
    """
    import contextlib
    import io
    import logging

    viser = _viser()
    logging.getLogger("websockets").setLevel(logging.WARNING)  # under Hydra's INFO root logger
    for name in SHUTDOWN_NOISE_LOGGERS:
        logger = logging.getLogger(name)
        if not any(isinstance(f, _ShutdownNoise) for f in logger.filters):
            logger.addFilter(_ShutdownNoise())
    with contextlib.redirect_stdout(io.StringIO()):
        return viser.ViserServer(host=host, port=port, label=label, verbose=False)


SHUTDOWN_NOISE_LOGGERS = ("websockets", "websockets.server", "websockets.asyncio.server", "asyncio")


class _ShutdownNoise(logging.Filter):
    """Drop the tracebacks of a browser tab that drops its socket while the server stops
    (an aborted handshake, a callback submitted to the already-closed worker pool): they
    are the expected end of a session, not errors."""

    NOISE = ("opening handshake failed", "connection rejected", "cannot schedule new futures after shutdown",
             "did not receive a valid HTTP request")

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        if record.exc_info and record.exc_info[1] is not None:
            text += f" {record.exc_info[1]}"
        return not any(n in text for n in self.NOISE)


def stop_server(server) -> None:
    """Stop a viser server quietly (viser prints "(viser) Server stopped")."""
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


CAMERA_FOV_DEG = 30.0  # narrow, so the near top-down view has little perspective
# The narrowest page the default view is fitted to (1400 x 900); wider pages get margins.
SCREEN_ASPECT = 1400.0 / 900.0
PANEL_FRACTION = 0.74  # share of a 1400-px page left of the side panel (viser's, or the export's)
FOLLOW_SPAN_M = 14.0
CORRIDOR_MARGIN_M = 0.5  # floor shown beyond each end wall in the default view


def _distance_for_width(width_m: float) -> float:
    return width_m / (2.0 * math.tan(math.radians(CAMERA_FOV_DEG) / 2.0) * SCREEN_ASPECT)


def top_down_camera(info: WorldInfo, panel: bool = True) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(position, look_at) of a near top-down view in which the corridor (plus
    CORRIDOR_MARGIN_M at each end) spans the page left of the side panel."""
    frac = PANEL_FRACTION if panel else 0.98
    need = (info.length + 2.0 * CORRIDOR_MARGIN_M) / frac
    cx = 0.5 * info.length + (0.5 * need * (1.0 - frac) if panel else 0.0)
    cy = 0.5 * info.width
    dist = _distance_for_width(need)
    return (cx, cy - 0.03 * dist, dist), (cx, cy, 0.0)


def follow_camera(x: float, y: float, span: float = FOLLOW_SPAN_M, panel: bool = True):
    """A closer top-down view of (x, y), about ``span`` metres across; with ``panel`` the
    point sits left of the page centre, clear of the side panel on the right."""
    dist = _distance_for_width(span)
    cx = x + (0.12 * span if panel else 0.0)
    return (cx, y - 0.03 * dist, dist), (cx, y, 0.0)


def set_initial_camera(server, info: WorldInfo, panel: bool = True, at: tuple[float, float] | None = None) -> None:
    """The page's opening view: the whole corridor, or ``at`` = (x, y) followed (FOLLOW_SPAN_M across)."""
    pos, look = top_down_camera(info, panel) if at is None else follow_camera(at[0], at[1], panel=panel)
    server.initial_camera.fov = math.radians(CAMERA_FOV_DEG)
    server.initial_camera.position = pos
    server.initial_camera.look_at = look


class SceneNodes:
    """The scene tree of one viewer; ``apply(frame)`` uploads a frame. Nothing here is text
    or a chart: those are in the side panel (:class:`SidePanel`)."""

    def __init__(self, server, info: WorldInfo):
        self.server = server
        self.scene = server.scene
        self.info = info
        self.handles: dict[str, object] = {}
        self.layer_visible = {k: True for k in LAYERS}
        self._static()

    # ------------------------------------------------------------------ static scene
    def _static(self) -> None:
        info, scene = self.info, self.scene
        L, W = info.length, info.width
        verts = np.array([[0, 0, -0.01], [L, 0, -0.01], [L, W, -0.01], [0, W, -0.01]], dtype=np.float32)
        scene.add_mesh_simple("/world/floor", verts, np.array([[0, 1, 2], [0, 2, 3]]), color=FLOOR_RGB,
                              side="double", cast_shadow=False, receive_shadow=False)
        walls = static_walls(info)
        scene.add_line_segments("/world/walls", walls.points, walls.colors, thickness=walls.thickness,
                                thickness_units="screen")
        # Start and goal region (radius 2 m, docs/design.md §5).
        circ = g.ellipse_polylines(np.array([info.goal]), np.eye(2)[None] * 4.0, 1.0, 64)
        scene.add_line_segments("/world/goal", g.lift(g.closed_polyline_segments(circ), 0.001),
                                (40, 160, 40), thickness=2.0, thickness_units="screen")
        scene.add_label("/world/goal_label", "goal", position=(info.goal[0], info.goal[1] + 2.1, 0.05),
                        anchor="bottom-center")
        # The heat maps first: nodes are drawn in creation order where depths tie.
        for name in NODES:
            if NODES[name][1] == "image":
                self.handles[name] = scene.add_point_cloud(
                    name, np.zeros((1, 3), np.float32), np.zeros((1, 3), np.uint8), point_size=0.01,
                    point_shape="square", precision="float32", point_shading="flat", visible=False)
        # Robot markers: a triangle pointing along +x and the body circle (l_robot = 0.3 m).
        tri = np.array([[0.32, 0.0, 0.0], [-0.22, 0.2, 0.0], [-0.22, -0.2, 0.0]], dtype=np.float32)
        body = g.lift(g.closed_polyline_segments(g.ellipse_polylines(np.zeros((1, 2)), np.eye(2)[None] * 0.09,
                                                                     1.0, 32)), 0.0)
        for name, col, opacity in (("/robot/true", COLORS["robot"], None), ("/estimate/pose", COLORS["estimate"], 0.7)):
            h = scene.add_mesh_simple(name, tri, np.array([[0, 1, 2]]), color=col, opacity=opacity, side="double",
                                      cast_shadow=False, receive_shadow=False,
                                      position=(2.0, 3.0, Z["robot"] if name == "/robot/true" else Z["est_cov"]))
            scene.add_line_segments(f"{name}/body", body, col, thickness=2.0, thickness_units="screen")
            self.handles[name] = h

    # ------------------------------------------------------------------ per frame
    def apply(self, frame: SceneFrame) -> None:
        with self.server.atomic():
            for name, data in frame.nodes.items():
                self._set(name, data)

    def _set(self, name: str, data) -> None:
        h = self.handles.get(name)
        if data is None:
            if h is not None:
                h.visible = False
            return
        scene = self.scene
        if isinstance(data, Pose):
            h.position = (data.x, data.y, h.position[2])
            h.wxyz = g.quat_z(data.yaw)
        elif isinstance(data, Lines):
            if h is None:
                h = scene.add_line_segments(name, data.points, data.colors, thickness=data.thickness,
                                            thickness_units="screen")
            else:
                h.points = data.points
                h.colors = data.colors
        elif isinstance(data, Points):
            if h is None:
                h = scene.add_point_cloud(name, data.points, data.colors, point_size=data.size,
                                          point_shape="circle", precision="float32", point_shading="flat")
            else:
                h.points = data.points
                h.colors = data.colors
        elif isinstance(data, Image):  # heat maps: square points, drawn in the frame they arrive (Image.cells)
            pts, cols, side = data.cells()
            if not len(pts):
                if h is not None:
                    h.visible = False
                return
            if h is None:
                h = scene.add_point_cloud(name, pts, cols, point_size=0.5 * side * HEAT_CELL_OVERLAP,
                                          point_shape="square", precision="float32", point_shading="flat")
            else:
                h.points, h.colors = pts, cols
                h.point_size = 0.5 * side * HEAT_CELL_OVERLAP
        else:  # pragma: no cover
            raise TypeError(f"{name}: unknown node data {type(data).__name__}")
        self.handles[name] = h
        h.visible = True


def status_lines(s: dict) -> list[str]:
    """The frame's status as lines of text; ``s["extra"]`` [(label, value)] (e.g. the
    navigator's active recovery) is appended, so overlays can add their own lines."""
    def f(v, fmt):
        return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)

    lines = [f"t = {s['t']:.2f} s (step {s['step']})", f"P̂_t = {f(s['p_hat'], '{:.3g}')}   C_t = {int(bool(s['c_t']))}",
             f"min dist = {f(s['min_dist'], '{:.2f}')} m",
             f"horizon step {s['horizon']} (+{s['horizon_s']:.2f} s)"]
    if s.get("n_rejected") is not None:
        lines.append(f"rejected rollouts: {s['n_rejected']}" + (" (ALL: fallback)" if s.get("all_rejected") else ""))
    if s.get("nav_mode") not in (None, "", "follow_path"):  # the navigator's recovery (or its end) commands
        lines.append(f"navigator: {s['nav_mode'].upper()}")
    lines += [f"{k}: {v}" for k, v in s.get("extra", ())]
    return lines


def status_line(s: dict) -> str:
    return "   ".join(status_lines(s))


def status_markdown(s: dict) -> str:
    return "  \n".join(status_lines(s))


def risk_uplot_data(t, p_hat, c_t):
    p = np.nan_to_num(np.asarray(p_hat, dtype=float), nan=0.0)
    return (np.asarray(t, dtype=float), p, np.asarray(c_t, dtype=float))


def add_risk_uplot(gui, t, p_hat, c_t):
    return gui.add_uplot(
        risk_uplot_data(t, p_hat, c_t),
        ({"label": "t [s]"},
         {"label": "P̂_t", "stroke": "#1f5eea", "width": 1.5, "scale": "p"},
         {"label": "C_t", "stroke": "#e02020", "fill": "rgba(224,32,32,0.25)", "width": 1, "scale": "c"}),
        title="P̂_t and C_t (hover for values)",
        scales={"x": {"time": False}, "p": {"auto": True}, "c": {"range": [0, 1]}},
        axes=({}, {"scale": "p", "label": "P̂_t"}, {"scale": "c", "side": 1, "label": "C_t", "grid": {"show": False}}),
        aspect=1.6,
    )


class SidePanel:
    """The panel's readings, shared by the replay and the live page: the risk chart with
    its time cursor (a GUI image, :func:`viewer.hud.risk_plot`), the colour bars of the
    ramps in use and the legend (HTML), the metrics (markdown) and, collapsed, the same
    series as an interactive uPlot chart. Build it inside the GUI's current container."""

    def __init__(self, gui, opts: ViewOptions, episode: dict | None = None, title: str = "", run_dir: str = ""):
        self.plot: RiskPlot | None = None
        self._col = None
        self._bar_keys = None
        with gui.add_folder("Risk"):
            self.chart = gui.add_image(np.full((4, 4, 4), 255, np.uint8), format="png")
        with gui.add_folder("Colour scales and legend"):
            self.bars = gui.add_html("")
            self.legend = gui.add_html(legend_html(LEGEND))
        if episode is not None:
            with gui.add_folder("Metrics"):
                gui.add_markdown((f"**{title}**  \n" if title else "") + (f"`{run_dir}`" if run_dir else ""))
                self.metrics = gui.add_markdown(metrics_markdown(episode))
        with gui.add_folder("Risk, interactive", expand_by_default=False):
            self.uplot = add_risk_uplot(gui, np.zeros(2), np.zeros(2), np.zeros(2))
        self.set_bars(opts)

    def set_series(self, plot: RiskPlot, t, p_hat, c_t) -> None:
        """A new chart (and the uPlot series); the cursor is redrawn at the next :meth:`set_time`."""
        self.plot, self._col = plot, None
        self.uplot.data = risk_uplot_data(t, p_hat, c_t)

    def set_time(self, t: float) -> None:
        """Move the chart's cursor to time t [s] (re-sent only when it moves a pixel)."""
        if self.plot is None:
            return
        col = self.plot.cursor_column(t)
        if col != self._col:
            self._col = col
            self.chart.image = self.plot.with_cursor(t)

    def set_bars(self, opts: ViewOptions) -> None:
        bars = colour_bars(opts)
        keys = tuple(b.key for b in bars)
        if keys != self._bar_keys:
            self._bar_keys = keys
            self.bars.content = "".join(colour_bar_html(b) for b in bars) or "<i>no colour ramp shown</i>"


# ============================================================================ replay

class ReplayApp:
    """A run folder in the browser: ``ReplayApp(load_run(d)).serve_forever()``."""

    def __init__(self, run: RunData, port: int = 8080, host: str = "127.0.0.1", opts: ViewOptions | None = None,
                 play_thread: bool = True, t_start: float = 0.0, follow: bool = False):
        self.run = run
        self.opts = opts or ViewOptions()
        self.t_start, self.follow_start = float(t_start), bool(follow)
        self.requested_port = port
        self.server = start_server(host, port, f"DUCCT replay: {run.info.title}")
        try:
            self._setup(host, play_thread)
        except BaseException:
            stop_server(self.server)  # never leave a server listening behind a failed start
            raise

    def _setup(self, host: str, play_thread: bool) -> None:
        run = self.run
        self.port = self.server.get_port()
        self.host = host
        step0 = int(np.clip(np.searchsorted(run.t, self.t_start - 1e-9), 0, run.n_steps - 1))
        at = tuple(map(float, run.robot_pose[step0, :2])) if self.follow_start else None
        set_initial_camera(self.server, run.info, at=at)
        self.nodes = SceneNodes(self.server, run.info)
        self._lock = threading.RLock()
        self.step = 0
        self.playing = False
        self._acc = 0.0
        self.frame: SceneFrame | None = None
        self._stop = threading.Event()
        self._build_gui()
        self.show(step0)
        self._thread = None
        if play_thread:  # without it, playback moves only through advance() (tests)
            self._thread = threading.Thread(target=self._play_loop, daemon=True, name="ducct-view-play")
            self._thread.start()

    @property
    def url(self) -> str:
        host = "localhost" if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{host}:{self.port}"

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        gui, run, opts = self.server.gui, self.run, self.opts
        dt = float(np.median(np.diff(run.t))) if run.n_steps > 1 else run.info.dt
        self.dt = dt
        with gui.add_folder("Playback"):
            self.play_button = gui.add_button("Play", icon=None)
            self.time_slider = gui.add_slider("time [s]", min=0.0, max=float(max(run.t[-1], dt)), step=dt,
                                              initial_value=float(run.t[0]))
            self.step_buttons = gui.add_button_group("step", ("◀◀ 10", "◀ 1", "1 ▶", "10 ▶▶"))
            self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1x")
            self.loop = gui.add_checkbox("loop", initial_value=False)
            self.follow = gui.add_checkbox("follow robot", initial_value=self.follow_start)
            self.status_md = gui.add_markdown("")
        self.panel = SidePanel(gui, opts, run.episode, run.info.title, str(run.run_dir))
        self.panel.set_series(risk_plot(run.t, run.p_hat, run.c_t, horizons=run.p_hat_h), run.t, run.p_hat, run.c_t)
        self.uplot = self.panel.uplot
        with gui.add_folder("Horizon"):
            T = max(run.info.T, 1)
            self.horizon = gui.add_slider("horizon step", min=1, max=T, step=1, initial_value=int(opts.horizon))
            self.tube_stride = gui.add_slider("tube ellipse every", min=1, max=max(1, T // 2), step=1,
                                              initial_value=int(opts.tube_stride))
            self.n_sigma = gui.add_slider("ellipse n-sigma", min=1.0, max=3.0, step=0.5, initial_value=opts.n_sigma)
            self.rollout_colour = gui.add_dropdown("rollouts coloured by", ROLLOUT_COLOURINGS,
                                                   initial_value=opts.rollout_colour)
        with gui.add_folder("Layers"):
            self.layer_boxes = {k: gui.add_checkbox(label, initial_value=opts.on(k)) for k, label in LAYERS.items()}

        @self.play_button.on_click
        def _(_event) -> None:
            self.set_playing(not self.playing)

        @self.time_slider.on_update
        def _(_event) -> None:
            s = self.step_at(self.time_slider.value)
            if s != self.step:
                self.show(s)

        @self.step_buttons.on_click
        def _(_event) -> None:
            delta = {"◀◀ 10": -10, "◀ 1": -1, "1 ▶": 1, "10 ▶▶": 10}[self.step_buttons.value]
            self.set_playing(False)
            self.show(self.step + delta)

        def rerender(_event=None) -> None:
            self.opts.read_controls(self.horizon, self.tube_stride, self.n_sigma, self.layer_boxes,
                                    self.nodes.layer_visible)
            self.opts.rollout_colour = str(self.rollout_colour.value)
            self.show(self.step)

        for handle in (self.horizon, self.tube_stride, self.n_sigma, self.rollout_colour, *self.layer_boxes.values()):
            handle.on_update(rerender)

        @self.follow.on_update
        def _(_event) -> None:
            if not self.follow.value:
                pos, look = top_down_camera(run.info)
                for client in self.server.get_clients().values():
                    client.camera.position, client.camera.look_at = pos, look
            self._follow_camera()

    def step_at(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.run.t, t - 0.5 * self.dt), 0, self.run.n_steps - 1))

    def set_playing(self, playing: bool) -> None:
        if playing and self.step >= self.run.n_steps - 1:
            self.show(0)
        self.playing = playing
        self.play_button.label = "Pause" if playing else "Play"

    def _follow_camera(self) -> None:
        if not hasattr(self, "follow") or not self.follow.value or self.frame is None:
            return
        x, y = self.run.robot_pose[self.step, :2]
        pos, look = follow_camera(float(x), float(y))
        for client in self.server.get_clients().values():
            with client.atomic():
                client.camera.position, client.camera.look_at = pos, look

    # ------------------------------------------------------------------ frames
    def show(self, step: int) -> SceneFrame:
        with self._lock:
            step = int(np.clip(step, 0, self.run.n_steps - 1))
            self.step = step
            frame = build_frame(self.run.snapshot(step), self.run.info, self.opts)
            self.nodes.apply(frame)
            self.frame = frame
            t = float(self.run.t[step])
            if abs(self.time_slider.value - t) > 1e-9:
                self.time_slider.value = t
            self.status_md.content = status_markdown(frame.status)
            self.panel.set_time(t)
            self.panel.set_bars(self.opts)
            self._follow_camera()
            return frame

    def advance(self, elapsed_s: float) -> int:
        """Playback: move on by ``elapsed_s`` of wall time at the chosen speed (whole
        steps; the remainder carries over); stops (or loops) at the end. Returns the step."""
        if not self.playing:
            self._acc = 0.0
            return self.step
        self._acc += elapsed_s * float(self.speed.value.rstrip("x"))
        n = int(self._acc / self.dt + 1e-6)
        if n <= 0:
            return self.step
        self._acc -= n * self.dt
        nxt = self.step + n
        if nxt >= self.run.n_steps:
            if self.loop.value:
                nxt = 0
            else:
                self.show(self.run.n_steps - 1)
                self.set_playing(False)
                return self.step
        self.show(nxt)
        return self.step

    def _play_loop(self) -> None:
        last = time.perf_counter()
        while not self._stop.wait(0.03):
            now = time.perf_counter()
            elapsed, last = now - last, now
            self.advance(elapsed)

    def serve_forever(self) -> None:
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        stop_server(self.server)


def screenshot_run(run: RunData, out_png: str | Path, opts: ViewOptions | None = None, t: float = 0.0,
                   follow: bool = False, size: tuple[int, int] = (1400, 900), wait_s: float = 120.0) -> dict:
    """A PNG of the replay page at time ``t`` [s], taken by headless Chromium
    (:func:`viewer.browser.screenshot`) from a server on a free 127.0.0.1 port, once the
    WebGL scene shows the corridor walls (and the pedestrians, when the frame has any)."""
    from viewer.browser import colour_share, screenshot

    app = ReplayApp(run, port=0, host="127.0.0.1", opts=opts, play_thread=False, t_start=t, follow=follow)
    peds = app.frame is not None and app.frame.count("/peds/true") > 0

    def drawn(png: bytes) -> bool:
        return colour_share(png, COLORS["walls"], tol=20) > 1e-4 and (
            not peds or colour_share(png, COLORS["peds"], tol=45) > 1e-5)

    try:
        res = screenshot(app.url, out_png, size, wait_s=wait_s, until=drawn)
    finally:
        app.close()
    res.update(step=app.step, t=float(run.t[app.step]))
    return res


# ============================================================================ export

EXPORT_MAX_FRAMES = 150  # with export_options' geometry: ~20 kB a frame, an export stays under 5 MB


def export_frames(run: RunData, max_frames: int = EXPORT_MAX_FRAMES, stride: int | None = None, t_start: float = 0.0) -> np.ndarray:
    """The step indices an export records: every recorded cycle (or every step without
    a record) from ``t_start`` [s] on, thinned by ``stride`` (default: just enough to stay
    within max_frames), always including the last step."""
    base = run.cycle_step if run.n_cycles else np.arange(run.n_steps)
    base = base[run.t[base] >= t_start - 1e-9]
    if not len(base):
        base = np.array([run.n_steps - 1])
    if stride is None:
        stride = max(1, int(math.ceil(len(base) / max(1, max_frames))))
    steps = base[::stride]
    if steps[-1] != run.n_steps - 1:
        steps = np.append(steps, run.n_steps - 1)
    return steps.astype(int)


def export_html(run: RunData, out_path: str | Path, opts: ViewOptions | None = None,
                max_frames: int = EXPORT_MAX_FRAMES,
                stride: int | None = None, speed: float = 1.0, dark_mode: bool = False, t_start: float = 0.0,
                follow: bool = False) -> dict:
    """Record the replay with viser's scene serializer and write one self-contained HTML.

    The file is viser's own client build (a single HTML page with its JS inlined)
    with the recording injected as ``window.__VISER_EMBED_DATA__`` (base64 of the
    zstd-compressed ``.viser`` payload), which the client plays back with its own
    timeline (play/pause, speed, scrubbing). A scene recording carries no GUI, so the
    side panel (status of the frame shown, risk chart and its cursor, colour bars,
    legend, metrics) is an HTML block added to the page (:func:`viewer.hud.export_panel_html`)
    whose script follows the player's timeline. Options are frozen at export time
    (horizon step, layers). The recording starts at ``t_start`` [s]; it carries no
    camera, so ``follow`` opens the view on the robot at that time (FOLLOW_SPAN_M
    across) rather than moving with it. Returns a summary dict.
    """
    opts = export_options(opts or ViewOptions())
    out_path = Path(out_path)
    steps = export_frames(run, max_frames, stride, t_start)
    server = start_server("127.0.0.1", 0)
    times, statuses = [], []
    try:
        at = tuple(map(float, run.robot_pose[steps[0], :2])) if follow else None
        set_initial_camera(server, run.info, at=at)
        nodes = SceneNodes(server, run.info)
        nodes.layer_visible.update({k: opts.on(k) for k in LAYERS})
        frame = build_frame(run.snapshot(int(steps[0])), run.info, opts)
        nodes.apply(frame)
        serializer = server.get_scene_serializer()
        clock, prev = 0.0, float(run.t[steps[0]])
        times.append(clock)
        statuses.append("\n".join(status_lines(frame.status)))
        for s in steps[1:]:
            t = float(run.t[s])
            serializer.insert_sleep(max(0.0, (t - prev) / speed))
            clock += max(0.0, (t - prev) / speed)
            prev = t
            frame = build_frame(run.snapshot(int(s)), run.info, opts)
            nodes.apply(frame)
            times.append(clock)
            statuses.append("\n".join(status_lines(frame.status)))
        serializer.insert_sleep(0.5)
        html = serializer.as_html(dark_mode=dark_mode)
    finally:
        stop_server(server)
    plot = risk_plot(run.t, run.p_hat, run.c_t, horizons=run.p_hat_h)
    panel = export_panel_html(plot, times, statuses, [float(run.t[s]) for s in steps],
                              [colour_bar_html(b) for b in colour_bars(opts)], legend_html(LEGEND),
                              metrics_html(run.episode), run.info.title, float(run.t[steps[0]]), speed)
    at_body = html.rfind("</body>")
    html = html[:at_body] + panel + html[at_body:] if at_body >= 0 else html + panel
    tmp = out_path.with_name(f".{out_path.name}.tmp")
    tmp.write_text(html, encoding="utf-8")
    tmp.replace(out_path)
    return {"path": str(out_path), "frames": int(len(steps)), "bytes": out_path.stat().st_size,
            "duration_s": float(run.t[steps[-1]] - run.t[steps[0]]) / speed}
