"""Scenes of the exact model's accuracy class (issue 30) and a float64 brute force.

The class: 1-8 pedestrians, pedestrian stds 0.005-0.5 m in any orientation with
elongation up to 50:1, means within 2 m of the robot, robot covariance stds 0-0.5 m in
any orientation, disk (r = 0.8 m) and square (side 0.8 m, axes along Sigma_p) regions.

``python tests/planning/exact_scenes.py [N_SCENES] [N_SAMPLES]`` prints the error
table of docs/risk-models.md (independent product, the old 4 x 4 Gauss-Hermite rule,
the adaptive rule) on the issue's family and on this class."""

from __future__ import annotations

import math
import sys

import numpy as np
import torch

from ducct.messages import PredictionTube
from ducct.planning.risk import RiskConfig, estimate_risk

R_DISK, SIDE = 0.8, 0.8


def rot_cov(s1: float, s2: float, theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    V = np.array([[c, -s], [s, c]])
    return V @ np.diag([s1 * s1, s2 * s2]) @ V.T


def class_scene(rng: np.random.Generator, n_max: int = 8, ped_sd=(0.005, 0.5), elong_max: float = 50.0,
                reach: float = 2.0, robot_sd=(0.0, 0.5)):
    """One scene of the class (log-uniform stds and elongations): robot at the origin.
    -> (robot cov (2, 2), means (n, 2), covs (n, 2, 2))."""
    n = int(rng.integers(1, n_max + 1))
    rc = rot_cov(*rng.uniform(*robot_sd, 2), rng.uniform(0, math.pi))
    r = reach * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(0, 2 * math.pi, n)
    mus = np.stack((r * np.cos(a), r * np.sin(a)), -1)
    covs = []
    for _ in range(n):
        major = math.exp(rng.uniform(math.log(ped_sd[0]), math.log(ped_sd[1])))
        elong = 1.0 if rng.uniform() < 0.3 else math.exp(rng.uniform(0, math.log(elong_max)))
        minor = max(major / elong, ped_sd[0])
        covs.append(rot_cov(major, minor, rng.uniform(0, math.pi)))
    return rc, mus, np.stack(covs)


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


def _main(argv: list[str]) -> None:
    """truth FILE N_SCENES N_SAMPLES | eval FILE OUT JSON_KW | table FILE OUT..."""
    import json

    cmd = argv[0]
    if cmd == "truth":
        path, n_sc, n_s = argv[1], int(argv[2]), int(argv[3])
        rows = []
        for fam, gen in (("issue", issue_scene), ("class", class_scene)):
            rng = np.random.default_rng({"issue": 30, "class": 31}[fam])
            for i in range(n_sc):
                rc, mus, covs = gen(rng)
                for region in ("disk", "square"):
                    q, se = brute(rc, mus, covs, region, n_s, np.random.default_rng([i, len(rows)]))
                    rows.append(dict(family=fam, region=region, rc=rc.tolist(), mus=mus.tolist(), covs=covs.tolist(), q=q, se=se))
        rc, mus, covs = WORST
        q, se = brute(rc, mus, covs, "disk", n_s, np.random.default_rng(7))
        rows.append(dict(family="worst", region="disk", rc=rc.tolist(), mus=mus.tolist(), covs=covs.tolist(), q=q, se=se))
        json.dump(rows, open(path, "w"))
    elif cmd == "eval":
        rows, kw = json.load(open(argv[1])), json.loads(argv[3])
        json.dump([model(np.array(r["rc"]), np.array(r["mus"]), np.array(r["covs"]), r["region"], **kw) for r in rows], open(argv[2], "w"))
    elif cmd == "table":
        rows = json.load(open(argv[1]))
        for out in argv[2:]:
            vals = json.load(open(out))
            for fam in ("issue", "class", "worst"):
                for region in ("disk", "square"):
                    sel = [(v - r["q"], r) for v, r in zip(vals, rows) if r["family"] == fam and r["region"] == region]
                    if not sel:
                        continue
                    err = np.abs([e for e, _ in sel])
                    e_w, r_w = max(sel, key=lambda x: abs(x[0]))
                    print(f"{out} {fam} {region}: n={len(sel)} max {err.max():.4f} mean {err.mean():.4f} "
                          f"worst: {len(r_w['mus'])} peds, true {r_w['q']:.4f} (se {r_w['se']:.4f}), model {r_w['q'] + e_w:.4f}")


if __name__ == "__main__":
    _main(sys.argv[1:])
