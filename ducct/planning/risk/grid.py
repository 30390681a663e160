"""Deterministic quadrature of the risk integral on a per-step grid (DESIGN Sec. 7).

For every step t the estimators need I_t(p) = int_{B_t} P_joint(x) k_t(x - p) dx at the
K rollout positions p = p_{k,t} (k_t: the robot kernel, shared by all rollouts at t).
``grid`` evaluates it as follows, batched over the steps that have a relevant
pedestrian (no Python loop over t):

1. Frame. For the erf kernel the grid is aligned with the principal axes of
   Sigma_{p,t} (the map frame when Sigma_p is isotropic or zero), so the kernel is a
   product of two 1-D kernels. It covers the rotated bounding box of the map-frame
   rollout box B_t (the same box the MC samples, inflated by L or r). For the disk
   kernel (DRA: deterministic robot) the grid is the map-aligned box itself.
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
   box kernel misplaces the footprint edge by up to h/2): erf kernel -> the closed-form
   cell integral of the 1-D erf kernel (antiderivative of erf) in a symmetric Toeplitz
   matrix per axis, so the separable convolution is two batched matmuls
   G1 f G2^T (cost T (H^2 W + H W^2)); disk kernel -> the exact area of the disk
   intersected with each cell (closed form), convolved by FFT (the disk is not
   separable; FFT keeps it O(T H W log) instead of O(T H W r^2 / h^2)).
5. Evaluation. ``interp``: bilinear interpolation of the convolved field at the rollout
   positions (cost independent of K; error O(h^2)). ``direct`` (erf kernel): the cell
   integrals are taken relative to each rollout position instead of the grid nodes,
   I = sum_m f_m int_{cell m} k(x - p_k) dx, i.e. the same quadrature without the
   interpolation step (cost T K H W, one batched matmul).
6. Normalisation as ``mc`` (paper M/A_t * I, area I, self M * I / (same with f = coverage)).
"""

from __future__ import annotations

import math

import torch

from ducct.planning.occupancy import box_kernel_antiderivative, principal_frame
from ducct.planning.risk.common import PedGaussians, box_relevance, rollout_boxes


def _trapezoid_cdf(d: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """CDF at d of U(-a/2, a/2) + U(-b/2, b/2) (the projection of an a x b cell)."""
    amax = torch.maximum(a, b)
    bmin = torch.minimum(a, b).clamp(min=1e-12)
    u = d + 0.5 * (amax + bmin)
    den = 2.0 * amax * bmin
    rise = u * u / den
    flat = (u - 0.5 * bmin) / amax
    fall = 1.0 - (amax + bmin - u) ** 2 / den
    out = torch.where(u < bmin, rise, torch.where(u <= amax, flat, fall))
    out = torch.where(u <= 0, torch.zeros_like(out), out)
    return torch.where(u >= amax + bmin, torch.ones_like(out), out)


def _slab_fraction(x: torch.Tensor, half: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Fraction of a cell centred at x (projected widths a, b) inside |x| <= half."""
    return (_trapezoid_cdf(half - x, a, b) - _trapezoid_cdf(-half - x, a, b)).clamp(0.0, 1.0)


def _toeplitz_erf(n: int, h: torch.Tensor, L: float, lam: torch.Tensor) -> torch.Tensor:
    """G (Ta, n, n), G[i, m] = int over cell m of g(x - u_i) dx, g the 1-D erf kernel
    with variance lam (Ta,), uniform cells of width h (Ta,). Float64."""
    d = torch.arange(-(n - 1), n, device=h.device, dtype=torch.float64)  # offsets m - i
    hh = h.to(torch.float64).unsqueeze(1)
    ll = lam.to(torch.float64).unsqueeze(1)
    taps = box_kernel_antiderivative((d + 0.5) * hh, L, ll) - box_kernel_antiderivative((d - 0.5) * hh, L, ll)
    idx = torch.arange(n, device=h.device)
    return taps[:, idx.view(1, n) - idx.view(n, 1) + (n - 1)]  # [i, m] -> offset m - i


def _disk_taps(m1: int, m2: int, h1: torch.Tensor, h2: torch.Tensor, r: float) -> torch.Tensor:
    """(Ta, 2 m1 + 1, 2 m2 + 1): area of the disk |x| <= r in the cell at offset (d1 h1, d2 h2).
    The signed quadrant areas are evaluated once on the lattice of cell corners and
    differenced (inclusion-exclusion), float64."""
    from ducct.planning.occupancy import _quadrant_disk_area

    dev = h1.device
    c1 = torch.arange(-m1, m1 + 2, device=dev, dtype=torch.float64).view(1, -1, 1) - 0.5
    c2 = torch.arange(-m2, m2 + 2, device=dev, dtype=torch.float64).view(1, 1, -1) - 0.5
    Qc = _quadrant_disk_area(c1 * h1.to(torch.float64).view(-1, 1, 1), c2 * h2.to(torch.float64).view(-1, 1, 1), r)
    return Qc[:, 1:, 1:] - Qc[:, :-1, 1:] - Qc[:, 1:, :-1] + Qc[:, :-1, :-1]


def _bilinear(J: torch.Tensor, fi: torch.Tensor, fj: torch.Tensor, n1: torch.Tensor, n2: torch.Tensor) -> torch.Tensor:
    """J (Ta, C, H, W) at fractional node indices fi, fj (Ta, K) -> (Ta, C, K)."""
    Ta, C, H, W = J.shape
    i0 = torch.minimum(fi.floor().clamp(min=0), (n1 - 2).clamp(min=0).view(-1, 1).to(fi.dtype))
    j0 = torch.minimum(fj.floor().clamp(min=0), (n2 - 2).clamp(min=0).view(-1, 1).to(fj.dtype))
    wi = (fi - i0).clamp(0.0, 1.0).unsqueeze(1)
    wj = (fj - j0).clamp(0.0, 1.0).unsqueeze(1)
    i0 = i0.long()
    j0 = j0.long()
    flat = J.reshape(Ta, C, H * W)

    def at(ii, jj):
        idx = (ii * W + jj).unsqueeze(1).expand(Ta, C, -1)
        return flat.gather(2, idx)

    i1 = (i0 + 1).clamp(max=H - 1)
    j1 = (j0 + 1).clamp(max=W - 1)
    return (1 - wi) * ((1 - wj) * at(i0, j0) + wj * at(i0, j1)) + wi * ((1 - wj) * at(i1, j0) + wj * at(i1, j1))


def _gather_peds(peds: PedGaussians, sel: torch.Tensor, ta: torch.Tensor) -> tuple[PedGaussians, torch.Tensor] | tuple[None, None]:
    """Pedestrians with sel (Ta, N) true, packed first: fields (Ta, Nr), valid mask (Ta, Nr)."""
    counts = sel.sum(dim=1)
    Nr = int(counts.max()) if sel.numel() else 0
    if Nr == 0:
        return None, None
    order = torch.argsort((~sel).to(torch.int8), dim=1, stable=True)[:, :Nr]
    pv = torch.arange(Nr, device=sel.device).view(1, -1) < counts.view(-1, 1)
    return peds.select(order, ta.view(-1, 1).expand(-1, Nr)), pv


def _one_minus_on_grid(g: PedGaussians, pv: torch.Tensor, ctr, cs, sn, u1, u2, separable: bool) -> torch.Tensor:
    """prod_o (1 - min(1, N(x; mu_o, Sigma_o))) (Ta, H, W) at the grid nodes.

    A node is x = ctr + R(theta) (u1_i, u2_j); in pedestrian o's principal frame
    xi = V_o^T (x - mu_o) is affine in (u1_i, u2_j), so the log-density is
    log(norm) - q/2 = A_i + B_j + C_i u2_j: a rank-3 batched matmul instead of a dozen
    elementwise passes over (Ta, Nr, H, W). ``separable``: all these pedestrians'
    precision matrices are diagonal in the grid frame (e.g. isotropic Sigma_o), then
    C_i is constant and the density is an outer product exp(A_i) exp(B_j): the
    exponentials cost O(H + W) per pedestrian instead of O(H W).
    Padded pedestrians get log(norm) = -1e30 (density 0)."""
    Ta, Nr = g.cos.shape
    H, W = u1.shape[1], u2.shape[1]
    c_o, s_o = g.cos, g.sin
    cs2, sn2 = cs.view(-1, 1), sn.view(-1, 1)
    dmx = ctr[:, 0:1] - g.mean[..., 0]
    dmy = ctr[:, 1:2] - g.mean[..., 1]
    # node offset from ctr in the map frame = (cs u1 - sn u2, sn u1 + cs u2)
    a1 = c_o * cs2 + s_o * sn2  # d xi1 / d u1
    b1 = -c_o * sn2 + s_o * cs2  # d xi1 / d u2
    a2 = -s_o * cs2 + c_o * sn2
    b2 = s_o * sn2 + c_o * cs2
    x10 = c_o * dmx + s_o * dmy
    x20 = -s_o * dmx + c_o * dmy
    il1 = (1.0 / g.lam[..., 0]).unsqueeze(-1)
    il2 = (1.0 / g.lam[..., 1]).unsqueeze(-1)
    P1 = x10.unsqueeze(-1) + a1.unsqueeze(-1) * u1.unsqueeze(1)  # (Ta, Nr, H)
    P2 = x20.unsqueeze(-1) + a2.unsqueeze(-1) * u1.unsqueeze(1)
    lognorm = torch.where(pv, torch.log(g.norm), torch.full_like(g.norm, -1e30)).unsqueeze(-1)
    A = lognorm - 0.5 * (P1 * P1 * il1 + P2 * P2 * il2)  # (Ta, Nr, H)
    Bq = -0.5 * (b1.unsqueeze(-1) ** 2 * il1 + b2.unsqueeze(-1) ** 2 * il2) * (u2 * u2).unsqueeze(1)  # (Ta, Nr, W)
    if separable:
        c0 = -(x10.unsqueeze(-1) * b1.unsqueeze(-1) * il1 + x20.unsqueeze(-1) * b2.unsqueeze(-1) * il2)  # (Ta, Nr, 1)
        E1 = A.exp().reshape(Ta * Nr, H, 1)
        E2 = (Bq + c0 * u2.unsqueeze(1)).exp().reshape(Ta * Nr, 1, W)
        one = E1.new_ones(1, 1, 1)
        om = torch.baddbmm(one, E1, E2, alpha=-1.0)  # 1 - p, one pass
    else:
        C = -(P1 * b1.unsqueeze(-1) * il1 + P2 * b2.unsqueeze(-1) * il2)  # (Ta, Nr, H)
        left = torch.stack((A, torch.ones_like(A), C), dim=-1).reshape(Ta * Nr, H, 3)
        right = torch.stack((torch.ones_like(Bq), Bq, u2.unsqueeze(1).expand_as(Bq)), dim=-2).reshape(Ta * Nr, 3, W)
        om = torch.bmm(left, right).exp_().neg_().add_(1.0)
    om = om.clamp_(min=0.0).view(Ta, Nr, H, W)
    return torch.prod(om, dim=1) if Nr > 1 else om[:, 0]


def _grid_separable_mask(g: PedGaussians, cs: torch.Tensor, sn: torch.Tensor) -> torch.Tensor:
    """(Ta, N') bool: pedestrian precision diagonal in the grid frame (rel. tol 1e-6)."""
    c_o, s_o = g.cos, g.sin
    cs2, sn2 = cs.view(-1, 1), sn.view(-1, 1)
    a1 = c_o * cs2 + s_o * sn2
    b1 = -c_o * sn2 + s_o * cs2
    a2 = -s_o * cs2 + c_o * sn2
    b2 = s_o * sn2 + c_o * cs2
    il1, il2 = 1.0 / g.lam[..., 0], 1.0 / g.lam[..., 1]
    m11 = a1 * a1 * il1 + a2 * a2 * il2
    m22 = b1 * b1 * il1 + b2 * b2 * il2
    m12 = a1 * b1 * il1 + a2 * b2 * il2
    return m12.abs() <= 1e-6 * torch.sqrt(m11 * m22)


def _cell_rule(cfg, rel_a: torch.Tensor, sd_min_all: torch.Tensor, e1: torch.Tensor, e2: torch.Tensor):
    """Required cells per axis (n1, n2) per active step (DESIGN Sec. 7 cell rule)."""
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
    h1 = 2.0 * e1 / H
    h2 = 2.0 * e2 / W
    ii = torch.arange(H, device=dev, dtype=dt)
    jj = torch.arange(W, device=dev, dtype=dt)
    u1 = -e1.view(-1, 1) + (ii + 0.5) * h1.view(-1, 1)  # (Ta, H) node coords in the grid frame, rel. to ctr
    u2 = -e2.view(-1, 1) + (jj + 0.5) * h2.view(-1, 1)  # (Ta, W)
    if disk:
        cover = None  # the map-aligned grid fits B_t exactly
    else:
        c3, s3 = cs.view(-1, 1, 1), sn.view(-1, 1, 1)
        dxm = c3 * u1.unsqueeze(2) - s3 * u2.unsqueeze(1)  # (Ta, H, W) map offsets from ctr
        dym = s3 * u1.unsqueeze(2) + c3 * u2.unsqueeze(1)
        hx1, hx2 = h1.view(-1, 1, 1), h2.view(-1, 1, 1)
        fx = _slab_fraction(dxm, half[:, 0].view(-1, 1, 1), hx1 * c3.abs(), hx2 * s3.abs())
        fy = _slab_fraction(dym, half[:, 1].view(-1, 1, 1), hx1 * s3.abs(), hx2 * c3.abs())
        cover = fx * fy

    # P_joint of the relevant pedestrians; separable ones (precision diagonal in the
    # grid frame) in O(H + W) exponentials each
    g, pv = _gather_peds(peds, rel_a, ta)
    sep = _grid_separable_mask(g, cs, sn) | ~pv
    om = None
    for flag in (True, False):
        sel = pv & (sep if flag else ~sep)
        if not bool(sel.any()):
            continue
        gs, pvs = (g, sel) if sel.shape[1] == 1 else _gather_sub(g, sel)
        part = _one_minus_on_grid(gs, pvs, ctr, cs, sn, u1, u2, separable=flag)
        om = part if om is None else om.mul_(part)
    f = om.neg_().add_(1.0)  # P_joint (Ta, H, W)
    if cover is not None:
        f = f.mul_(cover)
    want_self = cfg.normalisation == "self"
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
        b1e = -e1.view(-1, 1, 1) + torch.arange(H + 1, device=dev, dtype=dt).view(1, 1, -1) * h1.view(-1, 1, 1)
        b2e = -e2.view(-1, 1, 1) + torch.arange(W + 1, device=dev, dtype=dt).view(1, 1, -1) * h2.view(-1, 1, 1)
        A1 = torch.diff(box_kernel_antiderivative(b1e - v1.unsqueeze(2), L, lam[:, 0].view(-1, 1, 1)), dim=2)  # (Ta, K, H)
        A2 = torch.diff(box_kernel_antiderivative(b2e - v2.unsqueeze(2), L, lam[:, 1].view(-1, 1, 1)), dim=2)  # (Ta, K, W)
        vals = ((A1.unsqueeze(1) @ fC) * A2.unsqueeze(1)).sum(-1)  # (Ta, C, K)
    else:
        if not disk:
            G1 = _toeplitz_erf(H, h1, L, lam[:, 0]).to(dt)
            G2 = _toeplitz_erf(W, h2, L, lam[:, 1]).to(dt)
            J = G1.unsqueeze(1) @ fC @ G2.transpose(1, 2).unsqueeze(1)
        else:
            m1 = min(H - 1, int(math.ceil(r / float(h1.min()) + 0.5)))
            m2 = min(W - 1, int(math.ceil(r / float(h2.min()) + 0.5)))
            taps = _disk_taps(m1, m2, h1, h2, r).to(dt)  # (Ta, 2m1+1, 2m2+1)
            shp = (H + 2 * m1, W + 2 * m2)
            spec = torch.fft.rfft2(fC, s=shp) * torch.fft.rfft2(taps, s=shp).unsqueeze(1)
            J = torch.fft.irfft2(spec, s=shp)[..., m1 : m1 + H, m2 : m2 + W]
        fi = (v1 + e1.view(-1, 1)) / h1.view(-1, 1) - 0.5
        fj = (v2 + e2.view(-1, 1)) / h2.view(-1, 1) - 0.5
        n1 = torch.full((Ta,), H, device=dev, dtype=torch.long)
        n2 = torch.full((Ta,), W, device=dev, dtype=torch.long)
        vals = _bilinear(J.contiguous(), fi, fj, n1, n2)  # (Ta, C, K)
    I = vals[:, 0].clamp(min=0.0)
    D = vals[:, 1] if want_self else None
    return I, D, h1, h2


def _gather_sub(g: PedGaussians, sel: torch.Tensor) -> tuple[PedGaussians, torch.Tensor]:
    """Repack the (Ta, Nr) gathered pedestrians keeping those with sel true."""
    counts = sel.sum(dim=1)
    Ns = int(counts.max())
    order = torch.argsort((~sel).to(torch.int8), dim=1, stable=True)[:, :Ns]
    pv = torch.arange(Ns, device=sel.device).view(1, -1) < counts.view(-1, 1)
    take = lambda a: torch.gather(a, 1, order) if a.dim() == 2 else torch.gather(a, 1, order.unsqueeze(-1).expand(-1, -1, a.shape[-1]))
    return PedGaussians(take(g.mean), take(g.lam), take(g.cos), take(g.sin), take(g.norm)), pv


def grid_risk(cfg, positions: torch.Tensor, robot_cov: torch.Tensor, peds: PedGaussians, info: dict | None = None) -> torch.Tensor:
    """positions (K, T, 2), robot_cov (T, 2, 2) -> P_hat (K, T). ``info`` (optional
    dict) receives the per-step grid geometry (steps, h1, h2, n1, n2, theta, cells)."""
    K, T, _ = positions.shape
    dev, dt = positions.device, positions.dtype
    disk = cfg.kernel == "disk"
    if disk:
        r, L = cfg.l_combined, None
        inflate, M = r, math.pi * r * r
    else:
        r, L = None, 0.5 * cfg.side
        inflate, M = L, cfg.side**2
    out = positions.new_zeros(T, K)
    if peds.n == 0:
        return out.transpose(0, 1)
    lo, hi = rollout_boxes(positions, inflate)
    rel = box_relevance(lo, hi, peds.mean, peds.sd_max, cfg.relevance_sigmas)  # (T, N)
    ta_all = rel.any(dim=1).nonzero().squeeze(1)
    if ta_all.numel() == 0:
        return out.transpose(0, 1)
    ctr_all = 0.5 * (lo + hi)
    half_all = 0.5 * (hi - lo)
    if disk:
        lam_all = positions.new_zeros(T, 2)
        cs_all = positions.new_ones(T)
        sn_all = positions.new_zeros(T)
    else:
        lam_all, cs_all, sn_all = principal_frame(robot_cov)
    e1_all = cs_all.abs() * half_all[:, 0] + sn_all.abs() * half_all[:, 1]  # rotated bounding box
    e2_all = sn_all.abs() * half_all[:, 0] + cs_all.abs() * half_all[:, 1]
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
        I, D, h1, h2 = _grid_block(
            cfg, disk, L, r, H, W, ctr_all[ta], half_all[ta], lam_all[ta], cs_all[ta], sn_all[ta],
            e1_all[ta], e2_all[ta], pos_T[ta], peds, rel[ta], ta,
        )
        if cfg.normalisation == "paper":
            A_t = (4.0 * half_all[ta, 0] * half_all[ta, 1]).view(-1, 1)
            P = M / A_t * I
        elif cfg.normalisation == "area":
            P = I
        else:
            ok = D > 1e-12
            P = torch.where(ok, M * I / torch.where(ok, D, torch.ones_like(D)), torch.zeros_like(I))
        out[ta] = P.to(dt)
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
