"""Independent numpy/scipy references for the risk tests (no ducct code).

``brute_force_paper`` integrates the paper model's risk integral on a fine midpoint
grid in float64; ``mc_both`` samples robot and pedestrian positions and counts
overlaps (the event the exact model predicts)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import erf


def rot_cov(s1: float, s2: float, theta: float) -> np.ndarray:
    """R(theta) diag(s1^2, s2^2) R(theta)^T, (2, 2)."""
    R = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    return R @ np.diag([s1 * s1, s2 * s2]) @ R.T


def _frame(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (2,) and eigenvectors (2, 2) as columns; the map frame for an
    isotropic / zero matrix (the square's axes are then the map axes)."""
    if abs(S[0, 0] - S[1, 1]) < 1e-15 and abs(S[0, 1]) < 1e-15:
        return np.array([S[0, 0], S[1, 1]]), np.eye(2)
    w, V = np.linalg.eigh(S)
    return w, V


def erf_kernel(d: np.ndarray, S: np.ndarray, L: float) -> np.ndarray:
    """P(point in the square of half side L around the uncertain robot), d = x - p_hat
    (..., 2), robot position ~ N(p_hat, S); S = 0 -> indicator."""
    w, V = _frame(S)
    xi = d @ V  # principal coordinates
    out = np.ones(d.shape[:-1])
    for i in range(2):
        if w[i] <= 1e-14:
            out = out * (np.abs(xi[..., i]) <= L)
        else:
            s = math.sqrt(2 * w[i])
            out = out * 0.5 * (erf((xi[..., i] + L) / s) - erf((xi[..., i] - L) / s))
    return out


def clipped_density(x: np.ndarray, mu: np.ndarray, S: np.ndarray) -> np.ndarray:
    """min(1, N(x; mu, S)), x (..., 2)."""
    d = x - mu
    Si = np.linalg.inv(S)
    q = np.einsum("...i,ij,...j->...", d, Si, d)
    return np.minimum(1.0, np.exp(-0.5 * q) / (2 * math.pi * math.sqrt(np.linalg.det(S))))


def brute_force_paper(pos, robot_cov, means, covs, kernel: str, side: float, r: float,
                      h: float = 0.004) -> dict[str, np.ndarray]:
    """The paper-model risk of one step for rollout positions pos (K, 2).

    robot_cov (2, 2); means (N, 2), covs (N, 2, 2) pedestrian Gaussians; kernel erf
    (square of ``side`` in robot_cov's principal frame) or disk (radius r, robot_cov
    ignored). Box B = rollout box inflated by side/2 (erf) or r (disk); P_joint from
    the clipped densities; paper M/A int_B P_joint k, area int_B P_joint k, self
    M int_B P_joint k / int_B k. Midpoint rule on cells of size ~h -> {normalisation: (K,)}."""
    pos = np.asarray(pos, dtype=float)
    infl = 0.5 * side if kernel == "erf" else r
    lo = pos.min(0) - infl
    hi = pos.max(0) + infl
    nx = int(math.ceil((hi[0] - lo[0]) / h))
    ny = int(math.ceil((hi[1] - lo[1]) / h))
    hx, hy = (hi[0] - lo[0]) / nx, (hi[1] - lo[1]) / ny
    xs = lo[0] + (np.arange(nx) + 0.5) * hx
    ys = lo[1] + (np.arange(ny) + 0.5) * hy
    X = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1)  # (nx, ny, 2)
    om = np.ones(X.shape[:-1])
    for mu, S in zip(means, covs):
        om *= 1.0 - clipped_density(X, np.asarray(mu), np.asarray(S))
    pj = 1.0 - om
    M = side * side if kernel == "erf" else math.pi * r * r
    A = (hi[0] - lo[0]) * (hi[1] - lo[1])
    out = {"paper": [], "area": [], "self": []}
    for p in pos:
        d = X - p
        if kernel == "erf":
            k = erf_kernel(d, np.asarray(robot_cov, dtype=float), 0.5 * side)
        else:
            k = ((d * d).sum(-1) <= r * r).astype(float)
        I = (pj * k).sum() * hx * hy
        D = k.sum() * hx * hy
        out["paper"].append(M / A * I)
        out["area"].append(I)
        out["self"].append(M * I / D)
    return {k: np.array(v) for k, v in out.items()}


def mc_both(p_hat, robot_cov, mu, cov, region: str, side: float, r: float, n: int, rng: np.random.Generator):
    """Brute-force MC of one pedestrian's collision probability with both
    uncertainties: robot p ~ N(p_hat, robot_cov), pedestrian x ~ N(mu, cov), collision
    if x - p lies in the square of ``side`` (axes = robot_cov's principal frame) or in
    the disk of radius r. -> (probability, standard error)."""
    p = rng.multivariate_normal(np.asarray(p_hat, float), np.asarray(robot_cov, float), size=n, method="eigh")
    x = rng.multivariate_normal(np.asarray(mu, float), np.asarray(cov, float), size=n, method="eigh")
    d = x - p
    if region == "disk":
        hit = (d * d).sum(-1) <= r * r
    else:
        _, V = _frame(np.asarray(robot_cov, float))
        xi = d @ V
        hit = (np.abs(xi) <= 0.5 * side).all(-1)
    q = hit.mean()
    return q, math.sqrt(max(q * (1 - q), 1.0 / n) / n)


# ------------------------------------------------------------- checks of the references

def test_reference_erf_kernel_integrates_to_side_squared():
    S = rot_cov(0.2, 0.05, 0.7)
    h = 0.01
    xs = np.arange(-2.0, 2.0, h) + h / 2
    X = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1)
    assert erf_kernel(X, S, 0.4).sum() * h * h == pytest.approx(0.64, rel=1e-4)


def test_reference_mc_matches_ncx2_isotropic_disk():
    from scipy.stats import ncx2

    rng = np.random.default_rng(0)
    q, se = mc_both([0.0, 0.0], 0.01 * np.eye(2), [0.9, 0.3], 0.04 * np.eye(2), "disk", 0.8, 0.8, 200_000, rng)
    s2 = 0.05
    ref = ncx2.cdf(0.64 / s2, 2, (0.81 + 0.09) / s2)
    assert abs(q - ref) < 3 * se
