"""Live mode: watch the running episode in the browser (``ducct-run viewer.live=true``).

The viewer is an episode hook (``ducct.interfaces.EpisodeHook``): ``ducct-run`` builds it
from ``viewer._target_`` (``sim.harness.stack.build_live_hook``, no import of this module
in the harness), and the episode loop calls it once per step::

    from viewer.live import make_live_callback
    live = make_live_callback(cfg)          # starts the server, prints the URL
    try:
        run_episode(cfg, out_dir, on_step=live)
    finally:
        live.close()

``live(info)`` takes ``info = {"row": the step's row dict, "episode": the Episode}``
(the Episode's ``last_record`` (CycleRecord), ``last_tube`` (PredictionTube or None),
``world.truth`` and ``world.map`` are read). With no browser connected a step costs
a few list appends and one look at the client list (about 30 us; measured < 0.1 % of
a c3p3 DUCCT cycle), no geometry and no messages. With a browser connected, the scene
is redrawn at most every ``min_interval_s`` of wall time, the panel's risk chart every
``plot_interval_s`` and its matplotlib chart image every ``hud_every``-th of those; the loop
is paced to real time unless the "pace to real time" box is unticked, and it can be
paused and single-stepped from the panel (the hook then blocks, in bounded waits,
until "Resume"/"Step", the last browser leaving, or :meth:`LiveViewer.close`).
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from viewer.app import SceneNodes, SidePanel, follow_camera, set_initial_camera, start_server, status_markdown, stop_server
from sim.harness.runfolder import cycle_arrays
from viewer.data import CycleData, Snapshot, WorldInfo, world_info_from_config
from viewer.app import risk_uplot_data
from viewer.hud import risk_plot
from viewer.scene import LAYERS, ROLLOUT_COLOURINGS, SceneFrame, ViewOptions, build_frame


def cycle_from_record(record, tube, n_rollouts: int, step: int, T: int) -> CycleData:
    """A live CycleRecord (+ PredictionTube) -> CycleData: the arrays record.npz would keep
    for this cycle (``runfolder.cycle_arrays``: the same rollout striding and float16
    rounding as the replay), the tube's pedestrians in its own order."""
    a = cycle_arrays(record, tube, n_rollouts, T)
    names = list(record.critic_costs)
    return CycleData(
        step=step,
        rollouts=a["rollouts"].astype(np.float32), weights=a["weights"], rejected=a["rejected"].astype(bool),
        risk=a["risk"], nominal=a["nominal"], robot_tube_mean=a["robot_tube_mean"], robot_tube_cov=a["robot_tube_cov"],
        tube_ids=a["tube_ids"], tube_mean=a["tube_mean"], tube_cov=a["tube_cov"],
        p_exec=float(a["p_exec"]), all_rejected=bool(a["all_rejected"]),
        critic_costs={n: a["critic_costs"][j].astype(float) for j, n in enumerate(names)},
    )


def snapshot_from_episode(episode, row: dict, trail: np.ndarray, step: int, n_rollouts: int = 48,
                          T: int = 40) -> Snapshot:
    """The live episode's current state as a :class:`Snapshot` (truth after the step, the
    belief and the cycle record of the step just taken)."""
    truth = episode.world.truth
    est = np.array([row["x_est"], row["y_est"], row["yaw_est"]], dtype=float)
    cov = np.array([[row["cov_xx"], row["cov_xy"], row.get("cov_xyaw", 0.0)],
                    [row["cov_xy"], row["cov_yy"], row.get("cov_yyaw", 0.0)],
                    [row.get("cov_xyaw", 0.0), row.get("cov_yyaw", 0.0), row.get("cov_yawyaw", 0.0)]], dtype=float)
    record = getattr(episode, "last_record", None)
    cycle = None
    if record is not None:
        # the record's own horizon (its plan has T + 1 states), not the viewer's guess from the config
        T = int(record.nominal.shape[0]) - 1 if getattr(record, "nominal", None) is not None else T
        cycle = cycle_from_record(record, getattr(episode, "last_tube", None), n_rollouts, step, T)
    ped = np.asarray(truth.ped_pos, dtype=float).reshape(-1, 2)
    return Snapshot(step=step, t=float(row["t"]), robot_pose=np.asarray(truth.robot_pose, dtype=float)[:3],
                    est_pose=est, est_cov=cov, ped_pos=ped, trail=trail, cycle=cycle,
                    p_hat=float(row.get("p_hat", math.nan)), c_t=bool(row.get("c_t", False)),
                    min_dist=float(row.get("min_dist", math.inf)),
                    global_plan=getattr(getattr(episode, "navigator", None), "path", None),
                    nav_mode=str(row.get("nav_mode", "")))


class LiveViewer:
    """A viser server fed by the episode loop; call it with each step's info dict."""

    def __init__(self, info: WorldInfo | None = None, port: int = 8080, host: str = "127.0.0.1",
                 n_rollouts: int = 48, min_interval_s: float = 0.1, plot_interval_s: float = 1.0,
                 hud_every: int = 5,
                 pace: bool = True, announce: bool = True):
        self.info = info or WorldInfo()
        self.n_rollouts = int(n_rollouts)
        self.min_interval_s = float(min_interval_s)
        self.plot_interval_s = float(plot_interval_s)
        self.hud_every = max(1, int(hud_every))  # the matplotlib chart image: every k-th panel plot update
        self._n_plots = 0
        self.requested_port = port
        self.server = start_server(host, port, "DUCCT live")
        self.port = self.server.get_port()
        self.host = host
        self.opts = ViewOptions()
        self._lock = threading.RLock()
        self._resume = threading.Event()
        self._resume.set()
        self._step_once = False
        self._trail: list[tuple[float, float]] = []
        self._t: list[float] = []
        self._p: list[float] = []
        self._c: list[bool] = []
        self._p_h: dict[int, list[float]] = {}
        self._n = 0
        self._last_draw = -math.inf
        self._last_plot = -math.inf
        self._pace_origin: tuple[float, float] | None = None  # (wall, sim) when pacing started
        self._snap: Snapshot | None = None
        self.frame: SceneFrame | None = None
        self._initialised = False
        self.draws = 0
        self._closed = False
        self.clock, self.sleep = time.perf_counter, time.sleep  # injectable for tests
        self._build(self.info)
        self._build_gui(pace)

        @self.server.on_client_connect
        def _(client) -> None:
            self._last_draw = -math.inf
            self._last_plot = -math.inf
            self._n_plots = 0
            self._pace_origin = None

        @self.server.on_client_disconnect
        def _(client) -> None:
            if not self.server.get_clients():
                self._resume.set()  # never leave the episode paused with nobody watching

        if announce:
            note = f" (port {port} was busy)" if self.port != port else ""
            print(f"ducct live viewer: {self.url}{note}", flush=True)

    @property
    def url(self) -> str:
        host = "localhost" if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{host}:{self.port}"

    def _build(self, info: WorldInfo) -> None:
        set_initial_camera(self.server, info)
        self.nodes = SceneNodes(self.server, info)

    def _build_gui(self, pace: bool) -> None:
        gui = self.server.gui
        with gui.add_folder("Live"):
            self.pause_button = gui.add_button("Pause")
            self.step_button = gui.add_button("Step (when paused)")
            self.pace = gui.add_checkbox("pace to real time", initial_value=pace)
            self.follow = gui.add_checkbox("follow robot", initial_value=False)
            self.status_md = gui.add_markdown("waiting for the first step…")
        with gui.add_folder("Horizon"):
            T = max(self.info.T, 1)
            self.horizon = gui.add_slider("horizon step", min=1, max=T, step=1, initial_value=1)
            self.tube_stride = gui.add_slider("tube ellipse every", min=1, max=max(1, T // 2), step=1, initial_value=5)
            self.n_sigma = gui.add_slider("ellipse n-sigma", min=1.0, max=3.0, step=0.5, initial_value=1.0)
            self.rollout_colour = gui.add_dropdown("rollouts coloured by", ROLLOUT_COLOURINGS, initial_value="weight")
        with gui.add_folder("Layers"):
            self.layer_boxes = {k: gui.add_checkbox(label, initial_value=True) for k, label in LAYERS.items()}
        self.panel = SidePanel(gui, self.opts)  # risk chart, colour bars, legend
        self.uplot = self.panel.uplot

        @self.pause_button.on_click
        def _(_event) -> None:
            if self._resume.is_set():
                self._resume.clear()
                self.pause_button.label = "Resume"
            else:
                self._pace_origin = None
                self._resume.set()
                self.pause_button.label = "Pause"

        @self.step_button.on_click
        def _(_event) -> None:
            if not self._resume.is_set():
                self._step_once = True
                self._resume.set()

        def rerender(_event=None) -> None:
            self.opts.read_controls(self.horizon, self.tube_stride, self.n_sigma, self.layer_boxes,
                                    self.nodes.layer_visible)
            self.opts.rollout_colour = str(self.rollout_colour.value)
            self._draw()

        for handle in (self.horizon, self.tube_stride, self.n_sigma, self.rollout_colour, *self.layer_boxes.values()):
            handle.on_update(rerender)

    def _init_from_episode(self, episode) -> None:
        """Take the corridor, footprint and horizon from the episode itself on the first step."""
        self._initialised = True
        info = WorldInfo(**vars(self.info))
        cmap = getattr(getattr(episode, "world", None), "map", None)
        if cmap is not None and hasattr(cmap, "length"):
            info.length, info.width = float(cmap.length), float(cmap.width)
        lc = getattr(episode, "l_combined", None)
        if isinstance(lc, (int, float)):
            info.l_combined = float(lc)
        cfg = getattr(episode, "cfg", None)
        if cfg is not None:
            from_cfg = world_info_from_config(cfg)
            info.dt, info.T, info.title = from_cfg.dt, from_cfg.T, from_cfg.title
        goal = getattr(episode, "goal", None)
        if goal is not None:
            info.goal = (float(goal[0]), float(goal[1]))
        if (info.length, info.width, info.goal) != (self.info.length, self.info.width, self.info.goal):
            self.server.scene.reset()
            self._build(info)
        self.info = info
        self.nodes.info = info
        self.horizon.max = max(info.T, 1)

    # ------------------------------------------------------------------ the hook
    def __call__(self, info: dict) -> None:
        self.on_step(info)

    def on_step(self, info: dict) -> None:
        """The episode's per-step hook: cheap unless a browser is connected."""
        row = info["row"]
        episode = info.get("episode")
        self._trail.append((float(row["x"]), float(row["y"])))
        self._t.append(float(row["t"]))
        self._p.append(float(row.get("p_hat", math.nan)))
        self._c.append(bool(row.get("c_t", False)))
        for key in row:  # per-horizon executed risk p_hat_h{h}, for the risk plot
            if key.startswith("p_hat_h") and key[7:].isdigit():
                self._p_h.setdefault(int(key[7:]), []).append(float(row[key]))
        step = self._n
        self._n += 1
        if not self.server.get_clients():
            return
        if episode is not None and not self._initialised:
            self._init_from_episode(episode)
        now = self.clock()
        if now - self._last_draw >= self.min_interval_s or self._step_once or not self._resume.is_set():
            if episode is not None:
                self._snap = snapshot_from_episode(episode, row, np.asarray(self._trail), step, self.n_rollouts,
                                                   self.info.T)
            self._draw()
            self._last_draw = self.clock()
        if now - self._last_plot >= self.plot_interval_s:
            self._update_plots()
            self._last_plot = self.clock()
        if self.pace.value:
            sim_t = float(row["t"]) + self.info.dt
            if self._pace_origin is None:
                self._pace_origin = (self.clock(), sim_t)
            wall0, sim0 = self._pace_origin
            ahead = (sim_t - sim0) - (self.clock() - wall0)
            if ahead > 0:
                self.sleep(min(ahead, 1.0))
        else:
            self._pace_origin = None
        if self._step_once:  # the single step granted by "Step" was this one: pause again
            self._step_once = False
            self._resume.clear()
        if not self._resume.is_set():
            self._wait_while_paused()

    def _wait_while_paused(self) -> None:
        """Show exactly this step, then block the episode loop until "Resume" or "Step",
        the last browser disconnects, or :meth:`close` (always in bounded waits)."""
        self._draw()
        while not self._resume.wait(0.2):
            if self._closed or not self.server.get_clients():
                self._resume.set()
        self._pace_origin = None

    def _draw(self) -> None:
        with self._lock:
            if self._snap is None:
                return
            frame = build_frame(self._snap, self.info, self.opts)
            self.nodes.apply(frame)
            self.frame = frame
            self.draws += 1
            paused = "" if self._resume.is_set() else "  \n**paused**"
            self.status_md.content = status_markdown(frame.status) + paused
            self.panel.set_time(frame.status["t"])
            self.panel.set_bars(self.opts)
            if self.follow.value:
                pos, look = follow_camera(*map(float, self._snap.robot_pose[:2]))
                for client in self.server.get_clients().values():
                    client.camera.position, client.camera.look_at = pos, look

    def _update_plots(self) -> None:
        """The panel's uPlot chart every time (cheap); the matplotlib chart image (0.1-0.5 s
        to render) only every ``hud_every``-th time, so a watched loop keeps up with real time."""
        if len(self._t) < 2:
            return
        t, p, c = np.asarray(self._t), np.asarray(self._p), np.asarray(self._c)
        if self._n_plots % self.hud_every == 0:
            t_end = max(float(t[-1]) + self.hud_every * self.plot_interval_s, 10.0)
            horizons = {h: np.asarray(v) for h, v in self._p_h.items() if len(v) == len(t)}
            self.panel.set_series(risk_plot(t, p, c, t_end=t_end, title=self.info.title, horizons=horizons), t, p, c)
        else:
            self.panel.uplot.data = risk_uplot_data(t, p, c)
        self._n_plots += 1

    def finish(self, keep_serving: bool = False, wait=None) -> None:
        """After the episode: the final plots; with ``keep_serving`` the page stays up (the
        last frame, pause/step inert) until Ctrl-C (or ``wait()`` returns, for tests); then close."""
        try:
            if self._n:
                self._update_plots()
            if keep_serving:
                print(f"ducct live viewer: episode over, still serving {self.url}   Ctrl-C to stop", flush=True)
                try:
                    (wait or _sleep_forever)()
                except KeyboardInterrupt:
                    pass
        finally:
            self.close()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._resume.set()
        stop_server(self.server)


def _sleep_forever() -> None:
    while True:
        time.sleep(3600)


def make_live_callback(cfg) -> LiveViewer:
    """The ``on_step`` callback for ``run_episode`` from a Config (``cfg.viewer.port``,
    ``cfg.log.n_rollouts``; corridor size and footprint from the config, refined from
    the episode on the first step). Call ``.finish(cfg.viewer.keep_serving)`` after the episode."""
    viewer_cfg = getattr(cfg, "viewer", None)
    port = int(getattr(viewer_cfg, "port", 8080) or 8080)
    host = str(getattr(viewer_cfg, "host", "127.0.0.1") or "127.0.0.1")
    n_roll = int(getattr(getattr(cfg, "log", None), "n_rollouts", 48) or 48)
    return LiveViewer(world_info_from_config(cfg), port=port, host=host, n_rollouts=n_roll)
