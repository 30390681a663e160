"""Geometry for the viewer: ellipses, occupancy fields, colours.

Nothing here imports viser; every function is a plain array transform so the scene
can be checked without a browser. 2-D points are (x, y) in the map frame. The
occupancy fields and the collision region are the planner's own
(``ducct.planning.risk.CollisionGeometry`` of the run's ``controller.risk``): the viewer
draws what was scored and owns no planning logic.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ducct.planning.risk.geometry import CollisionGeometry

# --------------------------------------------------------------------------- ellipses

_CIRCLES: dict[int, np.ndarray] = {}


def _unit_circle(n: int) -> np.ndarray:
    if n not in _CIRCLES:
        a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
        _CIRCLES[n] = np.stack([np.cos(a), np.sin(a)], axis=1)
    return _CIRCLES[n]


def sqrt_psd(cov: np.ndarray) -> np.ndarray:
    """Symmetric square roots of (..., 2, 2) covariances (negative eigenvalues -> 0)."""
    cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    lam, vec = np.linalg.eigh(cov)
    lam = np.sqrt(np.clip(lam, 0.0, None))
    return (vec * lam[..., None, :]) @ np.swapaxes(vec, -1, -2)


def ellipse_polylines(means: np.ndarray, covs: np.ndarray, n_sigma: float = 1.0, n: int = 24) -> np.ndarray:
    """n-sigma ellipses {mu + n_sigma * Sigma^(1/2) u : |u| = 1}: (M, 2), (M, 2, 2) -> (M', n, 2).

    Rows with a non-finite mean or covariance are dropped (M' <= M).
    """
    means = np.asarray(means, dtype=np.float64).reshape(-1, 2)
    covs = np.asarray(covs, dtype=np.float64).reshape(-1, 2, 2)
    ok = np.isfinite(means).all(axis=1) & np.isfinite(covs).all(axis=(1, 2))
    means, covs = means[ok], covs[ok]
    if not len(means):
        return np.zeros((0, n, 2))
    root = sqrt_psd(covs)
    return means[:, None, :] + n_sigma * np.einsum("mij,nj->mni", root, _unit_circle(n))


def closed_polyline_segments(polys: np.ndarray) -> np.ndarray:
    """(M, n, 2) closed polylines -> (M*n, 2, 2) segments."""
    if not len(polys):
        return np.zeros((0, 2, 2))
    return np.stack([polys, np.roll(polys, -1, axis=1)], axis=2).reshape(-1, 2, 2)


def polyline_segments(pts: np.ndarray) -> np.ndarray:
    """(n, 2) open polyline -> (n-1, 2, 2) segments (non-finite points break the line)."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 2:
        return np.zeros((0, 2, 2))
    seg = np.stack([pts[:-1], pts[1:]], axis=1)
    return seg[np.isfinite(seg).all(axis=(1, 2))]


def batch_polyline_segments(paths: np.ndarray) -> np.ndarray:
    """(R, n, 2) open polylines -> (R*(n-1), 2, 2) segments, path-major order."""
    paths = np.asarray(paths, dtype=np.float64)
    if paths.ndim != 3 or paths.shape[1] < 2:
        return np.zeros((0, 2, 2))
    return np.stack([paths[:, :-1], paths[:, 1:]], axis=2).reshape(-1, 2, 2)


def lift(seg2: np.ndarray, z: float) -> np.ndarray:
    """(N, 2, 2) -> (N, 2, 3) at height z, float32."""
    seg2 = np.asarray(seg2, dtype=np.float32)
    out = np.empty(seg2.shape[:-1] + (3,), dtype=np.float32)
    out[..., :2] = seg2
    out[..., 2] = z
    return out


def rect_outline(center: np.ndarray, half: np.ndarray, rot: np.ndarray | None = None) -> np.ndarray:
    """Rectangle |xi_i| <= half_i in a frame rotated by rot (2x2, columns = axes): (4, 2)."""
    hx, hy = float(half[0]), float(half[1])
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    if rot is not None:
        corners = corners @ np.asarray(rot).T
    return np.asarray(center, dtype=np.float64)[:2] + corners


# --------------------------------------------------------------------------- fields

def grid_centres(x0: float, x1: float, y0: float, y1: float, res: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres of a grid covering [x0, x1] x [y0, y1] with cells of about ``res``."""
    nx = max(1, int(round((x1 - x0) / res)))
    ny = max(1, int(round((y1 - y0) / res)))
    xs = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
    ys = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
    return xs, ys


def gaussian_density(mean: np.ndarray, cov: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """2-D normal density N(x; mean, cov) on the grid (ny, nx); a tiny floor on cov."""
    cov = 0.5 * (np.asarray(cov, dtype=np.float64) + np.asarray(cov, dtype=np.float64).T) + 1e-9 * np.eye(2)
    inv = np.linalg.inv(cov)
    det = max(float(np.linalg.det(cov)), 1e-300)
    dx = xs[None, :] - mean[0]
    dy = ys[:, None] - mean[1]
    q = inv[0, 0] * dx * dx + 2.0 * inv[0, 1] * dx * dy + inv[1, 1] * dy * dy
    return np.exp(-0.5 * q) / (2.0 * np.pi * math.sqrt(det))


def collision_geometry(info=None) -> CollisionGeometry:
    """The planner's collision geometry for a run: ``CollisionGeometry.from_config`` of
    the run's ``controller.risk`` (``info.risk``, a mapping), else the default square of
    side ``info.l_combined`` (0.8 m)."""
    risk = getattr(info, "risk", None)
    if risk is not None:
        try:
            return CollisionGeometry.from_config(dict(risk.items()) if hasattr(risk, "items") else risk)
        except (ValueError, TypeError):  # a config from another version: fall back to the square
            pass
    l = float(getattr(info, "l_combined", 0.8))
    return CollisionGeometry("square", l, l)


FIELD_TOL = 1e-7  # a pedestrian's density below this is left out of the field (it is drawn from 0.01 up)


def _window(mean: np.ndarray, cov: np.ndarray, xs: np.ndarray, ys: np.ndarray, tol: float) -> tuple[slice, slice]:
    """Grid index ranges (columns, rows) outside which N(x; mean, cov) < tol: the
    Mahalanobis radius q with exp(-q^2/2) / (2 pi sqrt|cov|) = tol, times the largest sigma."""
    lam = np.linalg.eigvalsh(0.5 * (cov + cov.T)) + 1e-9
    q2 = max(0.0, 2.0 * math.log(1.0 / (tol * 2.0 * math.pi * math.sqrt(float(np.prod(lam))))))
    r = math.sqrt(q2 * float(lam.max()))
    i0, i1 = np.searchsorted(xs, mean[0] - r), np.searchsorted(xs, mean[0] + r, side="right")
    j0, j1 = np.searchsorted(ys, mean[1] - r), np.searchsorted(ys, mean[1] + r, side="right")
    return slice(int(i0), int(i1)), slice(int(j0), int(j1))


def joint_occupancy(means: np.ndarray, covs: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                    geometry: CollisionGeometry | None = None, tol: float = FIELD_TOL) -> np.ndarray:
    """P_joint (eq:joint_occ) on the grid (ny, nx), as the planner scores it:
    ``geometry.joint_field`` (clipped densities unless the run's risk.clip_density is
    false), float64. means (P, 2), covs (P, 2, 2) of one horizon step; non-finite rows
    (absent pedestrians) are skipped.

    The field is evaluated only in each pedestrian's window (:func:`_window`, where its
    density is at least ``tol``; every pedestrian enters each window, so overlaps agree)
    and is 0 elsewhere: the cells a 40 x 6 m corridor has are ~10x those near the
    pedestrians, and the viewer draws only cells above 0.01."""
    geometry = geometry or collision_geometry()
    means = np.asarray(means, dtype=np.float64).reshape(-1, 2)
    covs = np.asarray(covs, dtype=np.float64).reshape(-1, 2, 2)
    ok = np.isfinite(means).all(axis=1) & np.isfinite(covs).all(axis=(1, 2))
    xs, ys = np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64)
    out = np.zeros((len(ys), len(xs)))
    if len(xs) == 0 or len(ys) == 0 or not ok.any():
        return out
    means, covs = means[ok], covs[ok]
    wins = [_window(m, c, xs, ys, tol) for m, c in zip(means, covs)]
    if sum((w[0].stop - w[0].start) * (w[1].stop - w[1].start) for w in wins) >= 0.5 * out.size:
        wins = [(slice(0, len(xs)), slice(0, len(ys)))]
    for cols, rows in wins:
        if cols.stop <= cols.start or rows.stop <= rows.start:
            continue
        # the pedestrians whose own window meets this one (the others' densities are < tol here)
        near = [j for j, (c2, r2) in enumerate(wins if len(wins) == len(means) else [(cols, rows)] * len(means))
                if c2.start < cols.stop and cols.start < c2.stop and r2.start < rows.stop and rows.start < r2.stop]
        out[rows, cols] = geometry.joint_field(torch.as_tensor(means[near]), torch.as_tensor(covs[near]),
                                               torch.as_tensor(xs[cols]), torch.as_tensor(ys[rows])).numpy()
    return out


def robot_occupancy(mean: np.ndarray, cov: np.ndarray, half_side: float, xs: np.ndarray,
                    ys: np.ndarray, geometry: CollisionGeometry | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The planner's robot kernel on the grid: P_occ (ny, nx) and the region's axes R (2, 2)
    (columns). ``geometry`` None: the square of side 2 half_side (eq:occ_closed_form,
    axes = Sigma_p's principal frame, a zero covariance gives the box indicator); a disk
    geometry gives 1[|x - mean| <= r] (DRA's deterministic robot)."""
    geometry = geometry or CollisionGeometry("square", 2.0 * float(half_side), 2.0 * float(half_side))
    cov = 0.5 * (np.asarray(cov, dtype=np.float64) + np.asarray(cov, dtype=np.float64).T)
    if not np.isfinite(cov).all():
        cov = np.zeros((2, 2))
    X, Y = np.meshgrid(np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64), indexing="xy")
    d = torch.as_tensor(np.stack((X - mean[0], Y - mean[1]), axis=-1))
    cov_t = torch.as_tensor(cov)
    _, c, s = geometry.kernel_frame(cov_t)
    rot = np.array([[float(c), -float(s)], [float(s), float(c)]])
    return geometry.occupancy(d, cov_t).numpy(), rot


def region_outlines(geometry: CollisionGeometry, centre: np.ndarray, cov: np.ndarray, n: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """The region the planner scored around centre (2,), and the same grown by 1 sigma of
    the robot belief along the region's axes (square) or by the largest sigma (disk):
    two closed polygons (m, 2)."""
    centre = np.asarray(centre, dtype=np.float64)[:2]
    cov = np.nan_to_num(0.5 * (np.asarray(cov, dtype=np.float64) + np.asarray(cov, dtype=np.float64).T))
    cov_t = torch.as_tensor(cov)
    lam, c, s = geometry.kernel_frame(cov_t)
    sig = lam.clamp(min=0.0).sqrt().numpy()
    outline = geometry.outline(torch.as_tensor(centre), cov_t, n).numpy()
    if geometry.region == "disk":
        grown = centre + (outline - centre) * (1.0 + float(sig.max()) / geometry.radius)
    else:
        rot = np.array([[float(c), -float(s)], [float(s), float(c)]])
        grown = rect_outline(centre, (geometry.half + sig[0], geometry.half + sig[1]), rot)
    return outline, grown


# --------------------------------------------------------------------------- colours

def _lerp_colors(stops: np.ndarray, v: np.ndarray) -> np.ndarray:
    v = np.clip(np.asarray(v, dtype=np.float64), 0.0, 1.0) * (len(stops) - 1)
    i = np.minimum(v.astype(int), len(stops) - 2)
    f = (v - i)[..., None]
    return stops[i] * (1.0 - f) + stops[i + 1] * f


# "inferno"-like stops (dark purple -> red -> yellow); alpha is set separately.
HEAT_STOPS = np.array([[40, 11, 84], [120, 28, 109], [188, 55, 84], [237, 105, 37], [251, 180, 26],
                       [252, 255, 164]], dtype=np.float64)
ROBOT_STOPS = np.array([[20, 60, 160], [40, 120, 220], [90, 190, 255], [190, 240, 255]], dtype=np.float64)
# Rollout weights: pale grey-lilac (negligible) -> deep purple (the best); far from the
# red of rejected rollouts, the green nominal, the teal robot tube and the orange pedestrians.
WEIGHT_STOPS = np.array([[200, 200, 212], [160, 140, 210], [115, 70, 190], [75, 0, 130]], dtype=np.float64)
REJECTED = np.array([230, 30, 30], dtype=np.uint8)
# Rollout peak risk: "cividis" stops (navy -> grey -> yellow): no red (rejected) and no
# green (the nominal) in it, and unlike the field's ramp, so rollouts read apart from it.
RISK_STOPS = np.array([[0, 34, 78], [53, 69, 108], [102, 105, 112], [148, 142, 119], [200, 184, 102],
                       [254, 232, 56]], dtype=np.float64)


LUT_LEVELS = 1024  # field colours are looked up, not interpolated per cell (a 5 cm field is 96k cells)


def _rgba_lut(stops: np.ndarray, alpha_max: float, floor: float) -> np.ndarray:
    key = (stops.tobytes(), alpha_max, floor)
    if key not in _LUTS:
        v = np.linspace(0.0, 1.0, LUT_LEVELS)
        rgb = _lerp_colors(stops, v)
        alpha = np.where(v < floor, 0.0, alpha_max * np.clip(0.25 + 0.75 * np.sqrt(v), 0, 1))
        _LUTS[key] = np.concatenate([rgb, 255.0 * alpha[:, None]], axis=-1).round().astype(np.uint8)
    return _LUTS[key]


_LUTS: dict = {}


def field_rgba(p: np.ndarray, stops: np.ndarray = HEAT_STOPS, alpha_max: float = 0.85,
               floor: float = 0.01) -> np.ndarray:
    """A [0, 1] field (ny, nx) with row 0 at the lowest y -> RGBA image (ny, nx, 4) uint8,
    rows kept in that order: viser lays an image's row 0 along its local -y edge (image
    axes follow the OpenCV convention, +y down), so a ground-plane image at identity
    rotation shows row 0 at the lowest y. Colour on the ``stops`` ramp, opacity growing
    with sqrt(p) up to ``alpha_max``; transparent below ``floor`` (quantised to
    :data:`LUT_LEVELS` levels)."""
    p = np.clip(np.nan_to_num(np.asarray(p, dtype=np.float64), nan=0.0), 0.0, 1.0)
    idx = np.ceil(p * (LUT_LEVELS - 1)).astype(np.intp)  # ceil: anything above 0 leaves level 0
    idx[p < floor] = 0
    lut = _rgba_lut(np.asarray(stops, dtype=np.float64), float(alpha_max), float(floor))
    return np.ascontiguousarray(lut[idx])


def weight_colors(weights: np.ndarray, rejected: np.ndarray) -> np.ndarray:
    """Rollout colours (R, 3) uint8: weight / max weight on a pale-lilac -> deep-purple ramp; rejected red."""
    w = np.nan_to_num(np.asarray(weights, dtype=np.float64), nan=0.0)
    top = w.max() if len(w) and w.max() > 0 else 1.0
    # weights span orders of magnitude: colour by log-weight over 4 decades.
    v = np.clip(1.0 + np.log10(np.maximum(w / top, 1e-12)) / 4.0, 0.0, 1.0)
    col = _lerp_colors(WEIGHT_STOPS, v).round().astype(np.uint8)
    col[np.asarray(rejected, dtype=bool)] = REJECTED
    return col


def quat_z(yaw: float) -> tuple[float, float, float, float]:
    """wxyz quaternion of a rotation by ``yaw`` about +z."""
    return (math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0))
