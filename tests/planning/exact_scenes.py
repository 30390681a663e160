"""Scenes of the exact model's accuracy class (issue 30) and a float64 brute force.

The class: 1-8 pedestrians, pedestrian stds 0.005-0.5 m in any orientation with
elongation up to 50:1, means within 2 m of the robot, robot covariance stds 0-0.5 m in
any orientation, disk (r = 0.8 m) and square (side 0.8 m, axes along Sigma_p) regions.

Used by test_risk_exact_class.py and by docs/results/risk-exact-error/run.py (the error
table of docs/risk-models.md)."""

from __future__ import annotations

import math

import numpy as np
import torch

from ducct.messages import PredictionTube
from ducct.planning.risk import RiskConfig, estimate_risk

R_DISK, SIDE = 0.8, 0.8


def rot_cov(s1: float, s2: float, theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    V = np.array([[c, -s], [s, c]])
    return V @ np.diag([s1 * s1, s2 * s2]) @ V.T


LOG_SD = (math.log(0.005), math.log(0.5))  # pedestrian major std, log-uniform
LOG_ELONG = (0.0, math.log(50.0))  # major / minor, log-uniform; minor floored at 5 mm
REACH, ROBOT_SD, N_MAX = 2.0, 0.5, 8


def build(robot, peds):
    """Scene parameters -> (robot cov (2, 2), means (n, 2), covs (n, 2, 2)), robot at the
    origin. robot = (std 1, std 2, angle); each pedestrian = (distance, bearing, log major
    std, log elongation, angle): the hypothesis strategy's draws (test_risk_exact_class)."""
    rs1, rs2, rth = robot
    mus, covs = [], []
    for r, a, lmaj, lel, th in peds:
        major = math.exp(lmaj)
        mus.append([r * math.cos(a), r * math.sin(a)])
        covs.append(rot_cov(major, max(major / math.exp(lel), 0.005), th))
    return rot_cov(rs1, rs2, rth), np.array(mus), np.stack(covs)


def class_scene(rng: np.random.Generator):
    """One scene of the class, each parameter uniform on the hypothesis strategy's range
    (test_risk_exact_class). -> (robot cov (2, 2), means (n, 2), covs (n, 2, 2))."""
    n = int(rng.integers(1, N_MAX + 1))
    robot = (rng.uniform(0, ROBOT_SD), rng.uniform(0, ROBOT_SD), rng.uniform(0, math.pi))
    peds = [(rng.uniform(0, REACH), rng.uniform(0, 2 * math.pi), rng.uniform(*LOG_SD), rng.uniform(*LOG_ELONG),
             rng.uniform(0, math.pi)) for _ in range(n)]
    return build(robot, peds)


def issue_scene(rng: np.random.Generator):
    """The issue's family: 1-4 pedestrians within 1.2 m, stds 0.01-0.4 m (isotropic or
    elongated), robot eigen-stds 0.02-0.28 m."""
    n = int(rng.integers(1, 5))
    rc = rot_cov(*rng.uniform(0.02, 0.28, 2), rng.uniform(0, math.pi))
    r = 1.2 * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(0, 2 * math.pi, n)
    mus = np.stack((r * np.cos(a), r * np.sin(a)), -1)
    covs = []
    for _ in range(n):
        s1 = rng.uniform(0.01, 0.4)
        s2 = s1 if rng.uniform() < 0.5 else rng.uniform(0.01, 0.4)
        covs.append(rot_cov(s1, s2, rng.uniform(0, math.pi)))
    return rc, mus, np.stack(covs)


# The issue's worst scene, reconstructed (its parameters were not recorded): 2 pedestrians,
# robot eigen-stds (0.08, 0.26) m, disk probability 0.728. Found among 400 scenes of the
# issue's family with the robot stds fixed (numpy seed 2026) as the one the old 4 x 4
# rule missed most near that probability, its means then scaled by 1.04 to reach 0.728:
# one wide isotropic pedestrian (0.259 m) 1.03 m away, one sharp (0.033 m) 0.65 m away.
WORST = (
    rot_cov(0.26, 0.08, 2.5212),
    np.array([[0.0212, -1.0277], [0.5374, -0.3578]]),
    np.stack([rot_cov(0.2591, 0.2591, 0.0), rot_cov(0.03287, 0.03287, 0.0)]),
)


def frame(rc: np.ndarray) -> np.ndarray:
    """Sigma_p's principal axes as columns, major first (the square's axes)."""
    lam, V = np.linalg.eigh(rc)
    return V[:, ::-1]


def brute(rc, mus, covs, region: str, n: int, rng: np.random.Generator, chunk: int = 200_000):
    """float64 Monte Carlo of P(any pedestrian centre minus the robot's in the region),
    one shared robot draw per sample. -> (probability, standard error)."""
    V = frame(rc)
    hits = 0
    done = 0
    while done < n:
        m = min(chunk, n - done)
        p = rng.multivariate_normal(np.zeros(2), rc, size=m, method="eigh")
        hit = np.zeros(m, dtype=bool)
        for mu, c in zip(mus, covs):
            d = rng.multivariate_normal(mu, c, size=m, method="eigh") - p
            hit |= ((d * d).sum(-1) <= R_DISK**2) if region == "disk" else (np.abs(d @ V) <= 0.5 * SIDE).all(-1)
        hits += int(hit.sum())
        done += m
    q = hits / n
    return q, math.sqrt(max(q * (1 - q), 1.0 / n) / n)


def model(rc, mus, covs, region: str, **kw) -> float:
    """The exact model (float64) at a robot at the origin."""
    mu, cov = torch.tensor(mus), torch.tensor(covs)
    tube = PredictionTube(np.arange(len(mus)), mu, mu[:, None].contiguous(), cov[:, None].contiguous())
    cfg = RiskConfig(model="exact", region=region, **kw)
    return float(estimate_risk(cfg, torch.zeros(1, 1, 2, dtype=torch.float64), torch.tensor(rc).view(1, 2, 2), tube).p[0, 0])
