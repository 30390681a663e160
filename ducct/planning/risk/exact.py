"""``model=exact`` (issue 7): per-pedestrian collision probability with both uncertainties.

The robot position is N(p_hat_{k,t}, Sigma_{p,t}), pedestrian o's centre N(mu_{o,t},
Sigma_{o,t}), independent; their difference z = x_o - p ~ N(m, S) with m = mu - p_hat,
S = Sigma_o + Sigma_p. The collision probability of pedestrian o is P_o = P(z in region):

* ``square`` (side from ``footprint``, axes = principal frame of Sigma_{p,t}, as in
  eq:occ_closed_form). If S is diagonal in that frame (Sigma_o isotropic, or sharing
  Sigma_p's axes, or Sigma_p isotropic with Sigma_o ... any S whose off-diagonal there is
  below 1e-6 of its diagonal) the erf product is exact. Otherwise an exact 1-D
  reduction (no approximation beyond quadrature): in the principal frame of S (w_a along
  its minor axis, w_b along its major axis, independent),
      P = int N(w_a; mu_a, s_a^2) P(w_b in chord(w_a)) dw_a,
  the chord of the rotated square being an interval with piecewise-linear ends; the
  outer integral is split at the square's corners into 3 smooth pieces, each clipped
  to mu_a +- 6 s_a and done with ``exact_nodes``-point Gauss-Legendre. Integrating
  along the minor axis keeps the inner term smooth for thin ellipses.
* ``disk`` of radius R = l_robot + l_person. Isotropic S = s^2 I: P is the CDF of a
  non-central chi^2 with 2 dof, P = ncx2.cdf(R^2/s^2, 2, |m|^2/s^2), evaluated as the
  radial integral int_0^R (rho/s^2) exp(-(rho-a)^2/2s^2) i0e(a rho/s^2) d rho (a = |m|)
  by Gauss-Legendre on [a - 6s, a + 6s] cap [0, R] (smooth integrand; i0e is the
  exponentially scaled Bessel function, so nothing overflows). The model reads it from a
  per-std table with cubic Hermite interpolation (``ncx2_disk_table``, error < 3e-7):
  the K x Gauss-Hermite queries of one (pedestrian, step) pair share s. General S: the same 1-D
  reduction as the square with the chord +-sqrt(R^2 - w_a^2), substituted
  w_a = R sin(phi) so the square-root end points become smooth.

Zero / degenerate covariances (std < 1e-5 m) become indicators (interval_prob), never
NaN. Joint: given the robot position p the pedestrians' collision events are
independent, so P_hat = E_p[1 - prod_o (1 - P_o(p))], P_o(p) under Sigma_o alone. With a
deterministic robot, or one relevant pedestrian, this is 1 - prod_o (1 - P_o) with P_o
under S (closed above). Otherwise (issue 11) the expectation over N(p_hat, Sigma_p) is an
``exact_robot_nodes`` x ``exact_robot_nodes`` Gauss-Hermite tensor rule in Sigma_p's
principal frame (0: the independent approximation 1 - prod_o (1 - P_o) with P_o under S,
which ignores the coupling through the shared robot position). Remaining error, measured
against a float64 brute-force sampler (400k draws, 40 scenes of 2-4 pedestrians with
stds 0.08-0.5 m, robot stds 0.05-0.3 m, region 0.8 m): independent max |err| 0.050 square
/ 0.044 disk, mean 0.010 / 0.014; 3 x 3 nodes max 0.064 / 0.017, mean 0.0043 / 0.0018;
4 x 4 (default) max 0.047 / 0.0038, mean 0.0026 / 0.0007; 5 x 5 max 0.038 / 0.0019,
mean 0.0018 / 0.0004. The square's largest errors come from pedestrians much sharper
than the robot spread (sd 0.08 m against 0.29 m), where P_o(p) has edges the rule
resolves slowly. Only the (k, t) entries with >= 2 pedestrians above
``exact_couple_tol`` are conditioned.
Cost O(K T N_o) (x nodes for non-diagonal pairs, x n^2 on the conditioned entries);
pedestrians more than relevance_sigmas stds of S from the rollout box are skipped.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import torch

from ducct.planning.occupancy import interval_prob, principal_frame
from ducct.planning.risk.common import box_relevance, joint_from_log, rollout_boxes
from ducct.planning.risk.geometry import CollisionGeometry

SD_FLOOR = 1e-5  # [m]
CLIP_SIGMAS = 6.0
_CHUNK_ELEMS = 1 << 21


@lru_cache(maxsize=16)
def _gl_np(n: int):
    x, w = np.polynomial.legendre.leggauss(int(n))
    return x, w


def _gl(n: int, like: torch.Tensor):
    x, w = _gl_np(n)
    return torch.as_tensor(x, dtype=like.dtype, device=like.device), torch.as_tensor(w, dtype=like.dtype, device=like.device)


def _normal_pdf(x, mu, sd):
    z = (x - mu) / sd
    return torch.exp(-0.5 * z * z) / (sd * math.sqrt(2.0 * math.pi))


def ncx2_cdf_2dof_radial(a: torch.Tensor, s: torch.Tensor, R: float | torch.Tensor, nodes: int = 20) -> torch.Tensor:
    """P(|z| <= R) for z ~ N(m, s^2 I) in 2-D, a = |m| (broadcast): the non-central chi^2
    CDF ncx2.cdf(R^2/s^2, df=2, nc=a^2/s^2). s < 1e-5 -> indicator 1[a <= R]."""
    a, s = torch.broadcast_tensors(a, s)
    R = torch.as_tensor(R, dtype=a.dtype, device=a.device)
    ss = s.clamp(min=SD_FLOOR)
    lo = (a - CLIP_SIGMAS * ss).clamp(min=0.0)
    hi = torch.minimum(a + CLIP_SIGMAS * ss, R.expand_as(a))
    x, w = _gl(nodes, a)
    half = ((hi - lo) * 0.5).clamp(min=0.0)
    rho = (0.5 * (lo + hi)).unsqueeze(-1) + half.unsqueeze(-1) * x  # (..., n)
    s2 = (ss * ss).unsqueeze(-1)
    aa = a.unsqueeze(-1)
    f = rho / s2 * torch.exp(-0.5 * (rho - aa) ** 2 / s2) * torch.special.i0e(aa * rho / s2)
    p = (f * w).sum(-1) * half
    p = p.clamp(0.0, 1.0)
    return torch.where(s < SD_FLOOR, (a <= R).to(a.dtype), p)


RADIAL_TABLE = 128  # nodes per std of the isotropic-disk table (cubic Hermite error < 3e-7)


def ncx2_disk_table(a: torch.Tensor, s: torch.Tensor, R: float, nodes: int = 20, n_tab: int = RADIAL_TABLE) -> torch.Tensor:
    """``ncx2_cdf_2dof_radial`` for many distances a (M,) that share few stds s (M,).

    f_s(a) = P(|z| <= R), z ~ N(m, s^2 I), |m| = a, depends on a alone once s is fixed,
    and the exact model asks for it at K rollouts x Gauss-Hermite robot nodes per
    (pedestrian, step) pair. So per distinct s it is tabulated on n_tab uniform nodes of
    [max(0, R - 6 s), R + 6 s] (float64, the radial quadrature) with its closed-form
    derivative f'(a) = -(R / s^2) exp(-(a - R)^2 / 2 s^2) i1e(a R / s^2) (d/da of the
    Marcum Q function), and read by cubic Hermite interpolation: error <= max|f^(4)| D^4 / 384,
    D = 12 s / (n_tab - 1), i.e. < 3e-7 for n_tab = 128, where the direct form costs 20
    quadrature nodes x ~40 operations per query. Outside the range f is 1 or 0 to < 1e-8.
    s < 1e-5 -> the indicator, as the radial form."""
    out_dt = a.dtype
    f64 = torch.float64
    out = (a <= torch.as_tensor(R, dtype=out_dt)).to(f64)  # the indicator in the caller's precision
    smooth = s >= SD_FLOOR
    a, s = a.to(f64), s.to(f64)
    if bool(smooth.any()):
        a_q = a[smooth]
        s_u, inv = torch.unique(s[smooth], return_inverse=True)  # sorted: deterministic
        lo = (R - CLIP_SIGMAS * s_u).clamp(min=0.0)
        step = (R + CLIP_SIGMAS * s_u - lo) / (n_tab - 1)  # (U,)
        nodes_a = lo.view(-1, 1) + step.view(-1, 1) * torch.arange(n_tab, dtype=f64, device=a.device)  # (U, n_tab)
        s2 = s_u.view(-1, 1) ** 2
        f_tab = ncx2_cdf_2dof_radial(nodes_a, s_u.view(-1, 1).expand_as(nodes_a), R, nodes).reshape(-1)
        d_tab = (-(R / s2) * torch.exp(-0.5 * (nodes_a - R) ** 2 / s2) * torch.special.i1e(nodes_a * R / s2)).reshape(-1)
        u = ((a_q - lo[inv]) / step[inv]).clamp(0.0, n_tab - 1.0)
        j = u.floor().clamp(max=n_tab - 2)
        t = u - j
        flat = inv * n_tab + j.long()
        g0, g1 = d_tab[flat] * step[inv], d_tab[flat + 1] * step[inv]
        t2, t3 = t * t, t * t * t
        val = (2 * t3 - 3 * t2 + 1) * f_tab[flat] + (t3 - 2 * t2 + t) * g0 + (3 * t2 - 2 * t3) * f_tab[flat + 1] + (t3 - t2) * g1
        out[smooth] = val.clamp(0.0, 1.0)
    return out.to(out_dt)


def ncx2_cdf_2dof(x: torch.Tensor, nc: torch.Tensor, nodes: int = 20) -> torch.Tensor:
    """CDF of the non-central chi^2 distribution with 2 degrees of freedom."""
    x = torch.as_tensor(x)
    nc = torch.as_tensor(nc, dtype=x.dtype, device=x.device)
    return ncx2_cdf_2dof_radial(nc.clamp(min=0).sqrt(), torch.ones_like(nc), x.clamp(min=0).sqrt(), nodes)


def _quad_1d(m: torch.Tensor, S: torch.Tensor, region: str, L: float, R: float, fcs: torch.Tensor, fsn: torch.Tensor, nodes: int) -> torch.Tensor:
    """General-S probability of the region, exact up to quadrature.

    m (P, K, 2) relative means, S (P, 2, 2), fcs/fsn (P,) square axes. -> (P, K)."""
    lam, c, s = principal_frame(S)
    sa = lam[:, 1].sqrt().view(-1, 1)  # minor-axis std (outer)
    sb = lam[:, 0].sqrt().view(-1, 1)  # major-axis std (inner)
    e1x, e1y = c.view(-1, 1), s.view(-1, 1)  # major axis
    e2x, e2y = -e1y, e1x  # minor axis
    mu_a = e2x * m[..., 0] + e2y * m[..., 1]  # (P, K)
    mu_b = e1x * m[..., 0] + e1y * m[..., 1]
    x, w = _gl(nodes, m)
    sa_safe = sa.clamp(min=SD_FLOOR)
    blo = mu_a - CLIP_SIGMAS * sa_safe
    bhi = mu_a + CLIP_SIGMAS * sa_safe

    if region == "square":
        f1x, f1y = fcs.view(-1, 1), fsn.view(-1, 1)
        f2x, f2y = -f1y, f1x
        al = (f1x * e2x + f1y * e2y, f2x * e2x + f2y * e2y)  # (P, 1) coefficients of w_a
        be = (f1x * e1x + f1y * e1y, f2x * e1x + f2y * e1y)  # of w_b
        be = tuple(torch.where(b >= 0, b.clamp(min=1e-12), b.clamp(max=-1e-12)) for b in be)
        c3 = L * (al[0].abs() + al[1].abs())
        c2 = L * (al[0].abs() - al[1].abs()).abs()
        edges = (-c3, -c2, c2, c3)

        def chord(wa):  # -> lo, hi of w_b
            lo = torch.full_like(wa, -float("inf"))
            hi = torch.full_like(wa, float("inf"))
            for a_i, b_i in zip(al, be):
                a_i = a_i.unsqueeze(-1)
                b_i = b_i.unsqueeze(-1)
                t1 = (-L - a_i * wa) / b_i
                t2 = (L - a_i * wa) / b_i
                lo = torch.maximum(lo, torch.minimum(t1, t2))
                hi = torch.minimum(hi, torch.maximum(t1, t2))
            return lo, hi

        parts = []
        for p0, p1 in zip(edges[:-1], edges[1:]):
            a_ = torch.maximum(p0.expand_as(blo), blo)
            b_ = torch.minimum(p1.expand_as(bhi), bhi)
            half = ((b_ - a_) * 0.5).clamp(min=0.0).unsqueeze(-1)
            wa = (0.5 * (a_ + b_)).unsqueeze(-1) + half * x
            lo, hi = chord(wa)
            f = _normal_pdf(wa, mu_a.unsqueeze(-1), sa_safe.unsqueeze(-1)) * interval_prob(lo, hi, mu_b.unsqueeze(-1), sb.unsqueeze(-1), SD_FLOOR)
            parts.append((f * w * half).sum(-1))
        p = sum(parts)
        # degenerate minor axis: the outer Gaussian is a point mass at mu_a
        lo0, hi0 = chord(mu_a.unsqueeze(-1))
        inside = (mu_a.abs() <= c3)
        p0 = interval_prob(lo0.squeeze(-1), hi0.squeeze(-1), mu_b, sb.expand_as(mu_b), SD_FLOOR) * inside.to(m.dtype)
    else:  # disk, w_a = R sin(phi)
        a_ = torch.maximum(torch.full_like(blo, -R), blo).clamp(max=R)
        b_ = torch.minimum(torch.full_like(bhi, R), bhi).clamp(min=-R)
        ph0 = torch.asin((a_ / R).clamp(-1.0, 1.0))
        ph1 = torch.asin((b_ / R).clamp(-1.0, 1.0))
        half = ((ph1 - ph0) * 0.5).clamp(min=0.0).unsqueeze(-1)
        ph = (0.5 * (ph0 + ph1)).unsqueeze(-1) + half * x
        wa = R * torch.sin(ph)
        ch = R * torch.cos(ph)
        f = _normal_pdf(wa, mu_a.unsqueeze(-1), sa_safe.unsqueeze(-1)) * ch * interval_prob(-ch, ch, mu_b.unsqueeze(-1), sb.unsqueeze(-1), SD_FLOOR)
        p = (f * w * half).sum(-1)
        chord0 = torch.sqrt((R * R - mu_a * mu_a).clamp(min=0.0))
        p0 = interval_prob(-chord0, chord0, mu_b, sb.expand_as(mu_b), SD_FLOOR) * (mu_a.abs() <= R).to(m.dtype)
    p = torch.where((sa < SD_FLOOR).expand_as(p), p0, p)
    return p.clamp(0.0, 1.0)


def _pairwise(m, S, region, L, R, fcs, fsn, nodes):
    """Per-pair probabilities for m (P, K, 2), S (P, 2, 2) -> (P, K).

    Closed form where it is exact (square with S diagonal in the footprint frame);
    triples whose mean is more than 6 (largest) stds outside / inside the region are
    0 / 1 (error < 1e-8); the rest go through the radial ncx2 quadrature (disk,
    isotropic S) or the 1-D reduction (general S), gathered so the quadrature only
    runs where it matters."""
    P, K, _ = m.shape
    out = m.new_zeros(P, K)
    if P == 0:
        return out
    lam, _, _ = principal_frame(S)
    margin = CLIP_SIGMAS * lam[:, 0].sqrt().view(-1, 1)
    if region == "square":
        c, s = fcs, fsn
        a, b, d = S[:, 0, 0], 0.5 * (S[:, 0, 1] + S[:, 1, 0]), S[:, 1, 1]
        s11 = c * c * a + 2 * c * s * b + s * s * d  # S in the footprint frame
        s22 = s * s * a - 2 * c * s * b + c * c * d
        s12 = -c * s * a + (c * c - s * s) * b + c * s * d
        closed = s12.abs() <= 1e-6 * torch.sqrt((s11 * s22).clamp(min=0.0)) + 1e-14  # (P,)
        m1 = c.view(-1, 1) * m[..., 0] + s.view(-1, 1) * m[..., 1]
        m2 = -s.view(-1, 1) * m[..., 0] + c.view(-1, 1) * m[..., 1]
        sd1 = s11.clamp(min=0).sqrt().view(-1, 1)
        sd2 = s22.clamp(min=0).sqrt().view(-1, 1)
        prod = interval_prob(-L, L, m1, sd1, SD_FLOOR) * interval_prob(-L, L, m2, sd2, SD_FLOOR)
        out = torch.where(closed.view(-1, 1), prod, out)
        d_out = torch.stack(((m1.abs() - L).clamp(min=0), (m2.abs() - L).clamp(min=0)), -1).norm(dim=-1)
        d_in = L - torch.maximum(m1.abs(), m2.abs())
    else:
        closed = torch.zeros(P, dtype=torch.bool, device=m.device)
        dist = m.norm(dim=-1)
        d_out, d_in = dist - R, R - dist
    far = d_out > margin
    deep = d_in > margin
    open_ = ~closed.view(-1, 1) & ~far & ~deep  # (P, K) triples needing quadrature
    out = torch.where(~closed.view(-1, 1) & deep, torch.ones_like(out), out)
    if region == "disk":
        iso = (lam[:, 0] - lam[:, 1]) <= 1e-6 * (lam[:, 0] + lam[:, 1]) + 1e-14
        groups = (("radial", open_ & iso.view(-1, 1)), ("quad", open_ & ~iso.view(-1, 1)))
    else:
        groups = (("quad", open_),)
    for kind, mask in groups:
        pi, ki = mask.nonzero(as_tuple=True)
        n_sel = int(pi.numel())
        if n_sel == 0:
            continue
        per = max(1, _CHUNK_ELEMS // (nodes * 3))
        for i in range(0, n_sel, per):
            pp, kk = pi[i : i + per], ki[i : i + per]
            if kind == "radial":
                sd = (0.5 * (lam[pp, 0] + lam[pp, 1])).sqrt()
                val = ncx2_disk_table(m[pp, kk].norm(dim=-1), sd, R, nodes)
            else:
                val = _quad_1d(m[pp, kk].unsqueeze(1), S[pp], region, L, R, fcs[pp], fsn[pp], nodes)[:, 0]
            out[pp, kk] = val
    return out


def _pair_probs(positions, mean, S, rel, region, L, R, fcs, fsn, nodes) -> torch.Tensor:
    """P_o = P(x_o - p in region), z ~ N(mean - p, S), for the relevant pairs rel (T, N)
    (0 elsewhere): positions (K, T, 2), mean (N, T, 2), S (N, T, 2, 2), footprint axes
    fcs/fsn (T,) -> (T, N, K)."""
    K, T, _ = positions.shape
    N = int(mean.shape[0])
    t_idx, o_idx = rel.nonzero(as_tuple=True)
    m = mean[o_idx, t_idx].unsqueeze(1) - positions[:, t_idx].transpose(0, 1)  # (P, K, 2)
    probs = _pairwise(m, S[o_idx, t_idx], region, L, R, fcs[t_idx], fsn[t_idx], nodes)
    out = positions.new_zeros(T, N, K)  # unique (t, o) pairs: deterministic on any device
    out[t_idx, o_idx] = probs.clamp(0.0, 1.0)
    return out


@lru_cache(maxsize=16)
def _gh_np(n: int):
    """Gauss-Hermite tensor rule for N(0, I_2): nodes (n^2, 2), weights (n^2,), sum 1."""
    x, w = np.polynomial.hermite.hermgauss(int(n))
    X1, X2 = np.meshgrid(x, x, indexing="ij")
    W = np.outer(w, w) / math.pi
    return math.sqrt(2.0) * np.stack((X1.ravel(), X2.ravel()), -1), W.ravel()


def _conditioned(cfg, positions, robot_cov, mean, cov, probs, lam_p, fcs, fsn, region, L, R, nodes):
    """E_p[1 - prod_o (1 - P_o(p))] over N(p_hat, Sigma_p) for the (t, k) entries where
    >= 2 pedestrians have P_o > tol (probs (T, N, K) under S) and Sigma_p > 0; the
    pedestrians below tol enter as independent factors (1 - P_o), an error of at most
    their P_o times the coupling; entries with < 2 pedestrians above tol keep the
    independent product. -> (t_e, k_e, P_e) or None."""
    tol = float(cfg.exact_couple_tol)
    sig = probs > tol  # (T, N, K)
    multi = (sig.sum(dim=1) >= 2) & (lam_p[:, 0] >= SD_FLOOR**2).view(-1, 1)  # (T, K)
    t_e, k_e = multi.nonzero(as_tuple=True)
    E = int(t_e.numel())
    if E == 0:
        return None
    z_np, w_np = _gh_np(int(cfg.exact_robot_nodes))
    z = torch.as_tensor(z_np, dtype=positions.dtype, device=positions.device)  # (Q, 2)
    w = torch.as_tensor(w_np, dtype=positions.dtype, device=positions.device)
    sd = lam_p.sqrt()  # (T, 2)
    a, b = z[:, 0] * sd[:, 0:1], z[:, 1] * sd[:, 1:2]  # (T, Q) along Sigma_p's principal axes
    c, s = fcs.view(-1, 1), fsn.view(-1, 1)
    off = torch.stack((c * a - s * b, s * a + c * b), dim=-1)  # (T, Q, 2) map frame
    e_i, o_i = sig[t_e, :, k_e].nonzero(as_tuple=True)  # (e, o) pairs that enter the product
    tt = t_e[e_i]
    p_nodes = positions[k_e[e_i], tt].unsqueeze(1) + off[tt]  # (Pp, Q, 2)
    m = mean[o_i, tt].unsqueeze(1) - p_nodes
    pr = _pairwise(m, cov[o_i, tt], region, L, R, fcs[tt], fsn[tt], nodes)  # (Pp, Q), Sigma_o alone
    logs = positions.new_zeros(E, mean.shape[0], z.shape[0])  # unique (e, o): deterministic
    logs[e_i, o_i] = torch.log1p(-pr.clamp(0.0, 1.0))
    p_cond = (joint_from_log(logs.sum(dim=1)) * w).sum(-1)  # (E,)
    weak = torch.where(sig, torch.zeros_like(probs), probs)[t_e, :, k_e]  # (E, N) below tol
    log_weak = torch.log1p(-weak).sum(dim=1)
    return t_e, k_e, joint_from_log(torch.log1p(-p_cond) + log_weak), E, int(e_i.numel())


def exact_risk(cfg, positions: torch.Tensor, robot_cov: torch.Tensor, mean: torch.Tensor, cov: torch.Tensor, info: dict | None = None) -> torch.Tensor:
    """positions (K, T, 2), robot_cov (T, 2, 2), tube mean (N, T, 2), cov (N, T, 2, 2)
    -> P_hat (K, T).

    1 - prod_o (1 - P_o) with P_o under S = Sigma_o + Sigma_p (exact with a deterministic
    robot or one pedestrian); where >= 2 pedestrians matter and Sigma_p > 0 (and
    ``exact_robot_nodes`` > 0) the joint conditioned on the robot position
    (``_conditioned``) replaces it."""
    K, T, _ = positions.shape
    N = int(mean.shape[0])
    if N == 0:
        return positions.new_zeros(K, T)
    geo = CollisionGeometry.from_config(cfg)
    region, L, R = geo.region, geo.half, geo.radius
    nodes = int(cfg.exact_nodes)
    S = cov + robot_cov.unsqueeze(0)  # (N, T, 2, 2)
    lamS, _, _ = principal_frame(S)
    lo, hi = rollout_boxes(positions, geo.extent)
    rel = box_relevance(lo, hi, mean, lamS[..., 0].sqrt(), cfg.relevance_sigmas)  # (T, N)
    lam_p, fcs, fsn = geo.kernel_frame(robot_cov)  # Sigma_p's variances and the square's axes per step
    probs = _pair_probs(positions, mean, S, rel, region, L, R, fcs, fsn, nodes)  # (T, N, K)
    P = joint_from_log(torch.log1p(-probs).sum(dim=1))  # (T, K)
    n_cond = n_pairs = 0
    if int(cfg.exact_robot_nodes) > 0:
        got = _conditioned(cfg, positions, robot_cov, mean, cov, probs, lam_p, fcs, fsn, region, L, R, nodes)
        if got is not None:
            t_e, k_e, P_e, n_cond, n_pairs = got
            P[t_e, k_e] = P_e
    if info is not None:
        info.update(pairs=int(rel.sum()), conditioned=n_cond, conditioned_pairs=n_pairs)
    return P.transpose(0, 1).contiguous()
