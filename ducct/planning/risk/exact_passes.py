"""The exact model's compiled CPU passes (numba), for ``exact.py``.

Each pass does the float32 operations of a chain of torch ops in ``exact.py`` in the same
order, in one loop: identical results without the chain's per-op dispatch, full-size
temporaries and index gathers. ``exact.py`` calls a pass on a CPU in float32 outside
torch.compile's tracing (``kernels.cpu_pass``) and keeps the torch ops as its twin
elsewhere; tests/planning/test_risk_exact_passes.py compares each pair bitwise. sqrt
stays in torch (its float32 result depends on the CPU's vector code), so the line rule
is two passes around one torch sqrt.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ducct.planning.kernels import tmax, tmin


@njit(inline="always")
def _table_read(a, r, lo, inv, coef, n_int, top, point, R):  # pragma: no cover - compiled
    """``disk_lookup`` at one distance a of table row r (float32 throughout)."""
    u = tmin(tmax((a - lo[r]) * inv[r], np.float32(0.0)), top)
    j = np.floor(u)
    t = u - j
    i = np.int64(j) + r * n_int
    v = coef[0, i] + (coef[1, i] + (coef[2, i] + coef[3, i] * t) * t) * t
    v = tmin(tmax(v, np.float32(0.0)), np.float32(1.0))
    if point[r]:
        v = np.float32(1.0) if a <= R else np.float32(0.0)
    return v


@njit(cache=True, nogil=True)
def disk_lookup_cpu(a, row, lo, inv, coef, n_int, top, point, R, out):  # pragma: no cover - compiled
    """``disk_lookup`` on a (A, B) with one table row per a-row, row (A,) -> out (A, B)."""
    for p in range(a.shape[0]):
        r = row[p]
        for k in range(a.shape[1]):
            out[p, k] = _table_read(a[p, k], r, lo, inv, coef, n_int, top, point, R)


@njit(cache=True, nogil=True)
def line_open_cpu(m, dist, sa, sb, sd, lam_ok, mg, c, s, major, order, xi, R, z2, floor2):  # pragma: no cover - compiled
    """The elongated pairs' triple classification and the line rule's squared distances
    (``_pairwise_disk``'s far / deep / ``_disk_negligible`` tests and ``_line_args``):
    m (P, K, 2), dist (P, K), S's entries sa, sb (symmetrised), sd (P,), lam_ok (P,) minor
    variance >= SD_FLOOR^2, mg (P,) 6 major stds, major axis c, s (P,) and excess std major
    (P,), line order (P,) (0: the 1-D reduction), xi (13, 12) the nodes per order.
    -> (sub (P, K) 1 for deep triples else 0, flat (n_line,) the line triples' p K + k in
    row-major order, q (sum of their orders,) the squared distances of their nodes, flat0
    (n_0,) the triples left to the 1-D reduction)."""
    P, K = dist.shape
    sub = np.zeros((P, K), dtype=np.float32)
    n_line = 0
    n_q = 0
    n_0 = 0
    state = np.zeros((P, K), dtype=np.uint8)  # 1: line, 2: 1-D reduction
    for p in range(P):
        for k in range(K):
            d = dist[p, k]
            if R - d > mg[p]:
                sub[p, k] = np.float32(1.0)
            if not ((d - R <= mg[p]) and (R - d <= mg[p])):
                continue
            x, y = m[p, k, 0], m[p, k, 1]
            msm = x * x * sa[p] + np.float32(2.0) * x * y * sb[p] + y * y * sd[p]
            d2 = d * d
            gap = d - R
            if lam_ok[p] and gap > np.float32(0.0) and gap * gap * d2 > z2 * tmax(msm, floor2 * d2):
                continue
            if order[p] > 0:
                state[p, k] = 1
                n_line += 1
                n_q += order[p]
            else:
                state[p, k] = 2
                n_0 += 1
    flat = np.empty(n_line, dtype=np.int64)
    q = np.empty(n_q, dtype=np.float32)
    flat0 = np.empty(n_0, dtype=np.int64)
    i = 0
    iq = 0
    i0 = 0
    for p in range(P):
        n = order[p]
        for k in range(K):
            st = state[p, k]
            if st == 1:
                flat[i] = p * K + k
                i += 1
                x, y = m[p, k, 0], m[p, k, 1]
                mu_b = c[p] * x + s[p] * y
                mu_a = -s[p] * x + c[p] * y
                aa = mu_a * mu_a
                for j in range(n):
                    b = mu_b + major[p] * xi[n, j]
                    q[iq] = aa + b * b
                    iq += 1
            elif st == 2:
                flat0[i0] = p * K + k
                i0 += 1
    return sub, flat, q, flat0


@njit(cache=True, nogil=True)
def line_sum_cpu(a, flat, order, wt, row, K, lo, inv, coef, n_int, top, point, R, sub):  # pragma: no cover - compiled
    """The line rule's Gauss-Hermite sums (``_line_sum``): the distances a of the nodes of
    the triples flat (p K + k, the layout of ``line_open_cpu``), the pair's order (P,),
    weights wt (13, 12) per order and table row (P,) -> sub.flat[flat] (sub (P, K))."""
    iq = 0
    for i in range(flat.shape[0]):
        p = flat[i] // K
        k = flat[i] - p * K
        n = order[p]
        r = row[p]
        acc = _table_read(a[iq], r, lo, inv, coef, n_int, top, point, R) * wt[n, 0]
        for j in range(1, n):
            acc = acc + _table_read(a[iq + j], r, lo, inv, coef, n_int, top, point, R) * wt[n, j]
        iq += n
        sub[p, k] = acc


@njit(cache=True, nogil=True)
def sq_norm_cpu(m, out):  # pragma: no cover - compiled
    """x * x + y * y of m (A, B, 2) -> out (A, B) (``_hypot`` before its sqrt)."""
    for p in range(m.shape[0]):
        for k in range(m.shape[1]):
            x, y = m[p, k, 0], m[p, k, 1]
            out[p, k] = x * x + y * y


@njit(cache=True, nogil=True)
def union_rel_cpu(p_hat, sd, c, s, ce, u, ci, ot, mean, m, d2):  # pragma: no cover - compiled
    """``_union_at``'s relative means: the robot at p_hat_e + V_e diag(sd_e) u of the
    entries e = ce[ci[r]] (u (Cu, Q, 2), Cu = 1: the same nodes for every entry), the
    pedestrian mean[ot[r]] -> m (Rw, Q, 2) = mean - p and d2 (Rw, Q) = |m|^2."""
    for r in range(ci.shape[0]):
        i = ci[r]
        e = ce[i]
        iu = i if u.shape[0] > 1 else 0
        ce_, se_ = c[e], s[e]
        mx0, my0 = mean[ot[r], 0], mean[ot[r], 1]
        for q in range(u.shape[1]):
            a = sd[e, 0] * u[iu, q, 0]
            b = sd[e, 1] * u[iu, q, 1]
            px = p_hat[e, 0] + (ce_ * a - se_ * b)
            py = p_hat[e, 1] + (se_ * a + ce_ * b)
            mx = mx0 - px
            my = my0 - py
            m[r, q, 0] = mx
            m[r, q, 1] = my
            d2[r, q] = mx * mx + my * my


@njit(cache=True, nogil=True)
def pair_rel_cpu(mu, positions, t_idx, out):  # pragma: no cover - compiled
    """``_pair_probs``' relative means: out (P, K, 2) = mu[p] - positions[k, t_idx[p]] for
    the pairs' means mu (P, 2) and the rollouts positions (K, T, 2)."""
    for p in range(mu.shape[0]):
        t = t_idx[p]
        mx, my = mu[p, 0], mu[p, 1]
        for k in range(positions.shape[0]):
            out[p, k, 0] = mx - positions[k, t, 0]
            out[p, k, 1] = my - positions[k, t, 1]
