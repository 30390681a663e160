"""Snapshot -> scene arrays: what every node shows in one frame, without viser.

:func:`build_frame` is a pure function of a :class:`~viewer.data.Snapshot`, the static
:class:`~viewer.data.WorldInfo` and the :class:`ViewOptions` (horizon step, layers,
...). It returns a :class:`SceneFrame`: a fixed set of node names, each mapped to
:class:`Lines`, :class:`Points`, :class:`Pose` or :class:`Image` data. The viser layer
(:mod:`viewer.app`) creates one node per name once and only updates them.

Drawing conventions (top-down, map frame, z up): the field and footprint images lie
on the ground plane; ellipses are n-sigma contours (``ViewOptions.n_sigma``) of the
position covariance; rollouts are coloured by log-weight (pale lilac -> deep purple, the
highest-weight rollout darkest), rejected rollouts red; the prediction tubes show an
ellipse every ``tube_stride`` horizon steps, and the selected horizon step
``horizon`` (1..T, i.e. horizon*dt ahead) is highlighted; the occupancy field is
P_joint at that step; the robot footprint is the l_combined square at the UT tube
mean of that step, in the principal frame of the tube covariance as
eq:occ_closed_form evaluates it, its 1-sigma-grown outline, and the erf occupancy
P_occ as a blue heat map.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from viewer import geometry as g
from viewer.data import Snapshot, WorldInfo

LAYERS = {
    "robot": "robot (true pose, trail)",
    "estimate": "estimated pose + covariance",
    "rollouts": "rollouts (rejected red)",
    "nominal": "nominal trajectory",
    "robot_tube": "robot UT tube",
    "footprint": "robot occupancy footprint",
    "pedestrians": "pedestrians (true)",
    "ped_tubes": "pedestrian prediction tubes",
    "field": "joint occupancy P_joint",
    "global_plan": "navigator's global plan",
}

# Pedestrians are drawn as an outline of their body (sim ped_radius 0.25 m), so the
# occupancy field under them stays visible and can be checked against the marker.
PED_RADIUS = 0.25
PED_RING_N = 32

FLOOR_RGB = (238, 238, 232)  # the corridor floor under the heat maps (their alpha is composited over it)

# Draw order, bottom to top: the heat maps lie on the floor and everything drawn as lines
# above them (heights [m], and SceneNodes creates the nodes in this order, so equal-depth
# ties resolve the same way). Overlays added later (a global plan, ...) take a height here.
Z = {"robot_occ": 0.002, "field": 0.004,  # the field above the robot footprint: both opaque cells
     "ped_tubes": 0.030, "robot_tube": 0.034, "rollouts": 0.040,
     "trail": 0.044, "global_plan": 0.046, "nominal": 0.048, "footprint": 0.052, "peds": 0.06, "robot": 0.07,
     "est_cov": 0.08}  # the belief outline above the robot glyph: a few cm of covariance stays visible

@dataclass
class Lines:
    """Segments (N, 2, 3) float32 and colours (N, 2, 3) uint8 or one (3,) colour."""

    points: np.ndarray
    colors: np.ndarray
    thickness: float = 2.0  # screen pixels

    def __len__(self) -> int:
        return int(self.points.shape[0])


@dataclass
class Points:
    """Points (N, 3) float32 with colours (N, 3) uint8; size in metres."""

    points: np.ndarray
    colors: np.ndarray
    size: float = 0.5

    def __len__(self) -> int:
        return int(self.points.shape[0])


@dataclass
class Pose:
    """A planar pose drawn as a marker: x, y, yaw."""

    x: float
    y: float
    yaw: float


@dataclass
class Image:
    """An RGBA image (H, W, 4) on the ground plane covering [x0, x1] x [y0, y1] at height z.

    ``values`` keeps the underlying field (H, W) and ``rgba`` its colours, both with
    row 0 at y0 (viser draws an image's row 0 at its local -y edge).
    """

    rgba: np.ndarray
    x0: float
    x1: float
    y0: float
    y1: float
    z: float
    values: np.ndarray | None = None

    @property
    def centre(self) -> tuple[float, float, float]:
        return (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1), self.z)

    @property
    def size(self) -> tuple[float, float]:
        return (self.x1 - self.x0, self.y1 - self.y0)

    def __len__(self) -> int:
        return int(self.rgba.shape[0] * self.rgba.shape[1])

    def cells(self, background=FLOOR_RGB) -> tuple[np.ndarray, np.ndarray, float]:
        """The visible cells as square points: centres (N, 3) float32, colours (N, 3) uint8
        (alpha composited over ``background``, the corridor floor) and the cell side [m].

        The viewer uploads heat maps this way, not as textures: viser decodes an image
        texture asynchronously and drops a decode that a newer frame overtakes, so during
        playback a texture can stay several frames (1-3 m of pedestrian motion) behind
        the synchronously drawn markers. Point arrays are drawn in the frame they arrive.
        """
        ny, nx = self.rgba.shape[:2]
        j, i = np.nonzero(self.rgba[..., 3] > 0)
        side_x, side_y = (self.x1 - self.x0) / max(nx, 1), (self.y1 - self.y0) / max(ny, 1)
        pts = np.empty((len(i), 3), dtype=np.float32)
        pts[:, 0] = self.x0 + (i + 0.5) * side_x
        pts[:, 1] = self.y0 + (j + 0.5) * side_y
        pts[:, 2] = self.z
        rgba = self.rgba[j, i].astype(np.float32)
        a = rgba[:, 3:4] / 255.0
        rgb = a * rgba[:, :3] + (1.0 - a) * np.asarray(background, np.float32)
        return pts, np.clip(np.rint(rgb), 0, 255).astype(np.uint8), float(max(side_x, side_y))


@dataclass
class ViewOptions:
    """What to draw. horizon: the prediction step 1..T shown by the field, the highlighted
    tube ellipses and the footprint; tube_stride: an ellipse every k-th horizon step;
    field_res: occupancy grid cell [m]; n_sigma: ellipse scale; rollout_colour: "weight" or
    "risk" (:func:`risk_colors`)."""

    horizon: int = 1
    tube_stride: int = 5
    field_res: float = 0.05
    n_sigma: float = 1.0
    ellipse_n: int = 24
    ring_n: int = PED_RING_N  # segments of a pedestrian's body outline
    occ_res: float = 0.025  # the robot footprint's P_occ grid cell [m]
    trail_points: int = 600  # the robot's path so far: at most this many points
    quantum: float = 0.0  # > 0: line and cell coordinates rounded to this [m] (the export: smaller files)
    rollout_colour: str = "weight"  # "weight" (log-weight) or "risk" (the rollout's peak per-step risk, log)
    layers: dict[str, bool] = field(default_factory=lambda: {k: True for k in LAYERS})

    def on(self, layer: str) -> bool:
        return bool(self.layers.get(layer, True))

    def read_controls(self, horizon, tube_stride, n_sigma, layer_boxes: dict, layer_visible: dict) -> None:
        """Take the GUI's horizon / tube-stride / n-sigma sliders and layer checkboxes
        (viser handles with ``.value``) into these options and the nodes' visibility."""
        self.horizon = int(horizon.value)
        self.tube_stride = int(tube_stride.value)
        self.n_sigma = float(n_sigma.value)
        for k, box in layer_boxes.items():
            self.layers[k] = layer_visible[k] = bool(box.value)


# Node name -> (layer, kind). The viser layer creates exactly these nodes.
NODES: dict[str, tuple[str, str]] = {  # in draw order (creation order): heat maps first
    "/field/p_joint": ("field", "image"),
    "/plan/robot_occ": ("footprint", "image"),
    "/robot/trail": ("robot", "lines"),
    "/robot/true": ("robot", "pose"),
    "/estimate/pose": ("estimate", "pose"),
    "/estimate/cov": ("estimate", "lines"),
    "/peds/tubes": ("ped_tubes", "lines"),
    "/peds/tube_h": ("ped_tubes", "lines"),
    "/plan/robot_tube": ("robot_tube", "lines"),
    "/plan/rollouts": ("rollouts", "lines"),
    "/plan/nominal": ("nominal", "lines"),
    "/plan/footprint": ("footprint", "lines"),
    "/peds/true": ("pedestrians", "lines"),
    # overlays (the navigator's global plan, ...) go here, with a LAYERS entry, a Z height,
    # a COLORS entry and a LEGEND row
    "/nav/global_plan": ("global_plan", "lines"),
}

COLORS = {
    "trail": (30, 30, 30), "robot": (20, 20, 20), "estimate": (0, 150, 255), "nominal": (0, 200, 60),
    "robot_tube": (0, 165, 165), "footprint": (0, 70, 200), "footprint_1s": (120, 170, 255),
    "peds": (255, 140, 0), "ped_tube": (255, 170, 60), "ped_tube_h": (200, 60, 0), "walls": (60, 60, 60),
    "global_plan": (150, 60, 200),
}


@dataclass
class SceneFrame:
    """One frame: node name -> data (None: nothing to show), and a status dict."""

    nodes: dict[str, Lines | Points | Pose | Image | None]
    status: dict
    horizon: int

    def count(self, name: str) -> int:
        node = self.nodes.get(name)
        return 0 if node is None or isinstance(node, Pose) else len(node)


RISK_DECADES = (-6.0, 0.0)  # rollout risk colour scale: log10 P from 1e-6 (dark) to 1 (yellow)
WEIGHT_DECADES = 4.0  # rollout weight colour scale: log10(w / w_max) from -4 (pale) to 0 (deep purple)
ROLLOUT_COLOURINGS = ("weight", "risk")
NO_RISK_RGB = (150, 150, 150)


def risk_colors(risk: np.ndarray, rejected: np.ndarray) -> np.ndarray:
    """Rollout colours (R, 3) uint8 by the rollout's peak per-step risk max_t P̂(r, t), (R, T)
    -> log10 on [1e-6, 1] along the navy-grey-yellow ramp ``geometry.RISK_STOPS`` (no red
    in it: red means rejected); rejected red; no risk (NaN): grey."""
    r = np.asarray(risk, dtype=np.float64)
    peak = np.nanmax(np.where(np.isfinite(r), r, -np.inf), axis=1) if r.ndim == 2 and r.shape[1] else np.full(len(r), -np.inf)
    lo, hi = RISK_DECADES
    v = (np.log10(np.clip(peak, 10.0 ** lo, 1.0)) - lo) / (hi - lo)
    col = g._lerp_colors(g.RISK_STOPS, v).round().astype(np.uint8)
    col[~np.isfinite(peak)] = NO_RISK_RGB
    col[np.asarray(rejected, dtype=bool)] = g.REJECTED
    return col


# The glyphs of the scene, for the panel's legend: (colour, label, shape).
LEGEND = [
    (COLORS["robot"], "robot, true pose (trail: path so far)", "box"),
    (COLORS["estimate"], "estimated pose, n-σ covariance", "ring"),
    (COLORS["nominal"], "nominal trajectory", "line"),
    (COLORS["global_plan"], "navigator's global plan (1 Hz)", "line"),
    (COLORS["robot_tube"], "robot UT tube (n-σ ellipses)", "ring"),
    (COLORS["footprint"], "footprint scored at the horizon step", "line"),
    (COLORS["footprint_1s"], "footprint grown by 1 σ", "line"),
    (tuple(int(c) for c in g.REJECTED), "rejected rollout", "line"),
    (COLORS["peds"], "pedestrian, true (body outline)", "ring"),
    (COLORS["ped_tube"], "predicted path and n-σ ellipses", "ring"),
    (COLORS["ped_tube_h"], "prediction at the horizon step", "ring"),
    (COLORS["walls"], "corridor walls", "line"),
    ((40, 160, 40), "goal region (2 m)", "ring"),
]


def _ramp(stops: np.ndarray, n: int = 16) -> tuple:
    return tuple(tuple(int(c) for c in row) for row in g._lerp_colors(stops, np.linspace(0, 1, n)).round())


def _heat_ramp(stops: np.ndarray, alpha_max: float, n: int = 16) -> tuple:
    """On-screen colours of a heat map from 0.01 to 1 (alpha composited over the floor, as drawn)."""
    v = np.linspace(HEAT_FLOOR, 1.0, n)[None, :]
    _, cols, _ = Image(g.field_rgba(v, stops, alpha_max), 0, 1, 0, 1, 0).cells()
    return tuple(tuple(int(c) for c in row) for row in cols)


def _decade_ticks(lo: float, hi: float, step: float = 1.0) -> tuple:
    out = []
    for e in np.arange(lo, hi + 1e-9, step):
        lab = "1" if e == 0 else f"1e{int(e)}"
        out.append(((e - lo) / (hi - lo), lab))
    return tuple(out)


HEAT_FLOOR = 0.0105  # the heat bars start just above field_rgba's 0.01 floor (under it nothing is drawn)
_LIN_TICKS = tuple(((v - HEAT_FLOOR) / (1.0 - HEAT_FLOOR) if v > HEAT_FLOOR else 0.0, lab)
                   for v, lab in ((0.01, "0.01"), (0.25, "0.25"), (0.5, "0.5"), (0.75, "0.75"), (1.0, "1")))


def colour_bars(opts: "ViewOptions") -> list:
    """The colour bars of the ramps the scene uses with these options (a hidden layer's
    ramp is left out), as :class:`viewer.hud.ColourBar`."""
    from viewer.hud import ColourBar

    bars = []
    if opts.on("rollouts"):
        if opts.rollout_colour == "risk":
            bars.append(ColourBar("rollouts_risk", "rollouts: peak risk max_t P̂ (log)", _ramp(g.RISK_STOPS),
                                  _decade_ticks(*RISK_DECADES, 2.0),
                                  ((tuple(int(c) for c in g.REJECTED), "rejected"), (NO_RISK_RGB, "no risk"))))
        else:
            bars.append(ColourBar("rollouts_weight", "rollouts: weight / best weight (log)", _ramp(g.WEIGHT_STOPS),
                                  _decade_ticks(-WEIGHT_DECADES, 0.0),
                                  ((tuple(int(c) for c in g.REJECTED), "rejected"),)))
    if opts.on("field"):
        bars.append(ColourBar("p_joint", "P_joint, pedestrians (clipped density)", _heat_ramp(g.HEAT_STOPS, 0.85),
                              _LIN_TICKS))
    if opts.on("footprint"):
        bars.append(ColourBar("p_occ", "P_occ, robot footprint", _heat_ramp(g.ROBOT_STOPS, 0.55), _LIN_TICKS))
    return bars


def static_walls(info: WorldInfo) -> Lines:
    L, W = info.length, info.width
    c = np.array([[0, 0], [L, 0], [L, W], [0, W]], dtype=np.float64)
    seg = g.closed_polyline_segments(c[None])
    return Lines(g.lift(seg, 0.0), np.array(COLORS["walls"], np.uint8), thickness=4.0)


def _lines(seg2: np.ndarray, z: float, color, thickness: float = 2.0) -> Lines | None:
    if not len(seg2):
        return None
    col = np.asarray(color, dtype=np.uint8)
    return Lines(g.lift(seg2, z), col, thickness)


def build_frame(snap: Snapshot, info: WorldInfo, opts: ViewOptions) -> SceneFrame:
    """The pure scene builder: see the module docstring for what each node shows."""
    nodes: dict[str, Lines | Points | Pose | Image | None] = {name: None for name in NODES}
    cyc = snap.cycle
    T = cyc.T if cyc is not None else info.T
    h = int(np.clip(opts.horizon, 1, max(T, 1)))
    ns, ne = opts.n_sigma, opts.ellipse_n

    # Robot truth and the localization belief.
    if opts.on("robot"):
        nodes["/robot/true"] = Pose(*map(float, snap.robot_pose[:3]))
        trail = np.asarray(snap.trail, dtype=np.float64)
        if len(trail) > opts.trail_points:  # keep the polyline light: every k-th point, always the last
            k = int(np.ceil(len(trail) / opts.trail_points))
            trail = np.concatenate([trail[::k], trail[-1:]])
        nodes["/robot/trail"] = _lines(g.polyline_segments(trail), Z["trail"], COLORS["trail"], 2.0)
    if opts.on("estimate"):
        nodes["/estimate/pose"] = Pose(*map(float, snap.est_pose[:3]))
        poly = g.ellipse_polylines(snap.est_pose[None, :2], np.asarray(snap.est_cov)[None, :2, :2], ns, 48)
        nodes["/estimate/cov"] = _lines(g.closed_polyline_segments(poly), Z["est_cov"], COLORS["estimate"], 2.5)

    # Pedestrians (truth).
    ped = np.asarray(snap.ped_pos, dtype=np.float64).reshape(-1, 2)
    present = np.isfinite(ped).all(axis=1)
    if opts.on("pedestrians") and present.any():
        k = int(present.sum())
        rings = g.ellipse_polylines(ped[present], np.tile(np.eye(2) * PED_RADIUS ** 2, (k, 1, 1)), 1.0, opts.ring_n)
        nodes["/peds/true"] = _lines(g.closed_polyline_segments(rings), Z["peds"], COLORS["peds"], 3.0)

    status = {"step": snap.step, "t": snap.t, "p_hat": snap.p_hat, "c_t": snap.c_t, "min_dist": snap.min_dist,
              "cycle_step": None, "n_rejected": None, "all_rejected": None, "p_exec": None,
              "horizon": h, "horizon_s": h * info.dt, "field_max": None, "n_tubes": 0, "nav_mode": snap.nav_mode}
    if opts.on("global_plan") and snap.global_plan is not None and len(snap.global_plan) > 1:
        nodes["/nav/global_plan"] = _lines(g.polyline_segments(np.asarray(snap.global_plan, dtype=np.float64)),
                                           Z["global_plan"], COLORS["global_plan"], 2.0)

    if cyc is not None:
        status.update(cycle_step=cyc.step, n_rejected=int(np.sum(cyc.rejected)), all_rejected=bool(cyc.all_rejected),
                      p_exec=float(cyc.p_exec))
        _plan_nodes(nodes, cyc, info, opts, h, status)
    if opts.quantum > 0:
        for node in nodes.values():
            if isinstance(node, (Lines, Points)):
                node.points = quantise(node.points, opts.quantum)
    return SceneFrame(nodes, status, h)


def quantise(points: np.ndarray, quantum: float) -> np.ndarray:
    """Coordinates rounded to multiples of ``quantum`` [m] (a power of two keeps them exact
    in float32): the low mantissa bits become zeros, which zstd compresses away."""
    return (np.round(np.asarray(points, dtype=np.float64) / quantum) * quantum).astype(np.float32)


def export_options(opts: ViewOptions) -> ViewOptions:
    """The options of an export: the same view, lighter geometry (16-segment ellipses and
    rings, P_occ on the field's 5 cm grid, at most 200 trail points, coordinates on a
    2^-9 m = 2 mm lattice): about half the bytes per frame."""
    import dataclasses

    return dataclasses.replace(opts, ellipse_n=min(opts.ellipse_n, 16), ring_n=min(opts.ring_n, 16),
                               occ_res=max(opts.occ_res, opts.field_res), trail_points=min(opts.trail_points, 200),
                               quantum=2.0 ** -9, layers=dict(opts.layers))


def _plan_nodes(nodes, cyc, info: WorldInfo, opts: ViewOptions, h: int, status: dict) -> None:
    ns, ne = opts.n_sigma, opts.ellipse_n
    T = cyc.T

    if opts.on("rollouts") and len(cyc.rollouts):
        paths = np.asarray(cyc.rollouts, dtype=np.float64)[..., :2]       # (R, T+1, 2)
        seg = g.batch_polyline_segments(paths)                               # (R*T, 2, 2)
        col = (risk_colors(cyc.risk, cyc.rejected) if opts.rollout_colour == "risk"
               else g.weight_colors(cyc.weights, cyc.rejected))               # (R, 3)
        order = np.argsort(np.nan_to_num(cyc.weights, nan=0.0))              # best drawn last
        seg = seg.reshape(len(paths), -1, 2, 2)[order].reshape(-1, 2, 2)
        colors = np.repeat(col[order], paths.shape[1] - 1, axis=0)
        colors = np.repeat(colors[:, None, :], 2, axis=1)
        ok = np.isfinite(seg).all(axis=(1, 2))
        if ok.any():
            nodes["/plan/rollouts"] = Lines(g.lift(seg[ok], Z["rollouts"]), colors[ok], 1.6)

    if opts.on("nominal"):
        nodes["/plan/nominal"] = _lines(g.polyline_segments(np.asarray(cyc.nominal)[:, :2]), Z["nominal"],
                                        COLORS["nominal"], 4.0)

    tm, tc = np.asarray(cyc.robot_tube_mean, dtype=np.float64), np.asarray(cyc.robot_tube_cov, dtype=np.float64)
    has_tube = tm.size and np.isfinite(tm).all() and np.isfinite(tc).all()
    if opts.on("robot_tube") and has_tube:
        idx = np.arange(0, len(tm), max(1, opts.tube_stride))
        poly = g.ellipse_polylines(tm[idx, :2], tc[idx, :2, :2], ns, ne)
        nodes["/plan/robot_tube"] = _lines(g.closed_polyline_segments(poly), Z["robot_tube"], COLORS["robot_tube"], 1.5)

    if opts.on("footprint"):
        # Footprint at horizon step h: tube mean if there is a tube, else the nominal.
        hi = min(h, len(cyc.nominal) - 1)
        centre = tm[hi, :2] if has_tube else np.asarray(cyc.nominal, dtype=np.float64)[hi, :2]
        cov = tc[hi, :2, :2] if has_tube else np.zeros((2, 2))
        geo = g.collision_geometry(info)  # the region the planner scored (square, circumscribed, disk)
        half = geo.extent
        if np.isfinite(centre).all():
            sig = np.sqrt(np.clip(np.linalg.eigvalsh(0.5 * (cov + cov.T)), 0.0, None))
            sq, grown = g.region_outlines(geo, centre, cov)
            seg = np.concatenate([g.closed_polyline_segments(sq[None]), g.closed_polyline_segments(grown[None])])
            colors = np.concatenate([np.tile(np.array(COLORS["footprint"], np.uint8), (len(sq), 2, 1)),
                                     np.tile(np.array(COLORS["footprint_1s"], np.uint8), (len(grown), 2, 1))])
            nodes["/plan/footprint"] = Lines(g.lift(seg, Z["footprint"]), colors, 2.5)
            ext = half + 4.0 * float(sig.max()) + 0.2
            res = opts.occ_res
            xs, ys = g.grid_centres(centre[0] - ext, centre[0] + ext, centre[1] - ext, centre[1] + ext, res)
            p_occ, _ = g.robot_occupancy(centre, cov, 0.5 * geo.side, xs, ys, geo)
            nodes["/plan/robot_occ"] = Image(g.field_rgba(p_occ, g.ROBOT_STOPS, 0.55), centre[0] - ext,
                                             centre[0] + ext, centre[1] - ext, centre[1] + ext, Z["robot_occ"], p_occ)

    pm, pc = np.asarray(cyc.tube_mean, dtype=np.float64), np.asarray(cyc.tube_cov, dtype=np.float64)
    valid = (np.asarray(cyc.tube_ids) >= 0) & np.isfinite(pm).all(axis=(1, 2)) if pm.ndim == 3 else np.zeros(0, bool)
    status["n_tubes"] = int(valid.sum())
    if pm.ndim != 3 or not valid.any():
        return
    pm, pc = pm[valid], pc[valid]
    if opts.on("ped_tubes"):
        idx = np.arange(max(1, opts.tube_stride) - 1, T, max(1, opts.tube_stride))
        poly = g.ellipse_polylines(pm[:, idx].reshape(-1, 2), pc[:, idx].reshape(-1, 2, 2), ns, ne)
        seg = np.concatenate([g.closed_polyline_segments(poly), g.batch_polyline_segments(pm)])
        nodes["/peds/tubes"] = _lines(seg, Z["ped_tubes"], COLORS["ped_tube"], 1.2)
        poly_h = g.ellipse_polylines(pm[:, h - 1], pc[:, h - 1], ns, ne)
        nodes["/peds/tube_h"] = _lines(g.closed_polyline_segments(poly_h), Z["ped_tubes"] + 0.002,
                                       COLORS["ped_tube_h"], 2.5)
    if opts.on("field"):
        xs, ys = g.grid_centres(0.0, info.length, 0.0, info.width, opts.field_res)
        p = g.joint_occupancy(pm[:, h - 1], pc[:, h - 1], xs, ys, g.collision_geometry(info))
        status["field_max"] = float(p.max())
        nodes["/field/p_joint"] = Image(g.field_rgba(p), 0.0, info.length, 0.0, info.width, Z["field"], p)
