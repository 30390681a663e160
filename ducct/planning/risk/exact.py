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
  per-std table with cubic Hermite interpolation (``ncx2_disk_table``, error < 3e-7),
  built once per call for the distinct stds of its pairs and read by every rollout.
  General S = lam_minor I + (lam_major - lam_minor) e1 e1^T: the same table at
  lam_minor along an n-point Gauss-Hermite line in e1 (``_disk_line``), n the smallest
  order whose step-model bound is <= 1e-5 per pair; where none fits, the same 1-D
  reduction as the square with the chord +-sqrt(R^2 - w_a^2), substituted
  w_a = R sin(phi) so the square-root end points become smooth. Triples whose
  probability is bounded below 1e-7 (half-plane bound, ``_disk_negligible``) are 0.

Zero / degenerate covariances (std < 1e-5 m) become indicators (interval_prob), never
NaN. Joint: given the robot position p the pedestrians' collision events are
independent, so P_hat = E_p[1 - prod_o (1 - P_o(p))], P_o(p) under Sigma_o alone. With a
deterministic robot, or one relevant pedestrian, this is 1 - prod_o (1 - P_o) with P_o
under S (closed above). Otherwise (issues 11, 30) the expectation over N(p_hat, Sigma_p)
is integrated to an absolute error ``exact_tolerance`` (default 0.002; 1: the independent
product with P_o under S, which ignores the coupling through the shared robot position),
in the whitened robot coordinate u (p = p_hat + V diag(sd_p) u, V Sigma_p's axes):

* The scale. g(u) = 1 - prod_o (1 - P_o(p(u))) is smooth but for the region edges of
  each P_o, smoothed steps of width >= sd_o,minor in p along their normal; a unit step
  of u moves p by at most sd_p,major, so every edge is at least h = min_o sd_o,minor /
  sd_p,major wide in u, in any direction.
* Gauss-Hermite where it suffices (``_robot_expectation``). e_n(h), the n-point rule's
  worst error on the 1-D model Phi((u - a) / h) over edge positions a (``gh_step_error``,
  closed-form truth, decreasing in h), bounds one edge crossed along one axis; a convex
  region has two edges along any line, so the entry takes the smallest n of GH_LADDER
  with 2 M e_n(h) <= tol (M its conditioned pedestrians): 4 x 4 for h >~ 1.3-1.6,
  24 x 24 down to h ~ 0.35-0.43 (M = 2-8).
* Adaptive cubature below (``_adaptive_expectation``): cells of [-4.5, 4.5]^2 (mass
  outside 1.4e-5) that meet no pedestrian's boundary band (6 major stds either side of the
  region's edge) have g = 0 or 1 to < 1e-8 and take their exact normal mass; the others
  carry a 3 x 3 Gauss-Legendre value and split into 4 until their side is <= 1.2 robot
  stds and |Q - sum Q(children)| <= tol / 4 x mass (depth <= 9), so the accepted error
  estimates sum to <= tol / 4. The factor 4 is measured: at tol / 1 a 3 x 3 value and its
  children agreed by chance on two 5-mm pedestrians against a 0.4-m robot (error 0.0069).

Neither step is a proof in 2-D (the disk's curvature in u, products of edges, an error
estimate that can be fooled), so the bound's evidence is its measured worst case:
against a float64 brute force (1e6 draws per scene, docs/results/risk-exact-error/) on
400 scenes of the issue-30 class (1-8 pedestrians, stds 0.005-0.5 m, elongation up to
50:1, within 2 m, robot stds 0-0.5 m) and 400 of the issue's family, disk and square,
the largest |error| is 0.0019 (mean 0.0002), where the old fixed 4 x 4 rule reached
0.27 (mean 0.018-0.050 on the class); tests/planning/test_risk_exact_class.py checks
the class with hypothesis. Only the (k, t) entries with >= 2 pedestrians above
``exact_couple_tol``, and whose coupling is not provably below exact_tolerance / 2
(sum - max of their P_o: the conditioned and the independent value both lie in
[max P_o, sum P_o]), are conditioned; the rollout-independent parts (the pedestrians'
eigen-stds and the robot's per step, hence the rule chosen per step and pedestrian set)
are computed once per call, outside the per-rollout evaluation.
Cost O(K T N_o) (x nodes for non-diagonal pairs, x n^2 on the conditioned entries);
pedestrians more than relevance_sigmas stds of S from the rollout box are skipped. On a
CPU in float32 the disk's chains of small ops (the triple tests and line nodes, the table
reads and Gauss-Hermite sums, the relative means of the pairs and of the conditioned
stage's robot nodes) run as numba passes (``exact_passes``), bitwise equal to the torch
ops kept here for other devices and dtypes.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import torch

from ducct.planning.kernels import cpu_pass
from ducct.planning.occupancy import interval_prob, principal_frame
from ducct.planning.risk.common import box_relevance, joint_from_log, rollout_boxes
from ducct.planning.risk.exact_passes import disk_lookup_cpu, line_open_cpu, line_sum_cpu, pair_rel_cpu, sq_norm_cpu, union_rel_cpu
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


class DiskTables(NamedTuple):
    """``disk_tables``: per std s (U,) the range start lo and the inverse node spacing
    inv_step (U,), the cubic of each of the n_tab - 1 intervals in the local coordinate
    t in [0, 1], coef (4, U * (n_tab - 1)) = (c0, c1, c2, c3), the radius R, the node
    count n_tab and whether any std is below SD_FLOOR (those rows read the indicator)."""

    s: torch.Tensor
    lo: torch.Tensor
    inv_step: torch.Tensor
    coef: torch.Tensor
    R: float
    n_tab: int
    has_point: bool

    def to(self, dtype: torch.dtype) -> "DiskTables":
        """The same tables in dtype (the lookups run in the caller's precision)."""
        if self.coef.dtype == dtype:
            return self
        return self._replace(lo=self.lo.to(dtype), inv_step=self.inv_step.to(dtype), coef=self.coef.to(dtype))


def ncx2_disk_table(a: torch.Tensor, s: torch.Tensor, R: float, n_tab: int = RADIAL_TABLE) -> torch.Tensor:
    """``ncx2_cdf_2dof_radial`` for many distances a (M,) that share few stds s (M,).

    f_s(a) = P(|z| <= R), z ~ N(m, s^2 I), |m| = a, depends on a alone once s is fixed,
    and the exact model asks for it at K rollouts x robot nodes per (pedestrian, step)
    pair. So per distinct s it is tabulated (``disk_tables``) and read by cubic Hermite
    interpolation (``disk_lookup``). s < 1e-5 -> the indicator, as the radial form."""
    s_u, inv = torch.unique(s.to(torch.float64), return_inverse=True)  # sorted: deterministic
    return disk_lookup(disk_tables(s_u, R, n_tab), a, inv)


def _disk_slope(a, s2, R):
    """f'(a) = d/da P(|z| <= R), z ~ N(m, s^2 I), |m| = a: -(R / s^2) exp(-(a - R)^2 / 2 s^2)
    i1e(a R / s^2) (the derivative of the Marcum Q function; i1e keeps it finite)."""
    return -(R / s2) * torch.exp(-0.5 * (a - R) ** 2 / s2) * torch.special.i1e(a * R / s2)


def disk_tables(s: torch.Tensor, R: float, n_tab: int = RADIAL_TABLE) -> DiskTables:
    """Tables of f_s(a) (see ``ncx2_disk_table``) for the stds s (U,), built in float64 on
    n_tab uniform nodes of [max(0, R - 6 s), R + 6 s] and stored as the cubic Hermite
    polynomial of each interval: the derivative at the nodes in closed form
    (``_disk_slope``), the values f(a_j) = -int_{a_j}^{R + 6 s} f' (f(R + 6 s) < Phi(-6)
    < 1e-9 taken as 0), each interval's piece by Simpson's rule on f' at its ends (the
    Hermite derivatives) and its midpoint, so 2 n_tab - 1 slope evaluations per std (exact
    to degree 3, error <= D^5 max|f^(5)| / 2880 per interval on a smooth integrand over
    D = 0.09 s; the tables are within 1e-7 of scipy's ncx2 CDF on stds 5 mm-1.2 m, R =
    0.8). Cubic Hermite errs by <= max|f^(4)| D^4 / 384, D = 12 s / (n_tab - 1), i.e. <
    3e-7 for n_tab = 128; outside the range f is 1 or 0 to < 1e-8. The tables
    depend on the stds alone: a caller builds them once per call for its (pedestrian,
    step) pairs and reads them for every rollout."""
    f64 = torch.float64
    s = s.to(f64)
    ss = s.clamp(min=SD_FLOOR)
    lo = (R - CLIP_SIGMAS * ss).clamp(min=0.0)
    step = (R + CLIP_SIGMAS * ss - lo) / (n_tab - 1)  # (U,)
    # the nodes and the intervals' midpoints, interleaved: one slope evaluation for both
    pts = lo.view(-1, 1) + (0.5 * step).view(-1, 1) * torch.arange(2 * n_tab - 1, dtype=f64, device=s.device)
    slope = _disk_slope(pts, ss.view(-1, 1) ** 2, R)  # (U, 2 n_tab - 1)
    g_n, g_m = slope[:, 0::2], slope[:, 1::2]
    g = g_n * step.view(-1, 1)
    piece = (g_n[:, :-1] + 4.0 * g_m + g_n[:, 1:]) * (step / 6.0).view(-1, 1)  # int over each interval
    tail = torch.flip(torch.cumsum(torch.flip(piece, (1,)), 1), (1,))  # int_{a_j}^{top} f'
    f = torch.cat((-tail, torch.zeros_like(tail[:, :1])), 1).clamp(0.0, 1.0)
    f0, f1, g0, g1 = f[:, :-1], f[:, 1:], g[:, :-1], g[:, 1:]
    coef = torch.stack((f0, g0, 3.0 * (f1 - f0) - 2.0 * g0 - g1, 2.0 * (f0 - f1) + g0 + g1)).reshape(4, -1)
    return DiskTables(s, lo, 1.0 / step, coef, float(R), int(n_tab), bool((s < SD_FLOOR).any()))


def _hypot(m: torch.Tensor) -> torch.Tensor:
    """|m| over the last axis (size 2), elementwise (faster than a norm reduction); on a
    CPU the squares' sum is one compiled pass (``sq_norm_cpu``, the same float32 ops)."""
    if m.dim() == 3 and cpu_pass(m):
        out = m.new_empty(m.shape[:2])
        sq_norm_cpu(m.contiguous().numpy(), out.numpy())
        return out.sqrt_()
    x, y = m[..., 0], m[..., 1]
    return (x * x + y * y).sqrt_()


def disk_lookup(tables: DiskTables, a: torch.Tensor, row: torch.Tensor) -> torch.Tensor:
    """f_s(a) for distances a (...) read from rows ``row`` (long, broadcastable to a) of
    ``disk_tables``, computed in a's dtype; rows with s < 1e-5 give the indicator
    1[a <= R]. Beyond the table's range the end values hold (1 - 1e-9 or exactly 0)."""
    tb = tables.to(a.dtype)
    n_int = tb.n_tab - 1
    if cpu_pass(a):  # one compiled pass (exact_passes.disk_lookup_cpu), the same float32 operations
        rows = _pass_rows(a, row)
        if rows is not None:
            a2 = a.reshape(rows.shape[0], -1).contiguous()
            out = torch.empty_like(a2)
            disk_lookup_cpu(a2.numpy(), rows.numpy(), *_table_args(tb), out.numpy())
            return out.view(a.shape)
    # u = (a - lo) / step in [0, n_int); the top is held just below n_int so floor(u) <= n_int - 1
    # (there f is < 1e-9 and flat: the shift changes it by < 1e-12)
    u = ((a - tb.lo[row]) * tb.inv_step[row]).clamp_(0.0, n_int * (1.0 - 1e-5))
    j = u.floor()
    t = u.sub_(j)
    idx = j.add_((row * n_int).to(a.dtype)).reshape(-1).long()  # flat interval index (exact in float32 below 2^24)
    c0, c1, c2, c3 = (tb.coef[i].index_select(0, idx).view(t.shape) for i in range(4))
    val = (c3.mul_(t).add_(c2).mul_(t).add_(c1).mul_(t).add_(c0)).clamp_(0.0, 1.0)  # Horner (no fused multiply-add, as the pass)
    if tb.has_point:
        ind = (a <= torch.as_tensor(tb.R, dtype=a.dtype)).to(a.dtype)
        val = torch.where(tb.s[row] < SD_FLOOR, ind, val)
    return val


def _pass_rows(a, row):
    """row as one table row per row of a.reshape(A, -1) (A,) int64 contiguous, or None
    where its broadcast is not of that form."""
    row = torch.as_tensor(row, device=a.device)
    if row.shape == a.shape:
        return row.reshape(-1).to(torch.int64).contiguous()
    if a.dim() >= 1 and row.dim() == a.dim() and row.shape[-1] == 1 and row.shape[:-1] == a.shape[:-1]:
        return row.reshape(-1).to(torch.int64).contiguous()
    return None


def _table_args(tb: DiskTables):
    """The float32 tables of tb as a compiled pass reads them: lo, inv_step, coef, the
    interval count, the clamp's top, the point-mass rows and R."""
    n_int = tb.n_tab - 1
    point = (tb.s < SD_FLOOR).numpy() if tb.has_point else np.zeros(tb.s.shape[0], dtype=np.bool_)
    return (tb.lo.contiguous().numpy(), tb.inv_step.contiguous().numpy(), tb.coef.contiguous().numpy(), n_int,
            np.float32(n_int * (1.0 - 1e-5)), point, np.float32(tb.R))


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


def _pairwise(m, S, region, L, R, fcs, fsn, nodes, tables=None):
    """Per-pair probabilities for m (P, K, 2), S (P, 2, 2) -> (P, K).

    Closed form where it is exact (square with S diagonal in the footprint frame);
    triples whose mean is more than 6 (largest) stds outside / inside the region are
    0 / 1 (error < 1e-8); the rest go through the radial ncx2 table (disk, isotropic S),
    the Gauss-Hermite line over that table (disk, elongated S, ``_disk_line``) or the
    1-D reduction (general S), gathered so the quadrature only runs where it matters.
    tables: (DiskTables, rows (P,)) built by the caller for these pairs with
    ``_disk_pair_tables`` (disk only), or None (built here)."""
    P, K, _ = m.shape
    out = m.new_zeros(P, K)
    if P == 0:
        return out
    if region == "disk":
        return _pairwise_disk(m, S, R, fcs, fsn, nodes, tables)
    lam, _, _ = principal_frame(S)
    margin = CLIP_SIGMAS * lam[:, 0].sqrt().view(-1, 1)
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
    far = d_out > margin
    deep = d_in > margin
    open_ = ~closed.view(-1, 1) & ~far & ~deep  # (P, K) triples needing quadrature
    out = torch.where(~closed.view(-1, 1) & deep, torch.ones_like(out), out)
    m_flat = m.reshape(-1, 2)
    _gathered(out, *open_.nonzero(as_tuple=True), lambda pp, flat: _quad_1d(m_flat.index_select(0, flat).unsqueeze(1), S[pp], region, L, R,
                                                                          fcs[pp], fsn[pp], nodes)[:, 0], nodes * 3)
    return out


def _gathered(out, pi, ki, fn, width):
    """out[pi, ki] = fn(pi, flat index pi * K + ki) for the distinct entries (pi, ki) of
    out (P, K) (contiguous), in chunks of about _CHUNK_ELEMS / width entries."""
    K = out.shape[1]
    per = max(1, _CHUNK_ELEMS // width)
    dst = out.view(-1)
    for i in range(0, int(pi.numel()), per):
        pp = pi[i : i + per]
        flat = pp * K + ki[i : i + per]
        dst.index_copy_(0, flat, fn(pp, flat))


def _disk_pair_tables(S, R, lam=None):
    """The disk rules' per-pair data for covariances S (P, 2, 2): lam (P, 2), the
    isotropic mask (P,), the line order (P,) (0: none, ``_line_order``) and the
    isotropic-disk tables, one per distinct std of the pairs that read one: S's mean
    variance (isotropic S) or its minor one (line) -> (lam, iso, n_line, (tables, rows
    (P,), -1 where none is read))."""
    if lam is None:
        lam = principal_frame(S)[0]
    P = lam.shape[0]
    iso, n_line = _disk_rule(lam)
    reads = iso | (n_line > 0)
    tab_row = torch.full((P,), -1, dtype=torch.long, device=lam.device)
    tabs = None
    if bool(reads.any()):
        s_pair = torch.where(iso, 0.5 * (lam[:, 0] + lam[:, 1]), lam[:, 1]).clamp(min=0.0).sqrt()
        s_u, inv = torch.unique(s_pair[reads].to(torch.float64), return_inverse=True)  # sorted: deterministic
        tab_row[reads] = inv
        tabs = disk_tables(s_u, R)
    return lam, iso, n_line, (tabs, tab_row)


def _disk_rule(lam):
    """Which disk rule each pair of eigenvalues lam (P, 2) takes: the isotropic mask (P,)
    and the Gauss-Hermite line order (P,) of the others (0: none fits, ``_line_order``)."""
    iso = (lam[:, 0] - lam[:, 1]) <= 1e-6 * (lam[:, 0] + lam[:, 1]) + 1e-14
    n_line = torch.zeros(lam.shape[0], dtype=torch.long, device=lam.device)
    rest = (~iso).nonzero(as_tuple=True)[0]
    if rest.numel():
        n_line[rest] = _line_order(lam[rest])
    return iso, n_line


def _pairwise_disk(m, S, R, fcs, fsn, nodes, tables=None, frame=None, dist=None):
    """``_pairwise`` for the disk. Isotropic S: the table at |m| for every rollout of the
    pair at once (dense; beyond the table's 6 stds it reads 0 exactly outside and 1 to
    < 1e-8 inside, the far / deep rule). Elongated S where the Gauss-Hermite line meets LINE_TOL
    (``_line_order``): the line over the table at the minor std, on the triples that are
    neither far, deep nor bounded below NEGLIGIBLE (``_disk_negligible``). The rest: the
    1-D reduction on those triples. frame: the pairs' (lam, c, s, iso, line order) where
    the caller has them (``_disk_pair_tables`` with principal_frame), dist: |m|."""
    P, K, _ = m.shape
    out = m.new_zeros(P, K)
    if P == 0:
        return out
    if dist is None:
        dist = _hypot(m)  # (P, K)
    if frame is not None:
        lam, c, s, iso, n_line = frame
    else:
        lam, c, s = principal_frame(S)
    if tables is None:  # built once per call, read by every rollout
        _, iso, n_line, tables = _disk_pair_tables(S, R, lam)
    elif frame is None:
        iso, n_line = _disk_rule(lam)
    tabs, tab_row = tables
    rest = (~iso).nonzero(as_tuple=True)[0]
    n_rest = int(rest.numel())
    if n_rest == 0:  # all isotropic: no gathers
        return disk_lookup(tabs, dist, tab_row.view(-1, 1))
    if n_rest < P:
        iso_i = iso.nonzero(as_tuple=True)[0]
        out[iso_i] = disk_lookup(tabs, dist[iso_i], tab_row[iso_i].view(-1, 1))
    take = (lambda x: x) if n_rest == P else (lambda x: x[rest])  # the non-isotropic pairs
    m_r, d_r, S_r, lam_r, c_r, s_r, row_r = (take(x) for x in (m, dist, S, lam, c, s, tab_row))
    mg = CLIP_SIGMAS * lam_r[:, 0].sqrt().view(-1, 1)
    nl = n_line[rest]
    if cpu_pass(m_r):  # two compiled passes around one sqrt (exact_passes), the same float32 operations
        sub, flat0 = _line_cpu(m_r, d_r, S_r, lam_r, mg, c_r, s_r, nl, tabs, row_r, R)
        if flat0.numel():
            fcs_r, fsn_r = take(fcs), take(fsn)
            m_flat = m_r.reshape(-1, 2)
            _gathered(sub, flat0 // K, flat0 % K, lambda pp, flat: _quad_1d(m_flat.index_select(0, flat).unsqueeze(1), S_r[pp], "disk", 0.0, R,
                                                                            fcs_r[pp], fsn_r[pp], nodes)[:, 0], nodes * 3)
        if n_rest == P:
            return sub
        out[rest] = sub
        return out
    open_ = (d_r - R <= mg) & (R - d_r <= mg) & ~_disk_negligible(m_r, d_r, S_r, lam_r, R)
    sub = torch.where(R - d_r > mg, torch.ones_like(d_r), torch.zeros_like(d_r))
    m_flat = m_r.reshape(-1, 2)
    pi, ki = open_.nonzero(as_tuple=True)
    n_t = nl[pi]  # the line order of each open triple (0: the 1-D reduction)
    if bool((nl > 0).any()):
        major = (lam_r[:, 0] - lam_r[:, 1]).clamp(min=0.0).sqrt()
        for n in LINE_LADDER:
            sel = (n_t == n).nonzero(as_tuple=True)[0]
            if sel.numel():
                _gathered(sub, pi[sel], ki[sel], lambda pp, flat, n=n: _disk_line(m_flat.index_select(0, flat), c_r[pp], s_r[pp],
                                                                                major[pp], n, tabs, row_r[pp]), 3 * n)
    sel = (n_t == 0).nonzero(as_tuple=True)[0]
    if sel.numel():
        fcs_r, fsn_r = take(fcs), take(fsn)
        _gathered(sub, pi[sel], ki[sel], lambda pp, flat: _quad_1d(m_flat.index_select(0, flat).unsqueeze(1), S_r[pp], "disk", 0.0, R,
                                                                  fcs_r[pp], fsn_r[pp], nodes)[:, 0], nodes * 3)
    if n_rest == P:
        return sub
    out[rest] = sub
    return out


NEGLIGIBLE = 1e-7  # a triple whose probability is bounded below this is 0
_NEG_Z = 5.199337582192817  # Phi(-_NEG_Z) = NEGLIGIBLE
LINE_TOL = 1e-5  # the Gauss-Hermite line's error bound per pair (2 e_n(h) of the step model)
LINE_LADDER = (4, 6, 8, 10, 12)


def _disk_negligible(m, dist, S, lam, R):
    """(P, K) bools: P(z in disk) < NEGLIGIBLE by an upper bound, z ~ N(m, S), dist = |m|:
    the disk lies in the half-plane n.z <= R (n = m / |m|), and n.z ~ N(|m|, n^T S n),
    so P <= Phi((R - |m|) / sd_n) < NEGLIGIBLE where |m| - R > _NEG_Z sd_n, sd_n^2 =
    m^T S m / |m|^2 (floored at 1e-10), tested squared and times |m|^2 (no division, no
    erfc). Pairs with a degenerate S (minor std < 1e-5) are left to the other branches."""
    x, y = m[..., 0], m[..., 1]
    a, b, d = S[:, 0, 0].view(-1, 1), (0.5 * (S[:, 0, 1] + S[:, 1, 0])).view(-1, 1), S[:, 1, 1].view(-1, 1)
    msm = x * x * a + 2.0 * x * y * b + y * y * d  # m^T S m = sd_n^2 |m|^2
    d2 = dist * dist
    gap = dist - R
    far = (gap > 0) & (gap * gap * d2 > _NEG_Z**2 * torch.maximum(msm, SD_FLOOR**2 * d2))
    return far & (lam[:, 1] >= SD_FLOOR**2).view(-1, 1)


@lru_cache(maxsize=1)
def _line_table():
    h, tab = gh_step_error()
    cols = [GH_LADDER.index(n) for n in LINE_LADDER]
    return h, tab[:, cols]


def _line_order(lam):
    """(P,) Gauss-Hermite order of the line rule per pair (0: use the 1-D reduction)."""
    h_grid, tab = _line_table()
    s2 = lam[:, 1].clamp(min=0.0)
    d2 = (lam[:, 0] - lam[:, 1]).clamp(min=1e-30)
    h = (s2 / d2).sqrt()
    hg = torch.as_tensor(h_grid, dtype=lam.dtype, device=lam.device)
    err = torch.as_tensor(tab, dtype=lam.dtype, device=lam.device)
    row = torch.searchsorted(hg, h.contiguous(), right=True) - 1
    row = torch.where(h > hg[-1], torch.full_like(row, len(h_grid) - 1), row)
    fits = (2.0 * err[row.clamp(min=0)] <= LINE_TOL) & (row >= 0).view(-1, 1)
    ladder = torch.as_tensor(LINE_LADDER, device=lam.device)
    n = torch.where(fits.any(-1), ladder[fits.to(torch.int8).argmax(-1)], torch.zeros_like(row))
    return torch.where(s2.sqrt() >= SD_FLOOR, n, torch.zeros_like(n))


def _disk_line(m, c, s, major, n, tabs, row):
    """P(|z| <= R), z ~ N(m, S) for triples m (Q, 2) whose S has the major axis (c, s) (Q,),
    the major std excess major = sqrt(lam_major - lam_minor) (Q,) and the table row of
    its minor std row (Q,): z = m + sd_minor w + major xi e1 with w ~ N(0, I), xi ~ N(0, 1)
    independent, so P = E_xi[f(|m + major xi e1|)], f the isotropic disk probability at
    sd_minor; xi by the n-point Gauss-Hermite rule."""
    xi_np, w_np = _gh_line_np(n)
    xi = torch.as_tensor(xi_np, dtype=m.dtype, device=m.device)
    wt = torch.as_tensor(w_np, dtype=m.dtype, device=m.device)
    mu_b = c * m[:, 0] + s * m[:, 1]  # along the major axis
    mu_a = -s * m[:, 0] + c * m[:, 1]
    b = mu_b.view(-1, 1) + major.view(-1, 1) * xi
    a = (mu_a * mu_a).view(-1, 1) + b * b  # (Q, n); the float32 operations of exact_passes.line_open_cpu
    v = disk_lookup(tabs, a.sqrt_(), row.view(-1, 1))
    acc = v[:, 0] * wt[0]  # the nodes summed in order (as exact_passes.line_sum_cpu)
    for j in range(1, n):
        acc = acc + v[:, j] * wt[j]
    return acc


def _line_cpu(m, dist, S, lam, mg, c, s, order, tabs, row, R):
    """``_pairwise_disk``'s elongated branch on a CPU in float32: the triple tests and the
    line rule's node distances in one pass (``line_open_cpu``), their sqrt in torch, the
    table reads and Gauss-Hermite sums in a second (``line_sum_cpu``); the same float32
    operations as the torch branch (``_disk_negligible``, ``_disk_line``). -> (sub (P, K)
    with the line triples and the deep ones (1) filled, the flat indices p K + k of the
    triples left to the 1-D reduction)."""
    K = m.shape[1]
    xi, wt = _gh_line_tables()
    f32 = lambda x: x.contiguous().numpy()  # noqa: E731
    sb = 0.5 * (S[:, 0, 1] + S[:, 1, 0])
    major = (lam[:, 0] - lam[:, 1]).clamp(min=0.0).sqrt()
    lam_ok = (lam[:, 1] >= SD_FLOOR**2).numpy()
    sub, flat, q, flat0 = line_open_cpu(f32(m), f32(dist), f32(S[:, 0, 0]), f32(sb), f32(S[:, 1, 1]), lam_ok, f32(mg.view(-1)),
                                        f32(c), f32(s), f32(major), order.contiguous().numpy(), xi, np.float32(R),
                                        np.float32(_NEG_Z**2), np.float32(SD_FLOOR**2))
    sub = torch.from_numpy(sub)
    if flat.shape[0]:
        a = torch.from_numpy(q).sqrt_()
        tb = tabs.to(m.dtype)
        line_sum_cpu(a.numpy(), flat, order.contiguous().numpy(), wt, f32(row), K, *_table_args(tb), sub.numpy())
    return sub, torch.from_numpy(flat0)


@lru_cache(maxsize=1)
def _gh_line_tables():
    """The line rule's nodes and weights per order n (row n, first n entries), float32
    (13, 12) each, as ``_disk_line`` rounds them."""
    xi = np.zeros((13, 12), dtype=np.float32)
    wt = np.zeros((13, 12), dtype=np.float32)
    for n in LINE_LADDER:
        x, w = _gh_line_np(n)
        xi[n, :n], wt[n, :n] = torch.as_tensor(x, dtype=torch.float32).numpy(), torch.as_tensor(w, dtype=torch.float32).numpy()
    return xi, wt


@lru_cache(maxsize=8)
def _gh_line_np(n: int):
    """n-point Gauss-Hermite rule for N(0, 1): nodes, weights (sum 1)."""
    x, w = np.polynomial.hermite.hermgauss(int(n))
    return math.sqrt(2.0) * x, w / math.sqrt(math.pi)


def _pair_probs(positions, mean, S, rel, region, L, R, fcs, fsn, nodes) -> torch.Tensor:
    """P_o = P(x_o - p in region), z ~ N(mean - p, S), for the relevant pairs rel (T, N)
    (0 elsewhere): positions (K, T, 2), mean (N, T, 2), S (N, T, 2, 2), footprint axes
    fcs/fsn (T,) -> (T, N, K) and sum_o log(1 - P_o) (T, K) (the logs of the relevant pairs
    only)."""
    K, T, _ = positions.shape
    N = int(mean.shape[0])
    t_idx, o_idx = rel.nonzero(as_tuple=True)
    mu = mean[o_idx, t_idx]
    if cpu_pass(positions):  # one compiled pass (pair_rel_cpu), the same float32 subtractions
        m = positions.new_empty(mu.shape[0], K, 2)
        pair_rel_cpu(mu.contiguous().numpy(), positions.contiguous().numpy(), t_idx.numpy(), m.numpy())
    else:
        m = mu.unsqueeze(1) - positions.transpose(0, 1).contiguous()[t_idx]  # (P, K, 2), contiguous
    probs = _pairwise(m, S[o_idx, t_idx], region, L, R, fcs[t_idx], fsn[t_idx], nodes).clamp_(0.0, 1.0)
    out = positions.new_zeros(T, N, K)  # unique (t, o) pairs: deterministic on any device
    out[t_idx, o_idx] = probs
    logs = positions.new_zeros(T, N, K)
    logs[t_idx, o_idx] = torch.log1p(probs.neg_())
    return out, logs.sum(dim=1)


_CELL_N = 3  # Gauss-Legendre nodes per axis of a cell of the adaptive robot rule
U_MAX = 4.5  # the robot's whitened position is integrated over [-U_MAX, U_MAX]^2 (mass outside < 1.4e-5)
_EDGE_SIDE = 1.2  # a cell on a boundary band is accepted only once its side (robot stds) is below this
_MAX_DEPTH = 9  # deepest cell: side 2 U_MAX / 2^9 = 0.018 robot stds
GH_LADDER = (4, 6, 8, 10, 12, 16, 20, 24)  # Gauss-Hermite orders per axis; sharper entries go adaptive
_GH_SAFETY = 2.0  # the 1-D step error bound times this times the pedestrians of the entry must be <= tol
_CELL_SAFETY = 4.0  # a cell is accepted when its error estimate is <= tol / this times its mass


@lru_cache(maxsize=4)
def _cell_rule_np(n: int):
    """n x n Gauss-Legendre rule on the unit square: nodes (n^2, 2), weights (n^2,), sum 1;
    and the 4 children's offsets (4, 2) in units of the child's side."""
    x, w = np.polynomial.legendre.leggauss(int(n))
    x, w = 0.5 * (x + 1.0), 0.5 * w
    X1, X2 = np.meshgrid(x, x, indexing="ij")
    kids = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
    return np.stack((X1.ravel(), X2.ravel()), -1), np.outer(w, w).ravel(), kids


@lru_cache(maxsize=16)
def _gh_np(n: int):
    """Gauss-Hermite tensor rule for N(0, I_2): nodes (n^2, 2), weights (n^2,), sum 1."""
    x, w = np.polynomial.hermite.hermgauss(int(n))
    X1, X2 = np.meshgrid(x, x, indexing="ij")
    W = np.outer(w, w) / math.pi
    return math.sqrt(2.0) * np.stack((X1.ravel(), X2.ravel()), -1), W.ravel()


@lru_cache(maxsize=1)
def gh_step_error():
    """Worst error of the n-point Gauss-Hermite rule on a smoothed step, the 1-D model of a
    pedestrian's region edge seen from the robot: e_n(h) = max_a |GH_n[Phi((u - a) / h)] -
    Phi(-a / sqrt(1 + h^2))|, u ~ N(0, 1) (the closed form), over edge positions a in
    [-8, 8] (801 points) -> (h grid (H,), table (H, len(GH_LADDER))). e_n(h) falls with
    h, so reading it at the grid point below h is conservative."""
    from scipy.special import ndtr

    h = np.exp(np.linspace(math.log(0.05), math.log(4.0), 48))
    a = np.linspace(-8.0, 8.0, 801)  # spacing 0.02, well below the nodes' (> 0.25)
    exact = ndtr(-a[None] / np.sqrt(1.0 + h[:, None] ** 2))  # (H, A)
    tab = np.zeros((h.size, len(GH_LADDER)))
    for j, n in enumerate(GH_LADDER):
        x, w = np.polynomial.hermite.hermgauss(n)
        gh = ndtr((math.sqrt(2.0) * x - a[None, :, None]) / h[:, None, None]) @ (w / math.sqrt(math.pi))  # (H, A)
        tab[:, j] = np.abs(gh - exact).max(-1)
    return h, tab


class _Entries:
    """The conditioned (k, t) entries: robot mean p_hat (E, 2), Sigma_p's stds sd (E, 2)
    along its principal axes (cos, sin) = c/s (E,) (also the square's axes), the step
    t (E,), the pedestrians ped_o (E, M) with ped_ok (E, M) marking the real ones."""

    def __init__(self, p_hat, sd, c, s, t, ped_o, ped_ok):
        self.p_hat, self.sd, self.c, self.s, self.t, self.ped_o, self.ped_ok = p_hat, sd, c, s, t, ped_o, ped_ok


def _union_at(en, ce, u, mean, cov, geo, only=None):
    """g = 1 - prod_o (1 - P_o(p)) at whitened robot offsets u (C, Q, 2) of the entries ce
    (C,), P_o under Sigma_o alone; only (C, M) restricts the pedestrians evaluated (the
    others count as P_o = 0) -> (C, Q)."""
    region, L, R, fcs, fsn, nodes = geo[:6]
    ci, mi = (en.ped_ok[ce] if only is None else only).nonzero(as_tuple=True)
    o, t = en.ped_o[ce[ci], mi], en.t[ce[ci]]
    T = mean.shape[1]
    ot = o * T + t  # flat (pedestrian, step) index
    dist = None
    if cpu_pass(u):  # one compiled pass for the robot nodes, the relative means and |m|^2 (union_rel_cpu)
        m = u.new_empty(ci.shape[0], u.shape[1], 2)
        dist = u.new_empty(ci.shape[0], u.shape[1])
        u_ = u[:1] if u.shape[0] > 1 and u.stride(0) == 0 else u
        union_rel_cpu(en.p_hat.contiguous().numpy(), en.sd.contiguous().numpy(), en.c.contiguous().numpy(), en.s.contiguous().numpy(),
                      ce.contiguous().numpy(), u_.contiguous().numpy(), ci.numpy(), ot.numpy(), mean.reshape(-1, 2).contiguous().numpy(),
                      m.numpy(), dist.numpy())
        dist.sqrt_()
    else:
        a, b = en.sd[ce, 0:1] * u[..., 0], en.sd[ce, 1:2] * u[..., 1]  # along Sigma_p's axes
        c, s = en.c[ce].view(-1, 1), en.s[ce].view(-1, 1)
        p = en.p_hat[ce].unsqueeze(1) + torch.stack((c * a - s * b, s * a + c * b), -1)  # (C, Q, 2)
        m = mean.reshape(-1, 2).index_select(0, ot).unsqueeze(1) - p.index_select(0, ci)
    S = cov.reshape(-1, 2, 2).index_select(0, ot)
    if len(geo) > 6 and geo[6] is not None:  # the pedestrians' tables and frames, shared by every call of this stage
        tabs, ot_idx, lam_u, c_u, s_u, iso_u, nl_u, rows_u = geo[6]
        j = ot_idx[ot]
        pr = _pairwise_disk(m, S, R, fcs[t], fsn[t], nodes, (tabs, rows_u[j]), (lam_u[j], c_u[j], s_u[j], iso_u[j], nl_u[j]), dist)
    else:
        pr = _pairwise(m, S, region, L, R, fcs[t], fsn[t], nodes)  # (Rw, Q)
    logs = m.new_zeros(en.ped_o.shape[1], ce.shape[0], u.shape[1])  # a scatter, then a sum: deterministic on any device
    logs[mi, ci] = torch.log1p(pr.clamp_(0.0, 1.0).neg_())
    return joint_from_log(logs.sum(0))


def _gh_expectation(en, ce, n, mean, cov, geo):
    """n x n Gauss-Hermite rule over the robot position for the entries ce -> (C,)."""
    z_np, w_np = _gh_np(n)
    z = torch.as_tensor(z_np, dtype=en.p_hat.dtype, device=en.p_hat.device)
    w = torch.as_tensor(w_np, dtype=en.p_hat.dtype, device=en.p_hat.device)
    return (_union_at(en, ce, z.expand(ce.shape[0], -1, -1), mean, cov, geo) * w).sum(-1)


def _adaptive_expectation(en, ce, tol, mean, cov, band, mu_f, geo, stats):
    """Adaptive cubature over the whitened robot position u in [-U_MAX, U_MAX]^2 for the
    entries ce -> (C,). A cell whose rectangle (in Sigma_p's frame) meets no pedestrian's
    boundary band (band (E, M) half-widths around the region's edge, mu_f (E, M, 2) the
    pedestrians relative to p_hat in that frame) has g constant to < 1e-8: its value is g
    at its centre times its exact normal mass. Any other cell carries a 3 x 3
    Gauss-Legendre value of phi(u) g(u) and is split into 4 until its side is <= _EDGE_SIDE
    and |Q(cell) - sum Q(children)| <= tol * mass(cell) (or depth _MAX_DEPTH); it then
    contributes sum Q(children). On a cell only the pedestrians whose band meets it are
    evaluated; a pedestrian whose region holds the whole cell makes g = 1 there."""
    region, L, R = geo[0], geo[1], geo[2]
    dt, dev = en.p_hat.dtype, en.p_hat.device
    xq_np, wq_np, kids_np = _cell_rule_np(_CELL_N)
    xq = torch.as_tensor(xq_np, dtype=dt, device=dev)
    wq = torch.as_tensor(wq_np, dtype=dt, device=dev)
    kids = torch.as_tensor(kids_np, dtype=dt, device=dev)
    sq2 = math.sqrt(2.0)

    def mass(lo, side):
        m = 0.5 * (torch.erf((lo + side.view(-1, 1)) / sq2) - torch.erf(lo / sq2))
        return m[:, 0] * m[:, 1]

    def classify(ce, lo, side):
        """(C, M) bools: the pedestrian's band meets the cell; its region holds the cell."""
        blo = (en.sd[ce] * lo).unsqueeze(1)  # (C, 1, 2) the cell's rectangle relative to p_hat
        bhi = (en.sd[ce] * (lo + side.view(-1, 1))).unsqueeze(1)
        mu, w = mu_f[ce], band[ce]
        gap = torch.maximum(blo - mu, mu - bhi).clamp(min=0.0)  # per-axis distance to the rectangle
        far = torch.maximum((mu - blo).abs(), (mu - bhi).abs())
        if region == "disk":
            near_d, far_d, size = gap.norm(dim=-1), far.norm(dim=-1), R
        else:  # the square around mu has the rectangle's axes: Chebyshev distances
            near_d, far_d, size = gap.amax(-1), far.amax(-1), L
        ok = en.ped_ok[ce]
        return (near_d <= size + w) & (far_d >= size - w) & ok, (far_d < size - w) & ok

    def value(ce, lo, side, meets, holds):
        u = lo.unsqueeze(1) + side.view(-1, 1, 1) * xq  # (C, Q, 2)
        phi = torch.exp(-0.5 * (u * u).sum(-1)) / (2.0 * math.pi)
        g = _union_at(en, ce, u, mean, cov, geo, only=meets)
        g = torch.where(holds.any(-1, keepdim=True), torch.ones_like(g), g)
        return (g * phi * wq).sum(-1) * side * side

    C = int(ce.numel())
    slot = torch.arange(C, device=dev)  # the output slot of each cell
    lo = torch.full((C, 2), -U_MAX, dtype=dt, device=dev)
    side = torch.full((C,), 2.0 * U_MAX, dtype=dt, device=dev)
    total = en.p_hat.new_zeros(C)
    q = None
    n_cells = 0
    for depth in range(_MAX_DEPTH + 1):
        meets, holds = classify(ce, lo, side)
        flat = ~meets.any(-1)  # g is 0 or 1 on the cell
        if bool(flat.any()):
            total.index_add_(0, slot[flat], holds[flat].any(-1).to(dt) * mass(lo[flat], side[flat]))
        keep = ~flat
        ce, slot, lo, side = ce[keep], slot[keep], lo[keep], side[keep]
        q = None if q is None else q[keep]
        if ce.numel() == 0:
            break
        half = 0.5 * side
        c_ce, c_slot = ce.repeat_interleave(4), slot.repeat_interleave(4)
        c_lo = (lo.unsqueeze(1) + half.view(-1, 1, 1) * kids).reshape(-1, 2)
        c_side = half.repeat_interleave(4)
        c_meets, c_holds = classify(c_ce, c_lo, c_side)
        c_q = value(c_ce, c_lo, c_side, c_meets, c_holds)
        n_cells += int(c_ce.numel())
        kid_sum = c_q.view(-1, 4).sum(-1)
        done = torch.zeros_like(kid_sum, dtype=torch.bool) if q is None else (
            ((q - kid_sum).abs() <= tol / _CELL_SAFETY * mass(lo, side)) & (side <= _EDGE_SIDE))
        done |= depth == _MAX_DEPTH
        total.index_add_(0, slot[done], kid_sum[done])
        keep = (~done).repeat_interleave(4)
        ce, slot, lo, side, q = c_ce[keep], c_slot[keep], c_lo[keep], c_side[keep], c_q[keep]
        if ce.numel() == 0:
            break
    stats["robot_cells"] += n_cells
    return total


def _robot_expectation(tol, en, ped_sd, mean, cov, geo, stats):
    """E_p[1 - prod_o (1 - P_o(p))], p ~ N(p_hat_e, Sigma_p,t(e)), for the entries en, with
    absolute error <= tol (the argument: module docstring). ped_sd (N, T, 2) Sigma_o's
    stds (minor first). Per entry, h = (smallest pedestrian std) / (largest robot std) is
    the width of the sharpest edge in robot stds: the smallest Gauss-Hermite order n of
    GH_LADDER with e_n(h) * _GH_SAFETY * (pedestrians) <= tol (``gh_step_error``), else the
    adaptive cubature. -> (E,)."""
    E = int(en.p_hat.shape[0])
    dt, dev = en.p_hat.dtype, en.p_hat.device
    t_all = en.t.view(-1, 1).expand_as(en.ped_o)
    sd_o = ped_sd[en.ped_o, t_all]  # (E, M, 2)
    big = torch.finfo(dt).max
    h = torch.where(en.ped_ok, sd_o[..., 0], torch.full_like(sd_o[..., 0], big)).amin(-1) / en.sd[:, 0]
    h_grid, tab = gh_step_error()
    hg = torch.as_tensor(h_grid, dtype=dt, device=dev)
    err = torch.as_tensor(tab, dtype=dt, device=dev)
    row = torch.searchsorted(hg, h.contiguous(), right=True) - 1  # grid point at or below h
    fits = err[row.clamp(min=0)] * (_GH_SAFETY * en.ped_ok.sum(-1, keepdim=True).to(dt)) <= tol  # (E, len(GH_LADDER))
    fits &= (row >= 0).view(-1, 1)
    order = torch.where(fits.any(-1), fits.to(torch.int8).argmax(-1), torch.full_like(row, -1))
    out = en.p_hat.new_zeros(E)
    for j, n in enumerate(GH_LADDER):
        ce = (order == j).nonzero(as_tuple=True)[0]
        if ce.numel():
            out[ce] = _gh_expectation(en, ce, n, mean, cov, geo)
            stats["gh_nodes"] += int(ce.numel()) * n * n
    ce = (order < 0).nonzero(as_tuple=True)[0]
    if ce.numel():
        # rollout-independent parts of the band test, per (entry, pedestrian)
        rel = mean[en.ped_o, t_all] - en.p_hat.unsqueeze(1)  # (E, M, 2)
        c, s = en.c.view(-1, 1), en.s.view(-1, 1)
        mu_f = torch.stack((c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]), -1)
        band = CLIP_SIGMAS * sd_o[..., 1]
        out[ce] = _adaptive_expectation(en, ce, tol, mean, cov, band, mu_f, geo, stats)
        stats["adaptive"] += int(ce.numel())
    return out.clamp(0.0, 1.0)


_SKIP_SHARE = 0.5  # entries whose coupling is bounded by this share of exact_tolerance keep the product


def _conditioned(cfg, positions, mean, cov, ped_sd, probs, lam_p, fcs, fsn, geo, stats):
    """E_p[1 - prod_o (1 - P_o(p))] over N(p_hat, Sigma_p) for the (t, k) entries where
    >= 2 pedestrians have P_o > exact_couple_tol (probs (T, N, K) under S) and Sigma_p > 0
    (``_robot_expectation``); the pedestrians below the tolerance enter as independent
    factors (1 - P_o), an error of at most their P_o times the coupling; entries with < 2
    pedestrians above it, or whose coupling is provably below _SKIP_SHARE x
    exact_tolerance (sum - max of their P_o), keep the independent product.
    -> (t_e, k_e, P_e) or None."""
    sig = probs > float(cfg.exact_couple_tol)  # (T, N, K)
    # both the conditioned joint of the pedestrians above the tolerance and their
    # independent product lie in [max_o P_o, sum_o P_o] (E_p[g] >= E_p[P_o] and <= the
    # sum), so where sum - max <= _SKIP_SHARE * exact_tolerance the product is within that
    # of the conditioned value and is kept (no integration). Taken over all pedestrians:
    # the max is one above the tolerance, so this slack is >= theirs (a safe test)
    slack = probs.sum(dim=1) - probs.amax(dim=1)  # (T, K)
    multi = (sig.sum(dim=1) >= 2) & (slack > _SKIP_SHARE * float(cfg.exact_tolerance)) & (lam_p[:, 0] >= SD_FLOOR**2).view(-1, 1)
    t_e, k_e = multi.nonzero(as_tuple=True)
    E = int(t_e.numel())
    if E == 0:
        return None
    sig_e = sig[t_e, :, k_e]  # (E, N)
    M = int(sig_e.sum(1).max())
    rank = sig_e.cumsum(1) - 1  # slot of each pedestrian in its entry's padded list
    e_i, o_i = sig_e.nonzero(as_tuple=True)
    ped_o = torch.zeros(E, M, dtype=torch.long, device=positions.device)
    ped_ok = torch.zeros(E, M, dtype=torch.bool, device=positions.device)
    ped_o[e_i, rank[e_i, o_i]] = o_i
    ped_ok[e_i, rank[e_i, o_i]] = True
    en = _Entries(positions[k_e, t_e], lam_p.sqrt()[t_e], fcs[t_e], fsn[t_e], t_e, ped_o, ped_ok)
    if geo[0] == "disk":  # one set of tables for the (pedestrian, step) pairs of every entry, Sigma_o alone
        T = mean.shape[1]
        ot_u = torch.unique(ped_o[ped_ok] * T + t_e.view(-1, 1).expand_as(ped_o)[ped_ok])
        lam_u, c_u, s_u = principal_frame(cov.reshape(-1, 2, 2).index_select(0, ot_u))
        _, iso_u, nl_u, (tabs, rows) = _disk_pair_tables(None, geo[2], lam_u)
        ot_idx = torch.full((mean.shape[0] * T,), -1, dtype=torch.long, device=positions.device)
        ot_idx[ot_u] = torch.arange(ot_u.shape[0], device=positions.device)
        geo = (*geo[:6], (tabs, ot_idx, lam_u, c_u, s_u, iso_u, nl_u, rows))
    p_cond = _robot_expectation(float(cfg.exact_tolerance), en, ped_sd, mean, cov, geo, stats)
    weak = torch.where(sig_e, torch.zeros_like(sig_e, dtype=probs.dtype), probs[t_e, :, k_e])  # (E, N) below tol
    log_weak = torch.log1p(-weak).sum(dim=1)
    stats.update(conditioned=E, conditioned_pairs=int(e_i.numel()))
    return t_e, k_e, joint_from_log(torch.log1p(-p_cond) + log_weak)


def exact_risk(cfg, positions: torch.Tensor, robot_cov: torch.Tensor, mean: torch.Tensor, cov: torch.Tensor, info: dict | None = None) -> torch.Tensor:
    """positions (K, T, 2), robot_cov (T, 2, 2), tube mean (N, T, 2), cov (N, T, 2, 2)
    -> P_hat (K, T).

    1 - prod_o (1 - P_o) with P_o under S = Sigma_o + Sigma_p (exact with a deterministic
    robot or one pedestrian); where >= 2 pedestrians matter and Sigma_p > 0 (and
    ``exact_tolerance`` < 1) the joint conditioned on the robot position, integrated to
    that absolute error (``_conditioned``), replaces it."""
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
    probs, log_free = _pair_probs(positions, mean, S, rel, region, L, R, fcs, fsn, nodes)  # (T, N, K), (T, K)
    P = joint_from_log(log_free)  # (T, K)
    stats = dict(pairs=int(rel.sum()), conditioned=0, conditioned_pairs=0, gh_nodes=0, adaptive=0, robot_cells=0)
    if float(cfg.exact_tolerance) < 1.0:
        # rollout-independent: the pedestrians' stds per (o, t), minor first
        ped_sd = torch.linalg.eigvalsh(cov).clamp(min=0.0).sqrt()
        geo_args = (region, L, R, fcs, fsn, nodes)
        got = _conditioned(cfg, positions, mean, cov, ped_sd, probs, lam_p, fcs, fsn, geo_args, stats)
        if got is not None:
            t_e, k_e, P_e = got
            P[t_e, k_e] = P_e
    if info is not None:
        info.update(stats)
    return P.transpose(0, 1).contiguous()
