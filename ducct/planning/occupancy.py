"""Analytic robot occupancy (paper Sec. IV-B) and the kernels the risk grid needs.

The robot's position belief is N(p_hat, Sigma_p). Its occupancy of a point x is
``P_occ(x) = P(x lies in the square footprint centred on the uncertain position)``,
which in the principal frame of Sigma_p = R diag(l1, l2) R^T is the erf product of
paper eq:occ_closed_form,

    P_occ = 1/4 prod_i [erf((xi_i + L)/sqrt(2 l_i)) - erf((xi_i - L)/sqrt(2 l_i))],
    xi = R^T (x - p_hat),  L = side / 2.

As in the paper, the square is taken **in the principal frame of Sigma_p** (that is what
makes the product exact); for an isotropic or zero Sigma_p the frame is the map frame
(theta = 0). Its integral over the plane is side^2.

Zero or near-singular covariances: an eigenvalue below ``lam_floor`` is treated as
exactly zero, i.e. that factor is the box indicator 1[|xi_i| <= L]; nothing divides
by a vanishing variance, so there is never a NaN.

Also here, for the grid estimator (docs/design.md §11): the 1-D kernel
g(xi) = 1/2 [erf((xi+L)/s) - erf((xi-L)/s)], s = sqrt(2 lam), integrated over a cell in
closed form with the antiderivative of erf (int erf = x erf(x) + exp(-x^2)/sqrt(pi)),
and the exact area of a disk intersected with an axis-aligned rectangle (the
cell-integrated disk kernel of DRA-MPPI's deterministic footprint).
"""

from __future__ import annotations

import math

import torch

__all__ = [
    "FOOTPRINTS",
    "footprint_side",
    "principal_frame",
    "interval_prob",
    "box_occupancy_1d",
    "box_occupancy",
    "box_kernel_antiderivative",
    "box_kernel_cell_integral",
    "box_kernel_cell_average",
    "disk_rect_area",
]

FOOTPRINTS = ("paper", "circumscribed", "equal_area")
LAM_FLOOR = 1e-10  # [m^2]: (10 um)^2, below float32 resolution of map coordinates
ISO_TOL = 1e-5  # relative eigenvalue gap below which a 2x2 covariance counts as isotropic
_SQRT2 = math.sqrt(2.0)
_INV_SQRT_PI = 1.0 / math.sqrt(math.pi)


def footprint_side(footprint: str = "paper", l_robot: float = 0.3, l_person: float = 0.5) -> float:
    """Side of the square collision footprint (docs/design.md §4).

    paper: l = l_robot + l_person (0.8 m); circumscribed: 2 l, the square around the
    collision disk of radius l (1.6 m); equal_area: sqrt(pi) l, the square with the
    disk's area (1.418 m).
    """
    l = float(l_robot) + float(l_person)
    if footprint == "paper":
        return l
    if footprint == "circumscribed":
        return 2.0 * l
    if footprint == "equal_area":
        return math.sqrt(math.pi) * l
    raise ValueError(f"footprint must be one of {FOOTPRINTS}, got {footprint!r}")


def principal_frame(cov: torch.Tensor, iso_tol: float = ISO_TOL) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Closed-form eigen-decomposition of symmetric 2x2 matrices (batched, no LAPACK).

    cov (..., 2, 2) -> (lam (..., 2) with lam[...,0] >= lam[...,1] >= 0, cos, sin (...,)):
    R = [[cos, -sin], [sin, cos]], first column the eigenvector of lam[..., 0].
    Isotropic matrices (gap <= iso_tol * trace) and negligible ones (largest eigenvalue
    below LAM_FLOOR, i.e. a deterministic position) get theta = 0 (the map frame), so a
    vanishing covariance gives the same footprint as an exactly zero one.
    Negative eigenvalues (round-off) are clamped to 0.
    """
    a = cov[..., 0, 0]
    c = cov[..., 1, 1]
    b = 0.5 * (cov[..., 0, 1] + cov[..., 1, 0])
    half_tr = 0.5 * (a + c)
    half_diff = 0.5 * (a - c)
    rad = torch.sqrt(half_diff * half_diff + b * b)
    lam1 = (half_tr + rad).clamp(min=0.0)
    lam2 = (half_tr - rad).clamp(min=0.0)
    iso = (rad <= iso_tol * (a.abs() + c.abs()) + 1e-30) | (lam1 < LAM_FLOOR)
    theta = 0.5 * torch.atan2(2.0 * b, a - c)
    theta = torch.where(iso, torch.zeros_like(theta), theta)
    return torch.stack((lam1, lam2), dim=-1), torch.cos(theta), torch.sin(theta)


def interval_prob(lo: torch.Tensor, hi: torch.Tensor, mu: torch.Tensor, sd: torch.Tensor, sd_floor: float = 1e-5) -> torch.Tensor:
    """P(lo <= X <= hi) for X ~ N(mu, sd^2), broadcast; sd < sd_floor -> indicator.
    An empty interval (lo >= hi) gives 0."""
    mu = torch.as_tensor(mu)
    lo = torch.as_tensor(lo, dtype=mu.dtype, device=mu.device)
    hi = torch.as_tensor(hi, dtype=mu.dtype, device=mu.device)
    sd = torch.as_tensor(sd, dtype=mu.dtype, device=mu.device)
    safe = sd.clamp(min=sd_floor) * _SQRT2
    p = 0.5 * (torch.erf((hi - mu) / safe) - torch.erf((lo - mu) / safe))
    ind = ((mu >= lo) & (mu <= hi)).to(p.dtype)
    p = torch.where(sd < sd_floor, ind, p)
    return torch.where(hi > lo, p.clamp(0.0, 1.0), torch.zeros_like(p))


def box_occupancy_1d(xi: torch.Tensor, L: float, lam: torch.Tensor, lam_floor: float = LAM_FLOOR) -> torch.Tensor:
    """g(xi) = 1/2 [erf((xi+L)/sqrt(2 lam)) - erf((xi-L)/sqrt(2 lam))]; lam < floor -> 1[|xi| <= L]."""
    lam = torch.as_tensor(lam, dtype=xi.dtype, device=xi.device)
    s = torch.sqrt(lam.clamp(min=lam_floor) * 2.0)
    g = 0.5 * (torch.erf((xi + L) / s) - torch.erf((xi - L) / s))
    ind = (xi.abs() <= L).to(xi.dtype)
    return torch.where(lam < lam_floor, ind, g)


def box_occupancy(
    d: torch.Tensor,
    cov: torch.Tensor,
    L: float = 0.4,
    lam_floor: float = LAM_FLOOR,
) -> torch.Tensor:
    """Paper eq:occ_closed_form, batched.

    d: (..., 2) query points relative to the belief mean (x - p_hat), map frame;
    cov: (2, 2) or (..., 2, 2) broadcastable against d's batch shape; L: half side.
    Returns P_occ (...,) in [0, 1]; integral over the plane = (2L)^2.
    """
    lam, cs, sn = principal_frame(cov)
    dx, dy = d[..., 0], d[..., 1]
    xi1 = cs * dx + sn * dy
    xi2 = -sn * dx + cs * dy
    return box_occupancy_1d(xi1, L, lam[..., 0], lam_floor) * box_occupancy_1d(xi2, L, lam[..., 1], lam_floor)


def _erf_antiderivative(x: torch.Tensor, s: torch.Tensor, s_floor: float) -> torch.Tensor:
    """A(x) with A'(x) = erf(x / s): s * E(x/s) = x erf(x/s) + s/sqrt(pi) exp(-(x/s)^2);
    s -> 0 limit |x| (s < s_floor)."""
    ss = s.clamp(min=s_floor)
    u = x / ss
    a = x * torch.erf(u) + ss * _INV_SQRT_PI * torch.exp(-u * u)
    return torch.where(s < s_floor, x.abs(), a)


def box_kernel_antiderivative(x: torch.Tensor, L: float, lam: torch.Tensor, lam_floor: float = LAM_FLOOR) -> torch.Tensor:
    """F(x) with F' = g (``box_occupancy_1d``): F = 1/2 [A(x + L) - A(x - L)].
    lam -> 0: F = 1/2 (|x + L| - |x - L|), the antiderivative of the box indicator."""
    lam = torch.as_tensor(lam, dtype=x.dtype, device=x.device)
    s = torch.sqrt(lam.clamp(min=0.0) * 2.0)
    s_floor = math.sqrt(2.0 * lam_floor)
    return 0.5 * (_erf_antiderivative(x + L, s, s_floor) - _erf_antiderivative(x - L, s, s_floor))


def box_kernel_cell_integral(a: torch.Tensor, b: torch.Tensor, L: float, lam: torch.Tensor, lam_floor: float = LAM_FLOOR) -> torch.Tensor:
    """int_a^b g(xi) dxi in closed form (broadcast). For lam -> 0 it is the overlap
    length of [a, b] with [-L, L]. Use float64 for narrow cells: the two antiderivative
    values are O(|x| + L) and their difference O(b - a)."""
    return box_kernel_antiderivative(b, L, lam, lam_floor) - box_kernel_antiderivative(a, L, lam, lam_floor)


def box_kernel_cell_average(a: torch.Tensor, b: torch.Tensor, L: float, lam: torch.Tensor, lam_floor: float = LAM_FLOOR) -> torch.Tensor:
    """The cell-integrated 1-D kernel: (1 / (b - a)) int_a^b g(xi) dxi (b > a)."""
    return box_kernel_cell_integral(a, b, L, lam, lam_floor) / (b - a)


def _quadrant_disk_area(x: torch.Tensor, y: torch.Tensor, r: float) -> torch.Tensor:
    """Signed Q(x, y) = int_0^x int_0^y 1[u^2 + v^2 <= r^2] dv du."""
    sx, sy = torch.sign(x), torch.sign(y)
    xa = x.abs().clamp(max=r)
    ya = y.abs().clamp(max=r)
    inside = xa * xa + ya * ya <= r * r
    uc = torch.sqrt((r * r - ya * ya).clamp(min=0.0)).clamp(max=r)

    def G(u):  # int_0^u sqrt(r^2 - t^2) dt
        return 0.5 * (u * torch.sqrt((r * r - u * u).clamp(min=0.0)) + r * r * torch.asin((u / r).clamp(-1.0, 1.0)))

    area_out = uc * ya + G(xa) - G(uc)
    return sx * sy * torch.where(inside, xa * ya, area_out)


def disk_rect_area(x0: torch.Tensor, x1: torch.Tensor, y0: torch.Tensor, y1: torch.Tensor, r: float) -> torch.Tensor:
    """Exact area of the disk |p| <= r intersected with [x0, x1] x [y0, y1] (broadcast)."""
    Q = _quadrant_disk_area
    return Q(x1, y1, r) - Q(x0, y1, r) - Q(x1, y0, r) + Q(x0, y0, r)
