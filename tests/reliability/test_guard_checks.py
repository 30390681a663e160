"""The guard's compiled checks give the verdicts of their numpy definitions."""

import numpy as np
import pytest
import torch

from ducct.guard import PSD_TOL, is_psd, tube_ok


def _is_psd_reference(c: np.ndarray) -> bool:
    """The definition: finite, symmetric within PSD_TOL * scale, smallest eigenvalue of the
    symmetrised matrices >= -PSD_TOL * scale, scale = max(1, max |c|)."""
    if not np.isfinite(c).all():
        return False
    scale = max(1.0, float(np.abs(c).max()))
    if np.abs(c - np.swapaxes(c, -1, -2)).max() > PSD_TOL * scale:
        return False
    return bool(np.linalg.eigvalsh(0.5 * (c + np.swapaxes(c, -1, -2))).min() >= -PSD_TOL * scale)


def _matrices(rng: np.random.Generator, d: int, n: int) -> list[np.ndarray]:
    """PSD ones (weakly and strongly correlated, singular), indefinite by a little and by
    less than the tolerance, asymmetric, non-finite."""
    out = []
    for i in range(n):
        A = rng.normal(size=(d, d)) * rng.choice([1e-3, 1.0, 30.0])
        P = A @ A.T
        kind = i % 7
        if kind == 1:  # singular
            v = rng.normal(size=d)
            P = np.outer(v, v)
        elif kind == 2:  # indefinite: smallest eigenvalue pushed below the tolerance
            w, V = np.linalg.eigh(P)
            w[0] = -1e-6 * max(1.0, abs(w).max())
            P = (V * w) @ V.T
        elif kind == 3:  # indefinite within the tolerance
            w, V = np.linalg.eigh(P)
            w[0] = -1e-12
            P = (V * w) @ V.T
        elif kind == 4:  # asymmetric
            P = P.copy()
            P[0, d - 1] += 1e-6 * max(1.0, abs(P).max())
        elif kind == 5:
            P = P.copy()
            P[rng.integers(d), rng.integers(d)] = rng.choice([np.nan, np.inf, -np.inf])
        elif kind == 6:  # diagonal, dominant
            P = np.diag(rng.uniform(0.0, 2.0, size=d))
        out.append(P)
    return out


@pytest.mark.parametrize("d", [2, 3])
def test_is_psd_gives_the_eigenvalue_verdict(d):
    rng = np.random.default_rng(d)
    mats = _matrices(rng, d, 1400)
    got = [is_psd(P) for P in mats]
    assert got == [_is_psd_reference(P) for P in mats]
    assert 0.3 < np.mean(got) < 0.8  # both verdicts are exercised
    stacked = np.stack(mats[:7])  # a stack is PSD when every matrix is
    assert is_psd(stacked) == _is_psd_reference(stacked) is False
    assert is_psd(np.stack([mats[0], mats[6]])) is True
    assert is_psd(np.zeros((0, 3, 3))) is True


def _tube_ok_reference(cur: np.ndarray, m: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The former numpy expression of ``tube_ok``."""
    ok = np.isfinite(cur).all(-1) & np.isfinite(m).all(axis=(1, 2)) & np.isfinite(c).all(axis=(1, 2, 3))
    a, b, b2, d = c[..., 0, 0], c[..., 0, 1], c[..., 1, 0], c[..., 1, 1]
    one = np.asarray(1.0, dtype=c.dtype)
    tol = np.asarray(PSD_TOL, dtype=c.dtype) * np.maximum(np.abs(c).max(axis=(-2, -1), initial=0), one)
    with np.errstate(invalid="ignore", over="ignore"):
        psd = (a >= -tol) & (d >= -tol) & (np.abs(b - b2) <= tol) & (a * d - b * b2 >= -tol * np.maximum(tol, one))
    return ok & psd.all(-1)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_tube_ok_gives_the_closed_form_verdict(dtype):
    rng = np.random.default_rng(7)
    N, T = 400, 40
    A = rng.normal(size=(N, T, 2, 2)) * 0.3
    cov = A @ np.swapaxes(A, -1, -2)
    mean = rng.normal(size=(N, T, 2))
    cur = rng.normal(size=(N, 2))
    for n in range(0, N, 5):  # one fault in every fifth pedestrian, at a random step
        t, kind = rng.integers(T), (n // 5) % 6
        if kind == 0:
            cov[n, t, 0, 1] += 1e-3
        elif kind == 1:
            cov[n, t, 0, 0] = -1e-3
        elif kind == 2:  # det < 0 with a, c >= 0
            cov[n, t, 0, 1] = cov[n, t, 1, 0] = 2.0 * np.sqrt(cov[n, t, 0, 0] * cov[n, t, 1, 1]) + 1e-3
        elif kind == 3:
            cov[n, t, 1, 1] = np.nan
        elif kind == 4:
            mean[n, t, 0] = np.inf
        else:
            cur[n, 1] = -np.inf
    tensors = [torch.as_tensor(x, dtype=dtype) for x in (cur, mean, cov)]
    got = tube_ok(*tensors)
    assert got.dtype == torch.bool and got.shape == (N,)
    ref = _tube_ok_reference(*(x.numpy() for x in tensors))
    assert got.numpy().tolist() == ref.tolist()
    assert int((~got).sum()) == N // 5  # every planted fault caught, no clean one refused
