"""Scenario generator and micro-benchmark for the risk estimators.

``python -m ducct.planning.risk.bench`` prints grid / mc / exact timings for
K in {100, 400, 1600} and N in {6, 12, 18} pedestrians, and the grid's accuracy in
units of the MC standard error. The scenarios are synthetic but shaped like the
corridor runs: the robot at 0.8 m/s with Nav2-like control noise (v 0.2, w 0.4),
T = 40 x 0.05 s, a one-tube covariance from the unscented transform of an AMCL-like
belief, pedestrians walking within a few metres with CV-model tubes
(sigma_t^2 = sigma_0^2 + (q t dt)^2).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import torch

from ducct.messages import PredictionTube
from ducct.planning import dynamics
from ducct.planning.risk import RiskConfig, estimate_risk
from ducct.planning.tube import unscented_tube


def make_scenario(
    K: int = 400,
    T: int = 40,
    n_ped: int = 18,
    seed: int = 0,
    dt: float = 0.05,
    spread: float = 4.0,
    sd0: float = 0.1,
    q: float = 0.3,
    anisotropic: bool = False,
    robot_sd: tuple[float, float, float] = (0.2, 0.08, 0.05),
    device: str | torch.device = "cpu",
):
    """-> positions (K, T, 2), robot_cov (T, 2, 2), tube (PredictionTube), all on device.

    Pedestrians start uniformly in a (2 spread) x 5 m window ahead of / around the
    robot and walk at up to 1 m/s; ``anisotropic`` gives rotated elongated tubes
    (aspect up to 2:1), else isotropic ones (what a CV Kalman filter produces)."""
    g = torch.Generator().manual_seed(int(seed))
    x0 = torch.tensor([10.0, 3.0, 0.0])
    U = torch.tensor([0.8, 0.0]) + torch.randn(K, T, 2, generator=g) * torch.tensor([0.2, 0.4])
    pos = dynamics.rollout(x0, U, dt)[:, 1:, :2]
    P0 = torch.diag(torch.tensor([robot_sd[0] ** 2, robot_sd[1] ** 2, robot_sd[2] ** 2]))
    P0[0, 1] = P0[1, 0] = 0.3 * robot_sd[0] * robot_sd[1]
    _, cov = unscented_tube(x0, P0, torch.tensor([0.8, 0.0]).expand(T, 2), dt)
    robot_cov = cov[1:, :2, :2].contiguous()
    tt = torch.arange(1, T + 1) * dt
    start = torch.stack((x0[0] - 0.5 + (torch.rand(n_ped, generator=g) * 2 - 0.5) * spread, 0.5 + 5.0 * torch.rand(n_ped, generator=g)), -1)
    ang = torch.rand(n_ped, generator=g) * 2 * math.pi
    vel = torch.stack((ang.cos(), ang.sin()), -1) * torch.rand(n_ped, 1, generator=g)
    mean = start[:, None] + vel[:, None] * tt[None, :, None]
    var = sd0**2 + (q * tt) ** 2  # (T,)
    if anisotropic:
        th = torch.rand(n_ped, generator=g) * math.pi
        asp = 1.0 + torch.rand(n_ped, generator=g)
        R = torch.stack((torch.stack((th.cos(), -th.sin()), -1), torch.stack((th.sin(), th.cos()), -1)), -2)
        Dm = torch.diag_embed(torch.stack((asp, 1.0 / asp), -1))
        C = R @ Dm @ R.transpose(-1, -2)
    else:
        C = torch.eye(2).expand(n_ped, 2, 2)
    covp = C[:, None] * var[None, :, None, None]
    tube = PredictionTube(np.arange(n_ped), start.to(device), mean.to(device).contiguous(), covp.to(device).contiguous())
    return pos.to(device).contiguous(), robot_cov.to(device), tube


def _time(fn, reps: int = 9) -> float:
    fn()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=torch.get_num_threads())
    ap.add_argument("--mc", action="store_true", help="also time mc (seconds per call on a CPU)")
    ap.add_argument("--anisotropic", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, anisotropic={args.anisotropic}")
    cfgs = {
        "ducct grid": RiskConfig.ducct(),
        "ducct grid direct": RiskConfig.ducct(grid_eval="direct"),
        "dra grid": RiskConfig.dra(),
        "exact square": RiskConfig(model="exact", region="square"),
        "exact disk": RiskConfig(model="exact", region="disk"),
    }
    if args.mc:
        cfgs["ducct mc"] = RiskConfig.ducct(estimator="mc")
        cfgs["dra mc"] = RiskConfig.dra(estimator="mc")
    print(f"{'config':20s} " + " ".join(f"K={K:<4d}N={N:<3d}" for K in (100, 400, 1600) for N in (6, 12, 18)))
    for name, cfg in cfgs.items():
        row = []
        for K in (100, 400, 1600):
            for N in (6, 12, 18):
                pos, rc, tube = make_scenario(K=K, n_ped=N, anisotropic=args.anisotropic)
                gen = torch.Generator().manual_seed(0)
                reps = 1 if cfg.estimator == "mc" and cfg.model == "paper" else 9
                row.append(_time(lambda: estimate_risk(cfg, pos, rc, tube, gen), reps))
        print(f"{name:20s} " + " ".join(f"{v:11.1f}" for v in row))


if __name__ == "__main__":
    main()
