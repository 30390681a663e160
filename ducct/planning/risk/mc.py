"""The paper's Monte Carlo estimator (Sec. IV-C, eq:collision_est), chunked.

Per step t, N_MC points uniform in the rollout box B_t (spanned by all K rollout
positions, inflated by L = side/2, or by r for the disk kernel), shared by all rollouts.
With y_j = P_joint(x_j) k(x_j - p_k,t) and k the robot kernel:

* paper: P_hat = M / N sum_j y_j, M = int k (l^2 for the erf kernel, pi r^2 for the disk)
* area:  P_hat = A_t / N sum_j y_j (A_t the box area: the unbiased integral int_B P_joint k)
* self:  P_hat = M sum_j y_j / sum_j k_j (DRA: pi r^2 * mean of P_joint inside the disk)

Standard errors: the sample std of y (paper, area) and the delta-method std of the
ratio (self). The uniform draws for all steps are made at once from ``generator``
(so the result does not depend on ``mc_chunk``); the K x chunk kernel evaluations
are chunked over samples (the sums over a chunk are batched matmuls in the working
dtype, accumulated across chunks in float64).
"""

from __future__ import annotations

import torch

from ducct.planning.occupancy import LAM_FLOOR, box_occupancy_1d
from ducct.planning.risk.common import PedGaussians, rollout_boxes
from ducct.planning.risk.geometry import CollisionGeometry


def mc_risk(cfg, positions: torch.Tensor, robot_cov: torch.Tensor, peds: PedGaussians, generator: torch.Generator):
    """positions (K, T, 2), robot_cov (T, 2, 2) -> (p (K, T), stderr (K, T))."""
    K, T, _ = positions.shape
    dev, dt = positions.device, positions.dtype
    geo = CollisionGeometry.from_config(cfg)
    disk = geo.region == "disk"
    r, L, M = geo.radius, geo.half, geo.area
    lo, hi = rollout_boxes(positions, geo.inflate)  # (T, 2)
    ext = hi - lo
    area = (ext[:, 0] * ext[:, 1]).to(torch.float64)  # (T,)
    N = int(cfg.n_mc)
    u = torch.rand((T, N, 2), generator=generator, device=dev, dtype=dt)
    samples = lo.unsqueeze(1) + ext.unsqueeze(1) * u  # (T, N, 2)

    if not disk:
        lam, cs, sn = geo.kernel_frame(robot_cov)  # (T, 2), (T,)
        rot = lambda z: torch.stack((cs.view(T, 1) * z[..., 0] + sn.view(T, 1) * z[..., 1],
                                     -sn.view(T, 1) * z[..., 0] + cs.view(T, 1) * z[..., 1]), dim=-1)
        s_rot = rot(samples)  # (T, N, 2) principal frame of Sigma_p,t
        p_rot = rot(positions.transpose(0, 1))  # (T, K, 2)
        lam1 = lam[:, 0].view(T, 1, 1)
        lam2 = lam[:, 1].view(T, 1, 1)
    else:
        ctr = 0.5 * (lo + hi)  # (T, 2)
        samples_c = samples - ctr.unsqueeze(1)
        p_map = positions.transpose(0, 1) - ctr.unsqueeze(1)  # (T, K, 2) relative to the box centre
        p_sq = (p_map * p_map).sum(-1, keepdim=True)  # (T, K, 1)

    f64 = torch.float64
    Sy = torch.zeros(T, K, dtype=f64, device=dev)
    Sy2 = torch.zeros_like(Sy)
    Sk = torch.zeros_like(Sy)
    Sk2 = torch.zeros_like(Sy)
    Syk = torch.zeros_like(Sy)
    want_self = cfg.normalisation == "self"
    # erf kernel with both variances above the floor: work in units of sqrt(2 lam) so one
    # factor is erf(d + L') - erf(d - L'), d = (xi_sample - xi_rollout) / sqrt(2 lam),
    # computed in place; the factor 1/4 of eq:occ_closed_form is applied to the sums
    fast = not disk and bool((lam >= LAM_FLOOR).all())
    if fast:
        sc = torch.sqrt(2.0 * lam).view(T, 1, 2)  # (T, 1, 2)
        a_all = s_rot / sc  # (T, N, 2)
        b_all = p_rot / sc  # (T, K, 2)
        Ls = (L / sc).unsqueeze(-1)  # (T, 1, 2, 1)
    scale = 0.25 if fast else 1.0
    chunk = int(cfg.mc_chunk)
    for j0 in range(0, N, chunk):
        j1 = min(N, j0 + chunk)
        pj = geo.joint(samples[:, j0:j1], peds)  # (T, c)
        if disk:
            # |s - p|^2 = |s|^2 + |p|^2 - 2 p.s with coordinates relative to the box centre
            # (|.| <= a few m, so float32 resolves r^2 to ~1e-5 m^2): one batched matmul
            sc = samples_c[:, j0:j1]  # (T, c, 2)
            d2 = torch.baddbmm((sc * sc).sum(-1).unsqueeze(1), p_map, sc.transpose(1, 2), alpha=-2.0)
            k = (d2.add_(p_sq) <= r * r).to(dt)  # (T, K, c)
        elif fast:
            k = None
            for ax in range(2):
                d = a_all[:, None, j0:j1, ax] - b_all[:, :, ax, None]  # (T, K, c)
                e = torch.erf(d + Ls[:, :, ax])
                e.sub_(d.sub_(Ls[:, :, ax]).erf_())  # 2 g_ax
                k = e if k is None else k.mul_(e)  # 4 k
        else:
            xi = s_rot[:, None, j0:j1, :] - p_rot[:, :, None, :]  # (T, K, c, 2)
            k = box_occupancy_1d(xi[..., 0], L, lam1) * box_occupancy_1d(xi[..., 1], L, lam2)
        pjc = pj.unsqueeze(-1)  # (T, c, 1)
        Sy += torch.bmm(k, pjc).squeeze(-1).to(f64)
        kk = k * k
        Sy2 += torch.bmm(kk, pjc * pjc).squeeze(-1).to(f64)
        if want_self:
            Sk += k.sum(-1, dtype=f64)
            Sk2 += kk.sum(-1, dtype=f64)
            Syk += torch.bmm(kk, pjc).squeeze(-1).to(f64)
    if scale != 1.0:
        Sy *= scale
        Sk *= scale
        Sy2 *= scale * scale
        Sk2 *= scale * scale
        Syk *= scale * scale

    ybar = Sy / N
    var_y = ((Sy2 - Sy * ybar) / max(N - 1, 1)).clamp(min=0.0)
    if cfg.normalisation == "paper":
        p = M * ybar
        se = M * torch.sqrt(var_y / N)
    elif cfg.normalisation == "area":
        p = area.view(T, 1) * ybar
        se = area.view(T, 1) * torch.sqrt(var_y / N)
    else:  # self: ratio estimator M * sum y / sum k
        kbar = Sk / N
        ok = kbar > 0
        kb = torch.where(ok, kbar, torch.ones_like(kbar))
        ratio = ybar / kb
        var_k = ((Sk2 - Sk * kbar) / max(N - 1, 1)).clamp(min=0.0)
        cov_yk = (Syk - Sy * kbar) / max(N - 1, 1)
        var_d = (var_y - 2.0 * ratio * cov_yk + ratio * ratio * var_k).clamp(min=0.0)
        p = torch.where(ok, M * ratio, torch.zeros_like(ratio))
        se = torch.where(ok, M / kb * torch.sqrt(var_d / N), torch.zeros_like(ratio))
    return p.clamp(min=0.0).to(dt).transpose(0, 1).contiguous(), se.to(dt).transpose(0, 1).contiguous()
