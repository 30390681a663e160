"""Likelihood-field laser model (Probabilistic Robotics Sec. 6.4, Nav2 AMCL).

The distance from a beam end point to the nearest wall is read from a grid
precomputed once from the CorridorMap segments (exact point-to-segment distances at
the cell centres, capped at ``max_dist`` like Nav2's ``laser_likelihood_max_dist``);
end points outside the grid get ``max_dist``. Per particle Nav2 scores

    p = 1 + sum_beams pz^3,   pz = z_hit exp(-d^2 / (2 sigma_hit^2)) + z_rand / range_max,

skipping max-range and invalid readings, and multiplies the particle weight by p.
(The cube-sum is Nav2's ad-hoc combination, not a product of beam likelihoods; it
keeps the filter from collapsing on a few beams.)
"""

from __future__ import annotations

import numpy as np

from ducct.messages import CorridorMap


def point_segment_distance(px: np.ndarray, py: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Distance of points (...) to the nearest of segments (W, 4); returns (...)."""
    px = np.asarray(px, dtype=float)[..., None]
    py = np.asarray(py, dtype=float)[..., None]
    x0, y0, x1, y1 = (seg[:, i] for i in range(4))
    dx, dy = x1 - x0, y1 - y0
    L2 = np.maximum(dx * dx + dy * dy, 1e-18)
    t = np.clip(((px - x0) * dx + (py - y0) * dy) / L2, 0.0, 1.0)
    ex, ey = px - (x0 + t * dx), py - (y0 + t * dy)
    return np.sqrt(ex * ex + ey * ey).min(axis=-1)


class LikelihoodField:
    """Precomputed distance-to-wall grid with nearest-cell lookup."""

    def __init__(
        self,
        corridor: CorridorMap,
        resolution: float = 0.025,
        max_dist: float = 2.0,
        margin: float = 1.0,
    ) -> None:
        walls = np.asarray(corridor.walls, dtype=float)
        self.res = float(resolution)
        self.max_dist = float(max_dist)
        self.x0 = float(min(walls[:, 0].min(), walls[:, 2].min()) - margin)
        self.y0 = float(min(walls[:, 1].min(), walls[:, 3].min()) - margin)
        x1 = float(max(walls[:, 0].max(), walls[:, 2].max()) + margin)
        y1 = float(max(walls[:, 1].max(), walls[:, 3].max()) + margin)
        self.nx = int(np.ceil((x1 - self.x0) / self.res)) + 1
        self.ny = int(np.ceil((y1 - self.y0) / self.res)) + 1
        cx = self.x0 + self.res * np.arange(self.nx)
        cy = self.y0 + self.res * np.arange(self.ny)
        grid = np.empty((self.nx, self.ny), dtype=np.float32)
        for i in range(0, self.nx, 256):  # chunked to bound memory
            gx, gy = np.meshgrid(cx[i : i + 256], cy, indexing="ij")
            grid[i : i + 256] = point_segment_distance(gx, gy, walls)
        np.minimum(grid, self.max_dist, out=grid)
        # one extra cell holding max_dist for out-of-grid lookups
        self._flat = np.append(grid.ravel(), np.float32(self.max_dist))
        self._out = self._flat.size - 1

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance to the nearest wall at points x, y (any equal shapes), capped."""
        ix = np.rint((x - self.x0) * (1.0 / self.res)).astype(np.int64)
        iy = np.rint((y - self.y0) * (1.0 / self.res)).astype(np.int64)
        inside = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        flat = np.where(inside, ix * self.ny + iy, self._out)
        return self._flat[flat]


_FIELDS: dict = {}


def cached_field(corridor: CorridorMap, resolution: float = 0.025, max_dist: float = 2.0) -> LikelihoodField:
    """A LikelihoodField shared by every localizer of the same map (the grid is read-only;
    building it costs ~0.3 s for the 40 x 6 m corridor)."""
    walls = np.ascontiguousarray(np.asarray(corridor.walls, dtype=float))
    key = (walls.tobytes(), walls.shape, float(resolution), float(max_dist))
    if key not in _FIELDS:
        if len(_FIELDS) >= 8:
            _FIELDS.clear()
        _FIELDS[key] = LikelihoodField(corridor, resolution, max_dist)
    return _FIELDS[key]


def beam_subset(n_beams: int, max_beams: int) -> np.ndarray:
    """Nav2's beam subsampling: every ``step``-th beam, step = (n - 1) // (max_beams - 1)."""
    if n_beams <= max_beams or max_beams < 2:
        return np.arange(n_beams)
    step = max(1, (n_beams - 1) // (max_beams - 1))
    return np.arange(0, n_beams, step)[:max_beams]


def likelihood_field_weights(
    field: LikelihoodField,
    particles: np.ndarray,
    angles: np.ndarray,
    ranges: np.ndarray,
    range_max: float,
    z_hit: float,
    z_rand: float,
    sigma_hit: float,
    combination: str = "cube_sum",
) -> np.ndarray:
    """Nav2 likelihood-field factor p (N,) for particles (N, 3) and beams (B,) already
    filtered to valid, non-max readings."""
    if ranges.size == 0:
        return np.ones(particles.shape[0])
    th = particles[:, 2:3] + angles[None, :]
    ex = particles[:, 0:1] + ranges[None, :] * np.cos(th)
    ey = particles[:, 1:2] + ranges[None, :] * np.sin(th)
    d = field.distance(ex, ey)
    pz = z_hit * np.exp(d * d * (-1.0 / (2.0 * sigma_hit * sigma_hit))) + z_rand / range_max
    if combination == "product":  # proper likelihood, returned relative to its max
        lp = np.sum(np.log(pz), axis=1)
        return np.exp(lp - lp.max())
    return 1.0 + np.sum(pz * pz * pz, axis=1)
