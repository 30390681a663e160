"""Deterministic quadrature of the risk integral on a per-step grid (docs/design.md §11).

For every step t the estimators need I_t(p) = int_{B_t} P_joint(x) k_t(x - p) dx at the
K rollout positions p = p_{k,t} (k_t: the robot kernel, shared by all rollouts at t).
``grid`` evaluates it as follows, batched over the steps that have a relevant
pedestrian (no Python loop over t):

1. Frame. For the erf kernel the grid is aligned with the principal axes of
   Sigma_{p,t} (the map frame when Sigma_p is isotropic or zero), so the kernel is a
   product of two 1-D kernels. It covers the rotated bounding box of the map-frame
   rollout box B_t (the same box the MC samples, inflated by L or r). For the disk
   kernel (DRA: deterministic robot) the grid is the map-aligned box grown by
   grid_h_max (every rollout's disk is inside B_t, so int_B = int_R2 and the margin
   only keeps the interpolation nodes' disks whole).
2. Cell rule. h_t = sigma_min,t / grid_cells_per_sigma, sigma_min,t the smallest
   principal std of the pedestrians relevant at t (mean within relevance_sigmas stds of
   B_t), clamped to [grid_h_min, grid_h_max], coarsened until the step has at most
   grid_max_cells cells; then stretched per axis so an integer number of cells fits the
   box exactly (h1, h2 <= h).
3. Integrand. f = P_joint (eq:joint_occ, relevant pedestrians only) at the cell centres
   times the cell's coverage of B_t (1 inside; for a rotated grid the exact fraction of
   the cell inside each of B_t's two slabs, multiplied — exact except at B_t's corners).
   Piecewise-constant f is the midpoint rule, O(h^2) for the smooth pedestrian density.
4. Kernel. Each cell's exact integral of the kernel, not its centre value (a sampled
   box kernel misplaces the footprint edge by up to h/2).
   erf kernel = box (x) Gaussian N(0, Sigma_p): the footprint integral at a rollout is a
   4-corner difference of the cumulative ("summed-area") field of f * N(0, Sigma_p).
   Per axis the cumulative of a piecewise-constant f is a matrix product with the
   closed-form cell integrals of the normal CDF (antiderivative u Phi(u) + phi(u)),
   evaluated on a lattice ``grid_upsample`` times finer than the cells along axes with
   lam > 0 (on the cell corners along a deterministic axis, where the piecewise-bilinear
   cumulative is exact), so the field is two batched matmuls P1 f P2^T.
   disk kernel -> the exact area of the disk intersected with each cell (closed form),
   for ``grid_upsample``^2 sub-cell shifts of the output node, convolved by FFT (the
   disk is not separable; FFT keeps it O(T H W log) instead of O(T H W r^2 / h^2)).
5. Evaluation. ``interp``: bilinear interpolation of the cumulative field at the four
   footprint corners (erf) or of the convolved field at the rollout (disk), on the
   fine output lattice (cost independent of K; error O((h / upsample)^2)). ``direct``
   (erf kernel): the cell integrals are taken relative to each rollout position instead
   of lattice nodes, I = sum_m f_m int_{cell m} k(x - p_k) dx, i.e. the same quadrature
   without the interpolation step (cost T K H W, one batched matmul).
6. Normalisation as ``mc`` (paper M/A_t * I, area I, self M * I / (same with f = coverage)).
"""

from __future__ import annotations

import math
from collections import OrderedDict

import torch

from ducct.planning.kernels import cpu_pass
from ducct.planning.occupancy import _quadrant_disk_area, box_kernel_antiderivative
from ducct.planning.risk.common import PedGaussians, box_relevance, rollout_boxes
from ducct.planning.risk.geometry import CollisionGeometry
from ducct.planning.risk.grid_passes import (  # the compiled CPU passes of the torch ops below
    _LOG_ZERO, _SQRT2, _SQRT_2PI, _bilinear_sublattice_cpu, _corner_values_cpu, _cum_args_cpu, _cum_values_cpu,
    _log_factor_matrices_cpu, _log_factors_cpu, _pack_rows_cpu, _ped_terms_cpu, _rotated_cover_cpu, _separable_one_minus_cpu,
)


def _trapezoid_cdf(d: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """CDF at d of U(-a/2, a/2) + U(-b/2, b/2) (the projection of an a x b cell).

    With u = d + (a + b)/2 clamped to [0, a + b], A = max(a, b), B = min(a, b), m = min(u, B):
    F = [m (2u - m) - max(u - A, 0)^2] / (2 A B), the quadratic rise, the linear middle and
    the quadratic fall in one expression; the products keep it exact to rounding when B << A."""
    amax = torch.maximum(a, b)
    bmin = torch.minimum(a, b).clamp(min=1e-12)
    u = (d + 0.5 * (amax + bmin)).clamp_(min=0.0)
    u = torch.minimum(u, amax + bmin)
    m = torch.minimum(u, bmin)
    r = (u - amax).clamp_(min=0.0)
    return (m * (u + u - m) - r * r).div_(2.0 * amax * bmin)


def _slab_fraction(x: torch.Tensor, half: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Fraction of a cell centred at x (projected widths a, b) inside |x| <= half."""
    F = _trapezoid_cdf(torch.stack((half - x, -half - x)), a, b)
    return (F[0] - F[1]).clamp_(0.0, 1.0)


def _rotated_cover(cs, sn, u1, u2, half, h1, h2) -> torch.Tensor:
    """Coverage of B_t (Ta, H, W) by the cells of a grid rotated by (cs, sn) (Ta,): the
    product of the cell's fractions inside B_t's two slabs (half (Ta, 2) its half sides),
    cell centres u1 (Ta, H), u2 (Ta, W) and sizes h1, h2 (Ta,) in the grid frame. On a
    CPU one compiled pass (``_rotated_cover_cpu``: the same float32 operations in the same
    order, identical results, without two dozen full-size temporaries); elsewhere torch."""
    if cpu_pass(cs):
        out = u1.new_empty(u1.shape[0], u1.shape[1], u2.shape[1])
        args = (cs, sn, u1, u2, half, h1, h2)
        _rotated_cover_cpu(*(a.contiguous().numpy() for a in args), out.numpy())
        return out
    return _rotated_cover_torch(cs, sn, u1, u2, half, h1, h2)


def _rotated_cover_torch(cs, sn, u1, u2, half, h1, h2) -> torch.Tensor:
    c3, s3 = cs.view(-1, 1, 1), sn.view(-1, 1, 1)
    dxm = c3 * u1.unsqueeze(2) - s3 * u2.unsqueeze(1)  # (Ta, H, W) map offsets from ctr
    dym = s3 * u1.unsqueeze(2) + c3 * u2.unsqueeze(1)
    hx1, hx2 = h1.view(-1, 1, 1), h2.view(-1, 1, 1)
    fx = _slab_fraction(dxm, half[:, 0].view(-1, 1, 1), hx1 * c3.abs(), hx2 * s3.abs())
    fy = _slab_fraction(dym, half[:, 1].view(-1, 1, 1), hx1 * s3.abs(), hx2 * c3.abs())
    return fx * fy


def _erf_kernel_matrix(u_out: torch.Tensor, edges: torch.Tensor, L: float, lam: torch.Tensor) -> torch.Tensor:
    """G (Ta, No, H): G[n, m] = int over cell m (edges[m], edges[m+1]) of g(x - u_out[n]) dx,
    g the 1-D erf kernel of variance lam (Ta,), in closed form (antiderivative of erf)."""
    F = box_kernel_antiderivative(edges.unsqueeze(1) - u_out.unsqueeze(2), L, lam.view(-1, 1, 1))
    return torch.diff(F, dim=2)


_TOEPLITZ_IDX: OrderedDict = OrderedDict()  # (H, up, device) -> ((up H + 1) H,) long


def _toeplitz_index(H: int, up: int, device) -> torch.Tensor:
    """idx[j H + m] = j - up m + up (H - 1): where entry (j, m) of a matrix that depends on
    j - up m only sits in its vector psi of values at n = -up (H - 1) .. up H, flattened
    for ``index_select`` (a plain gather, several times faster on a CPU than indexing
    with a 2-D index tensor; the same values). Cached, LRU."""
    key = (H, up, str(device))
    idx = _TOEPLITZ_IDX.get(key)
    if idx is None:
        j = torch.arange(up * H + 1, device=device).view(-1, 1)
        m = torch.arange(H, device=device).view(1, -1)
        idx = _TOEPLITZ_IDX[key] = (j - up * m + up * (H - 1)).flatten()
        while len(_TOEPLITZ_IDX) > 64:
            _TOEPLITZ_IDX.popitem(last=False)
    _TOEPLITZ_IDX.move_to_end(key)
    return idx


def _cumulative_matrix(H: int, up: int, h: torch.Tensor, lam: torch.Tensor) -> torch.Tensor:
    """Psi (Ta, up H + 1, H): Psi[j, m] = int over cell m of Phi((z_j - y) / sqrt(lam)) dy,
    the contribution of cell m (edges m h, (m + 1) h from the grid's edge) to the
    cumulative int_{-inf}^{z_j} (f * N(0, lam))(x) dx of a piecewise-constant f at the
    lattice nodes z_j = j h / up. Closed form: Gs(z_j - a) - Gs(z_j - b), Gs(x) =
    s G(x / s), G(u) = u Phi(u) + phi(u); lam -> 0: Gs(x) = max(x, 0). Both arguments
    are multiples of h / up, so the matrix depends on j - up m only (Toeplitz in that
    sense): Gs is evaluated on the 2 up H + 1 offsets and the matrix gathered from them."""
    s = lam.clamp(min=0.0).sqrt().view(-1, 1)
    ss = s.clamp(min=1e-5)
    step = (h / up).view(-1, 1)
    if cpu_pass(h):
        # the + - x / around torch's erf and exp in two compiled passes (the same float32
        # operations in the same order as below; erf and exp see the same tensors)
        Ta, M = h.shape[0], 2 * up * H + 1
        x, b, q = (h.new_empty(Ta, M) for _ in range(3))
        _cum_args_cpu(-up * H, step.contiguous().numpy(), ss.contiguous().numpy(), x.numpy(), b.numpy(), q.numpy())
        psi = h.new_empty(Ta, M - up)
        _cum_values_cpu(x.numpy(), torch.erf(b).numpy(), torch.exp(q).numpy(), ss.contiguous().numpy(),
                        (s < 1e-5).contiguous().numpy(), up, psi.numpy())
    else:
        n = torch.arange(-up * H, up * H + 1, device=h.device, dtype=h.dtype)
        x = n.view(1, -1) * step  # (Ta, 2 up H + 1): z_j - e_m at j - up m = n
        u = x / ss
        Gs = x * 0.5 * (1.0 + torch.erf(u / _SQRT2)) + ss * torch.exp(-0.5 * u * u) / _SQRT_2PI
        Gs = torch.where(s < 1e-5, x.clamp(min=0.0), Gs)
        psi = Gs[:, up:] - Gs[:, :-up]  # psi(n) = Gs(n h / up) - Gs(n h / up - h), n = -up (H - 1) .. up H
    return psi.index_select(1, _toeplitz_index(H, up, h.device)).view(-1, up * H + 1, H)


def _footprint_integral(C: torch.Tensor, fi: torch.Tensor, fj: torch.Tensor) -> torch.Tensor:
    """The 4-corner difference C(hi, hi) - C(lo, hi) - C(hi, lo) + C(lo, lo) of the
    cumulative field C (Ta, Ch, Hn, Wn), each corner read bilinearly at fractional lattice
    indices; fi, fj (Ta, 2, K): the footprint's (upper, lower) index per axis, clamped to
    the lattice. Returns (Ta, Ch, K). Each axis' floor and weights are taken once for its
    two edges, and the 16 reads per rollout are one gather laid out (node, j edge, i edge, K)
    so every lerp runs on contiguous rows."""
    Ta, Ch, Hn, Wn = C.shape
    K = fi.shape[2]
    fi = fi.clamp(0.0, Hn - 1.0)
    fj = fj.clamp(0.0, Wn - 1.0)
    i0 = fi.floor().clamp(max=Hn - 2)
    j0 = fj.floor().clamp(max=Wn - 2)
    wi = (fi - i0).view(Ta, 1, 1, 2, K)
    wj = (fj - j0).view(Ta, 1, 2, 1, K)
    v = _corner_values(C, i0, j0)  # (Ta, Ch, 4 nodes, 2 j edges, 2 i edges, K)
    lower = torch.lerp(v[:, :, 0], v[:, :, 1], wj)
    upper = torch.lerp(v[:, :, 2], v[:, :, 3], wj)
    S = torch.lerp(lower, upper, wi)  # (Ta, Ch, j edge, i edge, K)
    return S[:, :, 0, 0] - S[:, :, 0, 1] - S[:, :, 1, 0] + S[:, :, 1, 1]


def _corner_values(C: torch.Tensor, i0: torch.Tensor, j0: torch.Tensor) -> torch.Tensor:
    """The 16 reads of ``_footprint_integral``: v[t, c, node, je, ie, k] = C[t, c, i0[t, ie, k]
    + (node >= 2), j0[t, je, k] + node % 2], for C (Ta, Ch, Hn, Wn) and the lower lattice
    indices i0, j0 (Ta, 2, K) (whole floats). On a CPU one compiled pass
    (``_corner_values_cpu``: the same copies, without the (Ta, 16 K) int64 index
    arithmetic); it declines indices off the lattice (NaN included), which then go to
    torch's gather and its error, as before."""
    Ta, Ch, Hn, Wn = C.shape
    K = i0.shape[2]
    if cpu_pass(C):
        v = C.new_empty(Ta, Ch, 4, 2, 2, K)
        if _corner_values_cpu(C.contiguous().numpy(), i0.contiguous().numpy(), j0.contiguous().numpy(), v.numpy()):
            return v
    return _corner_values_torch(C, i0, j0)


def _corner_values_torch(C: torch.Tensor, i0: torch.Tensor, j0: torch.Tensor) -> torch.Tensor:
    Ta, Ch, Hn, Wn = C.shape
    K = i0.shape[2]
    base = (i0.long() * Wn).unsqueeze(1) + j0.long().unsqueeze(2)  # (Ta, 2 j edges, 2 i edges, K)
    nodes = torch.tensor([0, 1, Wn, Wn + 1], device=C.device).view(1, 4, 1, 1, 1)
    idx = (base.unsqueeze(1) + nodes).view(Ta, 1, -1)  # (Ta, 1, 4 * 2 * 2 * K)
    return C.reshape(Ta, Ch, Hn * Wn).gather(2, idx.expand(Ta, Ch, -1)).view(Ta, Ch, 4, 2, 2, K)


def _disk_taps(m1: int, m2: int, h1: torch.Tensor, h2: torch.Tensor, r: float, up: int) -> torch.Tensor:
    """(Ta, up, up, 2 m1 + 1, 2 m2 + 1): area of the disk of radius r centred at the
    output node (sub-cell shift (s1, s2) of ``up`` per axis) inside the cell at offset
    (d1 h1, d2 h2). Signed quadrant areas on the lattice of cell corners, differenced
    (inclusion-exclusion), float64."""
    dev = h1.device
    f64 = torch.float64
    sh = (torch.arange(up, device=dev, dtype=f64) + 0.5) / up - 0.5  # sub-cell shifts in cells
    d1 = torch.arange(-m1, m1 + 2, device=dev, dtype=f64) - 0.5
    d2 = torch.arange(-m2, m2 + 2, device=dev, dtype=f64) - 0.5
    c1 = (d1.view(1, 1, -1) - sh.view(1, -1, 1)) * h1.to(f64).view(-1, 1, 1)  # (Ta, up, 2m1+2)
    c2 = (d2.view(1, 1, -1) - sh.view(1, -1, 1)) * h2.to(f64).view(-1, 1, 1)
    Qc = _quadrant_disk_area(c1[:, :, None, :, None], c2[:, None, :, None, :], r)  # (Ta, up, up, 2m1+2, 2m2+2)
    return Qc[..., 1:, 1:] - Qc[..., :-1, 1:] - Qc[..., 1:, :-1] + Qc[..., :-1, :-1]


_FFT_PAD = 4


def _fft_size(n: int) -> int:
    """Smallest 5-smooth integer >= n (2^a 3^b 5^c: fast FFT lengths)."""
    m = n
    while True:
        k = m
        for p in (2, 3, 5):
            while k % p == 0:
                k //= p
        if k == 1:
            return m
        m += 1


_LADDER_H0, _LADDER_STEPS = 1e-4, 8  # cell sizes 1e-4 * 2^(k / 8) m


def _ladder_up(h: torch.Tensor) -> tuple[list[int], torch.Tensor]:
    """Smallest ladder value >= h (per element): (indices k, sizes (float64))."""
    k = torch.ceil(_LADDER_STEPS * torch.log2(h.to(torch.float64) / _LADDER_H0) - 1e-9)
    return [int(v) for v in k.tolist()], _LADDER_H0 * torch.pow(2.0, k / _LADDER_STEPS)


_DISK_SPECTRA: OrderedDict = OrderedDict()  # key -> (up, up, N1, N2 // 2 + 1) complex spectrum
_DISK_SPECTRA_MAX = 256


def _disk_spectra(k1, k2, m1, m2, N1, N2, r, up, h1, h2) -> list[tuple[int, int, torch.Tensor]]:
    """Spectra of the cell-area disk kernels (one per step, from the ladder indices k1,
    k2 and sizes h1, h2 (Ta,)) for the circular convolution on (N1, N2): kernel array
    K[n - m'] = taps[m' - n], flipped, zero-padded, offset 0 rolled to index 0, as runs
    [(start, stop, spectrum (up, up, N1, N2 // 2 + 1))] of consecutive steps sharing one
    (the box grows slowly along the horizon: 1-5 runs per call, never stacked per step).
    Cached (LRU, ``_DISK_SPECTRA_MAX`` entries of up^2 N1 (N2/2 + 1) complex values, tens
    of MB in all) since the box, hence N and h, change slowly; a closed-loop DRA run:
    median cycle 21 ms instead of 29 ms. Each entry is computed alone, so results do not
    depend on the cache's history."""
    dev, dt = h1.device, h1.dtype
    keys = [(a, b, m1, m2, N1, N2, float(r), int(up), str(dev), dt) for a, b in zip(k1, k2)]
    uniq: dict = {}
    for i, k in enumerate(keys):
        if k not in _DISK_SPECTRA:
            uniq.setdefault(k, i)
    for key, i in uniq.items():  # one at a time: a key's spectrum never depends on what else was missing
        taps = _disk_taps(m1, m2, h1[i : i + 1], h2[i : i + 1], r, up).to(dt)  # (1, up, up, 2m1+1, 2m2+1)
        Kc = torch.nn.functional.pad(taps.flip(-1, -2), (0, N2 - 2 * m2 - 1, 0, N1 - 2 * m1 - 1))
        Kc = torch.roll(Kc, shifts=(-m1, -m2), dims=(-2, -1))
        _DISK_SPECTRA[key] = torch.fft.rfft2(Kc)[0]
    runs = []
    for i, key in enumerate(keys):
        if i == 0 or key != keys[i - 1]:
            _DISK_SPECTRA.move_to_end(key)
            runs.append((i, i + 1, _DISK_SPECTRA[key]))
        else:
            runs[-1] = (runs[-1][0], i + 1, runs[-1][2])
    while len(_DISK_SPECTRA) > _DISK_SPECTRA_MAX:
        _DISK_SPECTRA.popitem(last=False)
    return runs


def _lerp_index(f: torch.Tensor, up: int, n: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Fractional indices f on a lattice of up n nodes -> (i0, w): the lower node (float,
    whole) and the weight f - i0, clamped so that i0 and i0 + 1 are both on it."""
    f = f.clamp(0.0, up * n - 1.0)
    i0 = f.floor().clamp(max=up * n - 2)
    return i0, f - i0


def _bilinear_sublattice(J: torch.Tensor, i0: torch.Tensor, wi: torch.Tensor, j0: torch.Tensor, wj: torch.Tensor,
                         up: int, row0: torch.Tensor) -> torch.Tensor:
    """Bilinear interpolation on the fine lattice (node n, sub-shift s) -> fine index
    up n + s, stored as J (Ta, C, up, up, R, N2) (no interleaving copy), the node rows
    row0 .. row0 + R - 1 of each step (row0 (Ta,), whole floats). i0, wi, j0, wj (Ta, K)
    from ``_lerp_index`` -> (Ta, C, K). On a CPU in float32 one compiled pass
    (``_bilinear_sublattice_cpu``: the same reads and float32 operations, identical
    results); elsewhere torch ops."""
    if cpu_pass(J):
        out = J.new_empty(J.shape[0], J.shape[1], i0.shape[1])
        _bilinear_sublattice_cpu(*(a.contiguous().numpy() for a in (J, i0, wi, j0, wj, row0)), up, out.numpy())
        return out
    return _bilinear_sublattice_torch(J, i0, wi, j0, wj, up, row0)


def _bilinear_sublattice_torch(J, i0, wi, j0, wj, up, row0) -> torch.Tensor:
    Ta, C, _, _, R, N2 = J.shape
    K = i0.shape[1]
    wi, wj = wi.unsqueeze(1), wj.unsqueeze(1)
    # fine index i -> (sub-shift i % up, node i // up): row part (i % up) up R N2 + (i // up - row0) N2,
    # column part (j % up) R N2 + j // up, for i0, i0 + 1 (j0, j0 + 1) at once. Float
    # arithmetic on whole numbers below 2^24 (up^2 R N2 is) is exact: the same offsets as
    # integer % and //, at a fraction of their cost, cast to long once.
    ii = torch.stack((i0, i0 + 1))  # (2, Ta, K)
    jj = torch.stack((j0, j0 + 1))
    qi, qj = torch.floor(ii / up), torch.floor(jj / up)
    rows = (ii - up * qi) * float(up * R * N2) + (qi - row0.view(-1, 1)) * float(N2)
    cols = (jj - up * qj) * float(R * N2) + qj
    pts = (rows.unsqueeze(1) + cols.unsqueeze(0)).long()  # (i edge, j edge, Ta, K)
    pts = pts.permute(2, 0, 1, 3).reshape(Ta, 1, 4 * K)  # per step: (i0,j0) (i0,j1) (i1,j0) (i1,j1)
    v = J.reshape(Ta, C, -1).gather(2, pts.expand(Ta, C, -1))
    return (1 - wi) * ((1 - wj) * v[..., :K] + wj * v[..., K : 2 * K]) + wi * ((1 - wj) * v[..., 2 * K : 3 * K] + wj * v[..., 3 * K :])


def _packing(sel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """sel (Ta, N) bool -> (order (Ta, Nr) the indices of the true entries first, in their
    order; valid (Ta, Nr) which of them are true), Nr = the most true entries of a row."""
    counts = sel.sum(dim=1)
    Nr = int(counts.max()) if sel.numel() else 0
    order = torch.argsort((~sel).to(torch.int8), dim=1, stable=True)[:, :Nr]
    return order, torch.arange(Nr, device=sel.device).view(1, -1) < counts.view(-1, 1)


def _gather_peds(peds: PedGaussians, sel: torch.Tensor, ta: torch.Tensor) -> tuple[PedGaussians, torch.Tensor] | tuple[None, None]:
    """Pedestrians with sel (Ta, N) true, packed first: fields (Ta, Nr), valid mask (Ta, Nr)."""
    order, pv = _packing(sel)
    if order.shape[1] == 0:
        return None, None
    return peds.select(order, ta.view(-1, 1).expand(-1, order.shape[1])), pv


def _grid_precision(g: PedGaussians, cs: torch.Tensor, sn: torch.Tensor):
    """Pedestrian precision Sigma_o^-1 in the grid frame: (M11, M12, M22), each (Ta, N')."""
    c_o, s_o = g.cos, g.sin
    cs2, sn2 = cs.view(-1, 1), sn.view(-1, 1)
    # xi = V_o^T R u: d xi1/du1, d xi1/du2, d xi2/du1, d xi2/du2
    a1 = c_o * cs2 + s_o * sn2
    b1 = -c_o * sn2 + s_o * cs2
    a2 = -s_o * cs2 + c_o * sn2
    b2 = s_o * sn2 + c_o * cs2
    il1, il2 = 1.0 / g.lam[..., 0], 1.0 / g.lam[..., 1]
    return a1 * a1 * il1 + a2 * a2 * il2, a1 * b1 * il1 + a2 * b2 * il2, b1 * b1 * il1 + b2 * b2 * il2


def _ped_terms(g: PedGaussians, ctr, cs, sn) -> torch.Tensor:
    """Per pedestrian and step, what its density on the grid needs: (Ta, Nr, 6) =
    (c1, c2) its mean in grid coordinates (relative to ctr), (M11, M12, M22) its
    precision Sigma_o^-1 in the grid frame, log(norm). One tensor, so a subset of
    pedestrians is one gather."""
    cs2, sn2 = cs.view(-1, 1), sn.view(-1, 1)
    qx = g.mean[..., 0] - ctr[:, 0:1]
    qy = g.mean[..., 1] - ctr[:, 1:2]
    c1 = cs2 * qx + sn2 * qy
    c2 = -sn2 * qx + cs2 * qy
    return torch.stack((c1, c2, *_grid_precision(g, cs, sn), torch.log(g.norm)), dim=-1)


def _one_minus_on_grid(terms: torch.Tensor, pv: torch.Tensor, u1, u2, separable: bool, clip: bool = True) -> torch.Tensor:
    """prod_o (1 - min(1, N(x; mu_o, Sigma_o))) (Ta, H, W) at the grid nodes (clip=False:
    the bare densities, factors may be negative); terms (Ta, Nr, 6) from ``_ped_terms``,
    pv (Ta, Nr) the valid (not padded) entries.

    With the pedestrian mean at grid coordinates (c1, c2), d1 = u1_i - c1, d2 = u2_j - c2
    and M = Sigma_o^-1 in the grid frame, the log-density is
    log(norm) - (M11 d1^2 + 2 M12 d1 d2 + M22 d2^2)/2 = A_i + B_j + C_i d2_j: a rank-3
    batched matmul instead of a dozen elementwise passes over (Ta, Nr, H, W).
    ``separable``: M12 = 0 for all of them (e.g. isotropic Sigma_o), then the density is
    the outer product exp(A_i) exp(B_j): O(H + W) exponentials per pedestrian.
    Padded pedestrians get log(norm) = ``_LOG_ZERO`` (density 0). On a CPU in float32 the
    exponents come from one compiled pass (identical results)."""
    Ta, Nr, _ = terms.shape
    H, W = u1.shape[1], u2.shape[1]
    if cpu_pass(terms):
        # the exponents' float32 arithmetic in one compiled pass (the same operations in
        # the same order as below), written straight into the layouts the exp / bmm read
        if separable:
            A, B = terms.new_empty(Ta, Nr, H), terms.new_empty(Ta, Nr, W)
            _log_factors_cpu(*(x.contiguous().numpy() for x in (terms, pv, u1, u2)), A.numpy(), B.numpy())
            return _separable_one_minus(A.exp_(), B.exp_(), clip)
        left, right = terms.new_empty(Ta * Nr, H, 3), terms.new_empty(Ta * Nr, 3, W)
        _log_factor_matrices_cpu(*(x.contiguous().numpy() for x in (terms, pv, u1, u2)), left.numpy(), right.numpy())
        return _product_of_factors(torch.bmm(left, right).exp_().neg_().add_(1.0).view(Ta, Nr, H, W), clip)
    return _one_minus_on_grid_torch(terms, pv, u1, u2, separable, clip)


def _one_minus_on_grid_torch(terms, pv, u1, u2, separable: bool, clip: bool) -> torch.Tensor:
    Ta, Nr, _ = terms.shape
    H, W = u1.shape[1], u2.shape[1]
    c1, c2, M11, M12, M22, logn = terms.unbind(-1)
    d1 = u1.unsqueeze(1) - c1.unsqueeze(-1)  # (Ta, Nr, H)
    d2 = u2.unsqueeze(1) - c2.unsqueeze(-1)  # (Ta, Nr, W)
    lognorm = torch.where(pv, logn, torch.full_like(logn, _LOG_ZERO)).unsqueeze(-1)
    A = lognorm - 0.5 * M11.unsqueeze(-1) * d1 * d1  # (Ta, Nr, H)
    B = -0.5 * M22.unsqueeze(-1) * d2 * d2  # (Ta, Nr, W)
    if separable:
        return _separable_one_minus(A.exp(), B.exp(), clip)
    C = -M12.unsqueeze(-1) * d1
    left = torch.stack((A, torch.ones_like(A), C), dim=-1).reshape(Ta * Nr, H, 3)
    right = torch.stack((torch.ones_like(B), B, d2), dim=-2).reshape(Ta * Nr, 3, W)
    return _product_of_factors(torch.bmm(left, right).exp_().neg_().add_(1.0).view(Ta, Nr, H, W), clip)


def _product_of_factors(om: torch.Tensor, clip: bool) -> torch.Tensor:
    """(Ta, Nr, H, W) factors 1 - p -> their product over Nr (each clamped at 0 when clip)."""
    om = om.clamp_(min=0.0) if clip else om
    return torch.prod(om, dim=1) if om.shape[1] > 1 else om[:, 0]


def _separable_one_minus(E1: torch.Tensor, E2: torch.Tensor, clip: bool) -> torch.Tensor:
    """prod_o (1 - E1[:, o, :, None] E2[:, o, None, :]) for E1 (Ta, Nr, H), E2 (Ta, Nr, W)
    -> (Ta, H, W). On a CPU in float32 one compiled pass (``_separable_one_minus_cpu``: the
    same products in torch.prod's order, identical results, no (Ta, Nr, H, W) temporary);
    elsewhere torch ops."""
    if cpu_pass(E1):
        out = E1.new_empty(E1.shape[0], E1.shape[2], E2.shape[2])
        _separable_one_minus_cpu(E1.contiguous().numpy(), E2.contiguous().numpy(), clip, out.numpy())
        return out
    return _product_of_factors(torch.mul(E1.unsqueeze(-1), E2.unsqueeze(-2)).neg_().add_(1.0), clip)


def _cell_rule(cfg, rel_a: torch.Tensor, sd_min_all: torch.Tensor, e1: torch.Tensor, e2: torch.Tensor):
    """Required cells per axis (n1, n2) per active step (docs/design.md §11, the cell rule)."""
    sd_min = torch.where(rel_a, sd_min_all, torch.full_like(sd_min_all, float("inf"))).amin(dim=1)
    h = (sd_min / cfg.grid_cells_per_sigma).clamp(cfg.grid_h_min, cfg.grid_h_max)
    h = torch.maximum(h, torch.sqrt(4.0 * e1 * e2 / cfg.grid_max_cells))
    n1 = torch.ceil(2.0 * e1 / h - 1e-4).clamp(min=2).long()
    n2 = torch.ceil(2.0 * e2 / h - 1e-4).clamp(min=2).long()
    return n1, n2


def _buckets(n1: torch.Tensor, n2: torch.Tensor, max_buckets: int = 3, ratio: float = 0.5) -> list[torch.Tensor]:
    """Group steps of similar required size; each group shares one padded (H, W) and
    every step in it uses all H x W cells (finer than required rather than padding)."""
    need = (n1 * n2).tolist()
    order = sorted(range(len(need)), key=lambda i: -need[i])
    groups: list[list[int]] = []
    for i in order:
        if groups and (need[i] >= ratio * need[groups[-1][0]] or len(groups) == max_buckets):
            groups[-1].append(i)
        else:
            groups.append([i])
    return [torch.tensor(sorted(gr), device=n1.device, dtype=torch.long) for gr in groups]


def _grid_block(cfg, disk, L, r, H, W, ctr, half, lam, cs, sn, e1, e2, pos_t, peds, rel_a, ta):
    """The quadrature for one bucket of steps sharing the grid shape (H, W).

    Returns (I (Ta, K), D (Ta, K) or None): the kernel integral of f = P_joint x
    coverage, and of the coverage alone (``self`` normalisation)."""
    dev, dt = ctr.device, ctr.dtype
    Ta = ctr.shape[0]
    if disk:  # cell sizes on a fixed ladder (the grid grows by < 9 %) so the kernels are cached
        k1, h1 = _ladder_up(2.0 * e1 / H)
        k2, h2 = _ladder_up(2.0 * e2 / W)
        h1, h2 = h1.to(dt), h2.to(dt)
        e1, e2 = 0.5 * H * h1, 0.5 * W * h2
    else:
        h1 = 2.0 * e1 / H
        h2 = 2.0 * e2 / W
    ii = torch.arange(H, device=dev, dtype=dt)
    jj = torch.arange(W, device=dev, dtype=dt)
    u1 = -e1.view(-1, 1) + (ii + 0.5) * h1.view(-1, 1)  # (Ta, H) node coords in the grid frame, rel. to ctr
    u2 = -e2.view(-1, 1) + (jj + 0.5) * h2.view(-1, 1)  # (Ta, W)
    if disk or not bool((sn != 0).any()):
        cover = None  # a map-aligned grid fits B_t exactly
    else:
        cover = _rotated_cover(cs, sn, u1, u2, half, h1, h2)

    # P_joint of the relevant pedestrians; separable ones (precision diagonal in the
    # grid frame) in O(H + W) exponentials each
    terms, pv = _bucket_ped_terms(peds, rel_a, ta, ctr, cs, sn)  # (Ta, Nr, 6), (Ta, Nr)
    M11, M12, M22 = terms[..., 2], terms[..., 3], terms[..., 4]
    sep = (M12.abs() <= 1e-6 * torch.sqrt(M11 * M22)) | ~pv  # precision diagonal in the grid frame (rel. tol 1e-6)
    om = None
    for flag in (True, False):
        sel = pv & (sep if flag else ~sep)
        if not bool(sel.any()):
            continue
        ts, pvs = (terms, sel) if sel.shape[1] == 1 else _pack(terms, sel)
        part = _one_minus_on_grid(ts, pvs, u1, u2, separable=flag, clip=cfg.clip_density)
        om = part if om is None else om.mul_(part)
    f = om.neg_().add_(1.0)  # P_joint (Ta, H, W) at the cell centres
    if cover is not None:
        f = f.mul_(cover)
    # ``self`` needs the kernel integral over B_t as denominator; for the disk kernel it
    # is pi r^2 exactly (every rollout's disk lies inside B_t, inflated by r)
    want_self = cfg.normalisation == "self" and not disk
    if want_self:
        cov_field = cover if cover is not None else torch.ones_like(f)
        fC = torch.stack((f, cov_field), dim=1)
    else:
        fC = f.unsqueeze(1)  # (Ta, C, H, W)

    # rollout positions in grid coordinates
    qx = pos_t[..., 0] - ctr[:, 0:1]
    qy = pos_t[..., 1] - ctr[:, 1:2]
    cs2, sn2 = cs.view(-1, 1), sn.view(-1, 1)
    v1 = cs2 * qx + sn2 * qy
    v2 = -sn2 * qx + cs2 * qy

    if not disk and cfg.grid_eval == "direct":
        # the cell integrals relative to each rollout position: no interpolation
        f64 = torch.float64
        ar1 = torch.arange(H + 1, device=dev, dtype=f64)
        ar2 = torch.arange(W + 1, device=dev, dtype=f64)
        edges1 = (-e1.view(-1, 1) + ar1 * h1.view(-1, 1)).to(dt)
        edges2 = (-e2.view(-1, 1) + ar2 * h2.view(-1, 1)).to(dt)
        A1 = _erf_kernel_matrix(v1, edges1, L, lam[:, 0])  # (Ta, K, H)
        A2 = _erf_kernel_matrix(v2, edges2, L, lam[:, 1])  # (Ta, K, W)
        vals = ((A1.unsqueeze(1) @ fC) * A2.unsqueeze(1)).sum(-1)  # (Ta, C, K)
    else:
        up = int(cfg.grid_upsample)
        if not disk:
            # erf = box (x) Gaussian: the footprint integral is a 4-corner difference of the
            # cumulative ("summed-area") field of f * N(0, Sigma_p), evaluated on the cell-corner
            # lattice by two batched matmuls and interpolated bilinearly. For Sigma_p = 0 the
            # cumulative of a piecewise-constant f is piecewise bilinear on that lattice, so
            # the interpolation is exact (= ``direct``); otherwise it is smooth.
            # (float32 suffices: |cumulative| <= a few m and the entries are O(h); checked
            # against float64 to 1e-7 on the risk)
            # Lattice ``up`` times finer than the cells along an axis whose kernel is smooth
            # (lam > 0), the cell corners themselves along a box axis (exact there).
            up1 = up if float(lam[:, 0].max()) > 0 else 1
            up2 = up if float(lam[:, 1].max()) > 0 else 1
            P1 = _cumulative_matrix(H, up1, h1, lam[:, 0])  # (Ta, up1 H + 1, H)
            P2 = _cumulative_matrix(W, up2, h2, lam[:, 1])  # (Ta, up2 W + 1, W)
            Cum = P1.unsqueeze(1) @ fC @ P2.transpose(1, 2).unsqueeze(1)  # (Ta, C, up1 H + 1, up2 W + 1)
            g1 = (h1 / up1).view(-1, 1)
            g2 = (h2 / up2).view(-1, 1)
            i_hi = (v1 + L + e1.view(-1, 1)) / g1
            i_lo = (v1 - L + e1.view(-1, 1)) / g1
            j_hi = (v2 + L + e2.view(-1, 1)) / g2
            j_lo = (v2 - L + e2.view(-1, 1)) / g2
            vals = _footprint_integral(Cum, torch.stack((i_hi, i_lo), 1), torch.stack((j_hi, j_lo), 1))
        else:
            # disk: exact cell-area kernels for the up x up sub-cell output shifts, by FFT.
            # Circular convolution with only PAD cells of zero padding: wrap-around reaches
            # the output nodes within (kernel half-width - PAD) cells of the grid's edge, and
            # no rollout is there (they are >= r + grid_h_max inside the grid).
            m1 = int(math.ceil(r / float(h1.min()) + 1.0))
            m2 = int(math.ceil(r / float(h2.min()) + 1.0))
            N1, N2 = _fft_size(max(H + _FFT_PAD, 2 * m1 + 1)), _fft_size(max(W + _FFT_PAD, 2 * m2 + 1))
            F = torch.fft.rfft2(fC, s=(N1, N2))[:, :, None, None]  # (Ta, C, 1, 1, N1, N2 // 2 + 1)
            spec = F.new_empty(Ta, F.shape[1], up, up, N1, F.shape[-1])
            for a, b, kspec in _disk_spectra(k1, k2, m1, m2, N1, N2, r, up, h1, h2):  # kspec (up, up, N1, N2 // 2 + 1)
                torch.mul(F[a:b], kspec, out=spec[a:b])
            # irfft2 as its two passes (c2c over rows, then c2r): the same arithmetic,
            # bitwise equal, and 3x faster in float32 on torch's CPU backend, whose fused
            # multi-dim c2r copies its input. The c2r pass runs only on the node rows the
            # interpolation reads (each row's transform is independent: the same numbers):
            # the rollouts fill ~15 % of the grid, whose margins hold the pedestrians within
            # r of them.
            i0, wi = _lerp_index((v1 + e1.view(-1, 1)) / (h1 / up).view(-1, 1) - 0.5, up, H)
            j0, wj = _lerp_index((v2 + e2.view(-1, 1)) / (h2 / up).view(-1, 1) - 0.5, up, W)
            row0 = torch.floor(i0.amin(dim=1) / up)  # (Ta,) first node row read
            R = int((torch.floor((i0.amax(dim=1) + 1) / up) - row0).max()) + 1
            rows = (row0.long().view(-1, 1) + torch.arange(R, device=dev)).clamp_(max=N1 - 1)  # (Ta, R)
            cols = torch.fft.ifft(spec, dim=-2)  # (Ta, C, up, up, N1, N2 // 2 + 1)
            cols = cols.gather(4, rows.view(Ta, 1, 1, 1, R, 1).expand(*cols.shape[:4], R, cols.shape[-1]))
            Jsub = torch.fft.irfft(cols, n=N2, dim=-1)  # (Ta, C, up, up, R, N2): node row0 + n at index n
            vals = _bilinear_sublattice(Jsub, i0, wi, j0, wj, up, row0)  # (Ta, C, K)
    I = vals[:, 0].clamp(min=0.0)
    D = vals[:, 1] if want_self else None
    return I, D, h1, h2


def _pack(terms: torch.Tensor, sel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Repack terms (Ta, Nr, 6) keeping the entries with sel (Ta, Nr) true, packed first:
    (Ta, Ns, 6) and their valid mask (Ta, Ns). On a CPU one compiled pass (the same copies
    in the same order)."""
    if cpu_pass(terms):
        sel_np = sel.contiguous().numpy()
        Ns = int(sel_np.sum(axis=1).max()) if sel_np.size else 0
        out = terms.new_empty(terms.shape[0], Ns, terms.shape[2])
        pv = torch.empty(terms.shape[0], Ns, dtype=torch.bool)
        _pack_rows_cpu(terms.contiguous().numpy(), sel_np, out.numpy(), pv.numpy())
        return out, pv
    return _pack_torch(terms, sel)


def _pack_torch(terms: torch.Tensor, sel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    order, pv = _packing(sel)
    return torch.gather(terms, 1, order.unsqueeze(-1).expand(-1, -1, terms.shape[-1])), pv


def _bucket_ped_terms(peds: PedGaussians, rel_a: torch.Tensor, ta: torch.Tensor, ctr, cs, sn):
    """The relevant pedestrians of each step of a bucket, packed first, and their grid
    terms: (terms (Ta, Nr, 6) as ``_ped_terms``, valid (Ta, Nr)); rel_a (Ta, N) bool, ta
    (Ta,) the steps. On a CPU in float32 the gather and the float32 arithmetic of the
    terms are one compiled pass (``_ped_terms_cpu``: the same operations in the same
    order) and torch takes the logarithm of the gathered norms; identical results."""
    if cpu_pass(ctr):
        sel = rel_a.contiguous().numpy()
        Nr = int(sel.sum(axis=1).max()) if sel.size else 0
        Ta = sel.shape[0]
        terms = ctr.new_empty(Ta, Nr, 6)
        norm = ctr.new_empty(Ta, Nr)
        pv = torch.empty(Ta, Nr, dtype=torch.bool)
        fields = (peds.mean, peds.lam, peds.cos, peds.sin, peds.norm, ctr, cs, sn)
        _ped_terms_cpu(*(f.contiguous().numpy() for f in fields), sel, ta.numpy(), terms.numpy(), norm.numpy(),
                       pv.numpy())
        terms[..., 5] = torch.log(norm)
        return terms, pv
    return _bucket_ped_terms_torch(peds, rel_a, ta, ctr, cs, sn)


def _bucket_ped_terms_torch(peds: PedGaussians, rel_a: torch.Tensor, ta: torch.Tensor, ctr, cs, sn):
    g, pv = _gather_peds(peds, rel_a, ta)
    return _ped_terms(g, ctr, cs, sn), pv


def grid_risk(cfg, positions: torch.Tensor, robot_cov: torch.Tensor, peds: PedGaussians, info: dict | None = None) -> torch.Tensor:
    """positions (K, T, 2), robot_cov (T, 2, 2) -> P_hat (K, T). ``info`` (optional
    dict) receives the per-step grid geometry (steps, h1, h2, n1, n2, theta, cells)."""
    K, T, _ = positions.shape
    dev, dt = positions.device, positions.dtype
    cg = CollisionGeometry.from_config(cfg)
    disk = cg.region == "disk"
    r, L = (cg.radius, None) if disk else (None, cg.half)
    out = positions.new_zeros(T, K)
    if peds.n == 0:
        return out.transpose(0, 1)
    lo, hi = rollout_boxes(positions, cg.inflate)
    rel = box_relevance(lo, hi, peds.mean, peds.sd_max, cfg.relevance_sigmas)  # (T, N)
    ta_all = rel.any(dim=1).nonzero().squeeze(1)
    if ta_all.numel() == 0:
        return out.transpose(0, 1)
    ctr_all = 0.5 * (lo + hi)
    half_all = 0.5 * (hi - lo)
    lam_all, cs_all, sn_all = cg.kernel_frame(robot_cov)
    e1_all = cs_all.abs() * half_all[:, 0] + sn_all.abs() * half_all[:, 1]  # rotated bounding box
    e2_all = sn_all.abs() * half_all[:, 0] + cs_all.abs() * half_all[:, 1]
    if disk:
        # every rollout's disk lies inside B_t, so int_B = int_R2; the output nodes that the
        # interpolation uses sit up to half a cell off the rollout, and their disks must not
        # be cut by the grid's edge (that lost 0.25 % for a rollout on the box boundary)
        e1_all = e1_all + cfg.grid_h_max
        e2_all = e2_all + cfg.grid_h_max
    n1_req, n2_req = _cell_rule(cfg, rel[ta_all], peds.sd_min.transpose(0, 1)[ta_all], e1_all[ta_all], e2_all[ta_all])
    pos_T = positions.transpose(0, 1)  # (T, K, 2)
    geo = {"steps": [], "h1": [], "h2": [], "n1": [], "n2": []}
    cells = 0
    for b in _buckets(n1_req, n2_req):
        ta = ta_all[b]
        H, W = int(n1_req[b].max()), int(n2_req[b].max())
        if H * W > cfg.grid_max_cells:  # steps of different aspect ratios in one bucket
            s = math.sqrt(cfg.grid_max_cells / (H * W))
            H, W = max(2, int(H * s)), max(2, int(W * s))
        take = lambda a: a.index_select(0, ta)  # noqa: E731 - (index_select: a plain copy, faster than a[ta])
        half = take(half_all)
        I, D, h1, h2 = _grid_block(
            cfg, disk, L, r, H, W, take(ctr_all), half, take(lam_all), take(cs_all), take(sn_all),
            take(e1_all), take(e2_all), take(pos_T), peds, take(rel), ta,
        )
        # disk kernel: D is None, int_B k = pi r^2 = M, so M I / D = I
        P = cg.normalise(I, (4.0 * half[:, 0] * half[:, 1]).view(-1, 1), D)
        out.index_copy_(0, ta, P.to(dt))
        cells += int(ta.numel()) * H * W
        geo["steps"].append(ta)
        geo["h1"].append(h1)
        geo["h2"].append(h2)
        geo["n1"].append(torch.full_like(ta, H))
        geo["n2"].append(torch.full_like(ta, W))
    if info is not None:
        order = torch.argsort(torch.cat(geo["steps"]))
        info.update({k: torch.cat(v)[order] for k, v in geo.items()})
        info.update(theta=torch.atan2(sn_all, cs_all)[info["steps"]], cells=cells)
    return out.transpose(0, 1).contiguous()
