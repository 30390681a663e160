"""The risk grid's compiled CPU passes (numba), for ``grid.py``.

Each pass does the float32 operations of a chain of torch ops in ``grid.py`` in the same
order, in one loop: identical results without the chain's per-op dispatch and full-size
temporaries. ``grid.py`` calls a pass on a CPU in float32 outside torch.compile's tracing
(``kernels.cpu_pass``) and keeps the torch ops as its twin elsewhere; the tests compare
each pair bitwise. Transcendental functions (exp, erf, log, sqrt), matmuls, FFTs and
lerps stay in torch (their results depend on the CPU's vector code).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ducct.planning.kernels import tmax, tmin


_F32_HALF, _F32_TWO, _F32_EPS = np.float32(0.5), np.float32(2.0), np.float32(1e-12)


@njit(cache=True, nogil=True)
def _trapezoid_cdf_scalar(d, amax, bmin, mid, top, den):  # pragma: no cover - compiled
    """``_trapezoid_cdf`` at one d, with amax, bmin (clamped), mid = 0.5 (amax + bmin),
    top = amax + bmin and den = 2 amax bmin precomputed as the torch path rounds them."""
    u = tmin(tmax(d + mid, np.float32(0.0)), top)
    m = tmin(u, bmin)
    r = tmax(u - amax, np.float32(0.0))
    return (m * (u + u - m) - r * r) / den


@njit(cache=True, nogil=True)
def _slab_consts(a, b):  # pragma: no cover - compiled
    """One step's constants of ``_trapezoid_cdf`` for the cell projections a, b (float32):
    (amax, bmin clamped, mid, top, den), each rounded as the torch path rounds it."""
    amax = tmax(a, b)
    bmin = tmax(tmin(a, b), _F32_EPS)
    return amax, bmin, _F32_HALF * (amax + bmin), amax + bmin, _F32_TWO * amax * bmin


@njit(cache=True, nogil=True)
def _rotated_cover_cpu(cs, sn, u1, u2, half, h1, h2, out):  # pragma: no cover - compiled
    """``_rotated_cover`` on float32 arrays into out (Ta, H, W)."""
    zero, one = np.float32(0.0), np.float32(1.0)
    for t in range(out.shape[0]):
        c, s = cs[t], sn[t]
        ac, as_ = abs(c), abs(s)
        ax, bx, mx, tx, dx = _slab_consts(h1[t] * ac, h2[t] * as_)
        ay, by, my, ty, dy = _slab_consts(h1[t] * as_, h2[t] * ac)
        hx, hy = half[t, 0], half[t, 1]
        for i in range(out.shape[1]):
            cu, su = c * u1[t, i], s * u1[t, i]
            for j in range(out.shape[2]):
                x = cu - s * u2[t, j]
                y = su + c * u2[t, j]
                fx = _trapezoid_cdf_scalar(hx - x, ax, bx, mx, tx, dx) - _trapezoid_cdf_scalar(-hx - x, ax, bx, mx, tx, dx)
                fy = _trapezoid_cdf_scalar(hy - y, ay, by, my, ty, dy) - _trapezoid_cdf_scalar(-hy - y, ay, by, my, ty, dy)
                out[t, i, j] = tmin(tmax(fx, zero), one) * tmin(tmax(fy, zero), one)


_SQRT2, _SQRT_2PI = math.sqrt(2.0), math.sqrt(2.0 * math.pi)


@njit(cache=True, nogil=True, error_model="numpy")  # x / 0 -> inf / nan, as numpy and torch
def _cum_args_cpu(n0, step, ss, x, b, q):  # pragma: no cover - compiled
    """x = n step (n = n0, n0 + 1, ...), u = x / ss and erf's argument b = u / sqrt 2,
    exp's q = (-0.5 u) u, (Ta, M) float32 each; step, ss (Ta, 1)."""
    r2, mhalf = np.float32(_SQRT2), np.float32(-0.5)
    for t in range(x.shape[0]):
        for i in range(x.shape[1]):
            xv = np.float32(n0 + i) * step[t, 0]
            u = xv / ss[t, 0]
            x[t, i] = xv
            b[t, i] = u / r2
            q[t, i] = mhalf * u * u


@njit(cache=True, nogil=True, error_model="numpy")  # x / 0 -> inf / nan, as numpy and torch
def _cum_values_cpu(x, erf_b, exp_q, ss, tiny, up, psi):  # pragma: no cover - compiled
    """Gs = (x 0.5) (1 + erf) + (ss exp) / sqrt(2 pi) (max(x, 0) where tiny, the box limit)
    and psi = Gs[:, up:] - Gs[:, :-up] (Ta, M - up), float32 as the torch ops round them."""
    half, one, zero, r2pi = np.float32(0.5), np.float32(1.0), np.float32(0.0), np.float32(_SQRT_2PI)
    M = x.shape[1]
    g = np.empty(M, np.float32)
    for t in range(x.shape[0]):
        for i in range(M):
            if tiny[t, 0]:
                g[i] = x[t, i] if (x[t, i] >= zero or x[t, i] != x[t, i]) else zero  # clamp(min=0) keeps NaN
            else:
                g[i] = x[t, i] * half * (one + erf_b[t, i]) + ss[t, 0] * exp_q[t, i] / r2pi
        for i in range(M - up):
            psi[t, i] = g[i + up] - g[i]


@njit(cache=True, nogil=True)
def _corner_values_cpu(C, i0, j0, v) -> bool:  # pragma: no cover - compiled
    """``_corner_values`` into v; False (v unfinished) if an index is not a node of the
    lattice with a neighbour after it (0 <= i0 <= Hn - 2, 0 <= j0 <= Wn - 2)."""
    Hn, Wn = C.shape[2], C.shape[3]
    for t in range(i0.shape[0]):
        for e in range(2):
            for k in range(i0.shape[2]):
                a, b = i0[t, e, k], j0[t, e, k]
                if not (a >= 0.0 and a <= Hn - 2 and b >= 0.0 and b <= Wn - 2):
                    return False
    for t in range(v.shape[0]):
        for c in range(v.shape[1]):
            for je in range(2):
                for ie in range(2):
                    for k in range(v.shape[5]):
                        a, b = int(i0[t, ie, k]), int(j0[t, je, k])
                        v[t, c, 0, je, ie, k] = C[t, c, a, b]
                        v[t, c, 1, je, ie, k] = C[t, c, a, b + 1]
                        v[t, c, 2, je, ie, k] = C[t, c, a + 1, b]
                        v[t, c, 3, je, ie, k] = C[t, c, a + 1, b + 1]
    return True


@njit(cache=True, nogil=True)
def _bilinear_sublattice_cpu(J, i0, wi, j0, wj, row0, up, out):  # pragma: no cover - compiled
    """``_bilinear_sublattice`` on float32 arrays into out (Ta, C, K)."""
    one = np.float32(1.0)
    for t in range(out.shape[0]):
        r0 = int(row0[t])
        for k in range(out.shape[2]):
            a, b = int(i0[t, k]), int(j0[t, k])
            sa, na, sa1, na1 = a % up, a // up - r0, (a + 1) % up, (a + 1) // up - r0
            sb, nb, sb1, nb1 = b % up, b // up, (b + 1) % up, (b + 1) // up
            p, q = wi[t, k], wj[t, k]
            for c in range(out.shape[1]):
                v00, v01 = J[t, c, sa, sb, na, nb], J[t, c, sa, sb1, na, nb1]
                v10, v11 = J[t, c, sa1, sb, na1, nb], J[t, c, sa1, sb1, na1, nb1]
                out[t, c, k] = (one - p) * ((one - q) * v00 + q * v01) + p * ((one - q) * v10 + q * v11)


_LOG_ZERO = -1e30  # log(norm) of a padded pedestrian: density 0


@njit(cache=True, nogil=True)
def _log_factors_cpu(terms, pv, u1, u2, A, B):  # pragma: no cover - compiled
    """The exponents A = log(norm) - (0.5 M11 d1) d1 (Ta, Nr, H) and B = (-0.5 M22 d2) d2
    (Ta, Nr, W) of ``_one_minus_on_grid``, float32 as the torch ops round them."""
    half, mhalf, zero_log = np.float32(0.5), np.float32(-0.5), np.float32(_LOG_ZERO)
    for t in range(A.shape[0]):
        for o in range(A.shape[1]):
            c1, c2, M11, M22 = terms[t, o, 0], terms[t, o, 1], terms[t, o, 2], terms[t, o, 4]
            ln = terms[t, o, 5] if pv[t, o] else zero_log
            a, b = half * M11, mhalf * M22
            for i in range(A.shape[2]):
                d1 = u1[t, i] - c1
                A[t, o, i] = ln - a * d1 * d1
            for j in range(B.shape[2]):
                d2 = u2[t, j] - c2
                B[t, o, j] = b * d2 * d2


@njit(cache=True, nogil=True)
def _log_factor_matrices_cpu(terms, pv, u1, u2, left, right):  # pragma: no cover - compiled
    """``_one_minus_on_grid``'s rank-3 factors for torch.bmm: left (Ta Nr, H, 3) rows
    (A_i, 1, C_i = -M12 d1_i), right (Ta Nr, 3, W) rows (1, B_j, d2_j)."""
    half, mhalf, zero_log, one = np.float32(0.5), np.float32(-0.5), np.float32(_LOG_ZERO), np.float32(1.0)
    Nr = pv.shape[1]
    for t in range(pv.shape[0]):
        for o in range(Nr):
            r = t * Nr + o
            c1, c2, M11, M12, M22 = terms[t, o, 0], terms[t, o, 1], terms[t, o, 2], terms[t, o, 3], terms[t, o, 4]
            ln = terms[t, o, 5] if pv[t, o] else zero_log
            a, b, m = half * M11, mhalf * M22, -M12
            for i in range(left.shape[1]):
                d1 = u1[t, i] - c1
                left[r, i, 0] = ln - a * d1 * d1
                left[r, i, 1] = one
                left[r, i, 2] = m * d1
            for j in range(right.shape[2]):
                d2 = u2[t, j] - c2
                right[r, 0, j] = one
                right[r, 1, j] = b * d2 * d2
                right[r, 2, j] = d2


@njit(cache=True, nogil=True)
def _separable_one_minus_cpu(E1, E2, clip, out):  # pragma: no cover - compiled
    """prod_o (1 - E1[o, i] E2[o, j]) (each factor clamped at 0 when clip) into out
    (Ta, H, W): the torch ops' float32 products, in the order o = 0, 1, ... of torch.prod,
    accumulated in out with j innermost (contiguous: the loop vectorises)."""
    zero, one = np.float32(0.0), np.float32(1.0)
    for t in range(out.shape[0]):
        for o in range(E1.shape[1]):
            for i in range(out.shape[1]):
                e = E1[t, o, i]
                row = out[t, i]
                for j in range(out.shape[2]):
                    x = one - e * E2[t, o, j]
                    if clip:
                        x = tmax(x, zero)
                    row[j] = x if o == 0 else row[j] * x


@njit(cache=True, nogil=True)
def _packed_order(sel_row, order):  # pragma: no cover - compiled
    """``_packing``'s order for one row: the true entries' indices, then the false ones',
    each ascending (a stable argsort of ~sel), into order (as many as it holds); returns
    the number of true entries."""
    n, m = 0, order.shape[0]
    for i in range(sel_row.shape[0]):
        if sel_row[i]:
            if n < m:
                order[n] = i
            n += 1
    j = n
    for i in range(sel_row.shape[0]):
        if j >= m:
            break
        if not sel_row[i]:
            order[j] = i
            j += 1
    return n


@njit(cache=True, nogil=True)
def _pack_rows_cpu(terms, sel, out, pv):  # pragma: no cover - compiled
    """``_pack`` into out (Ta, Ns, D), pv (Ta, Ns)."""
    order = np.empty(out.shape[1], np.int64)
    for t in range(out.shape[0]):
        n = _packed_order(sel[t], order)
        for q in range(out.shape[1]):
            pv[t, q] = q < n
            out[t, q, :] = terms[t, order[q], :]


@njit(cache=True, nogil=True, error_model="numpy")  # x / 0 -> inf / nan, as numpy and torch
def _ped_terms_cpu(mean, lam, co, so, norm, ctr, cs, sn, sel, ta, terms, norm_out, pv):  # pragma: no cover - compiled
    """``_gather_peds`` + ``_ped_terms`` (without the log) on float32 arrays: per step t and
    packed slot q, pedestrian o = order[q] at horizon step ta[t]."""
    one = np.float32(1.0)
    order = np.empty(terms.shape[1], np.int64)
    for t in range(terms.shape[0]):
        n = _packed_order(sel[t], order)
        s_t, c_t = sn[t], cs[t]
        for q in range(terms.shape[1]):
            o, h = order[q], ta[t]
            pv[t, q] = q < n
            qx = mean[o, h, 0] - ctr[t, 0]
            qy = mean[o, h, 1] - ctr[t, 1]
            c_o, s_o = co[o, h], so[o, h]
            a1 = c_o * c_t + s_o * s_t
            b1 = -c_o * s_t + s_o * c_t
            a2 = -s_o * c_t + c_o * s_t
            b2 = s_o * s_t + c_o * c_t
            il1 = (one / lam[o, h, 0]) * one  # torch's 1.0 / x: reciprocal(x) * 1.0
            il2 = (one / lam[o, h, 1]) * one
            terms[t, q, 0] = c_t * qx + s_t * qy
            terms[t, q, 1] = -s_t * qx + c_t * qy
            terms[t, q, 2] = a1 * a1 * il1 + a2 * a2 * il2
            terms[t, q, 3] = a1 * b1 * il1 + a2 * b2 * il2
            terms[t, q, 4] = b1 * b1 * il1 + b2 * b2 * il2
            norm_out[t, q] = norm[o, h]
