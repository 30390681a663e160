"""``ducct-bench``: latency of one controller cycle on realistic inputs.

A cycle is what ``Controller.step`` does: one-tube UT, sampling and rollouts, every
critic (the risk critic included), rejection and weights. Inputs mimic a mid-corridor
moment of the cNpN scenarios: the robot at (12, 3) moving at 0.8 m/s with an
AMCL-sized pose covariance, N pedestrians spread over the 2-s reach with
constant-velocity tubes from the predictor's covariance model. The warm start is
reset before every cycle, so all measured cycles see the same input distribution.

Accuracy column: for each (controller, K, n) with an ``mc`` row, the ``grid``
estimate on the mc row's last-cycle rollouts against that cycle's mc estimate, in
units of mc's standard error (mean |z| and the share within 3 se); the grid row of
the same (controller, K, n) shows the same numbers. ``--mc-cycles`` sets the
measured cycles of mc rows (seconds each on a CPU; they run without warm-up: the
first cycle's one-off costs are milliseconds against seconds). Wall-clock numbers only ever come from here, never from tests.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir

from ducct.estimation.tracking import cv_process_noise, cv_transition
from ducct.messages import CorridorMap, PlannerInput, PoseBelief, PredictionTube
from ducct.planning.risk import RiskConfig, estimate_risk
from sim.harness.app import CONF_DIR
from sim.harness.process import keep_freed_memory
from sim.harness.schema import Config, register_configs, to_config
from sim.harness.stack import build_controller


def synthetic_tube(n_peds: int, T: int, dt: float, sigma_init: float, q: float, device,
                   rng: np.random.Generator) -> PredictionTube:
    """N pedestrians within the robot's 2-s reach, off the centre line (1.3-2.4 m from
    y = 3): half passing (along -x), half crossing slowly away from the centre, so most
    rollouts are feasible and the row times a normal cycle, not the all-rejected
    fallback (the row reports the rejected fraction)."""
    x = rng.uniform(13.0, 19.0, n_peds)
    side = np.where(np.arange(n_peds) % 4 < 2, 1.0, -1.0)
    y = 3.0 + side * rng.uniform(1.3, 2.4, n_peds)
    crossing = np.arange(n_peds) % 2 == 0
    vx = np.where(crossing, 0.0, -1.0) + rng.normal(0, 0.1, n_peds)
    vy = np.where(crossing, 0.3 * side, 0.0) + rng.normal(0, 0.05, n_peds)
    ts = dt * np.arange(1, T + 1)
    mean = np.stack((x[:, None] + vx[:, None] * ts, y[:, None] + vy[:, None] * ts), axis=-1)
    # the predictor's CV covariance recursion from Sigma_init (kappa = 1)
    F, Q = cv_transition(dt), cv_process_noise(dt, q)
    S = sigma_init * np.eye(4)
    covs = []
    for _ in range(T):
        S = F @ S @ F.T + Q
        covs.append(S[:2, :2].copy())
    cov = np.broadcast_to(np.stack(covs), (n_peds, T, 2, 2)).copy()
    f32 = dict(dtype=torch.float32, device=device)
    return PredictionTube(ids=np.arange(n_peds), current=torch.as_tensor(np.stack((x, y), 1), **f32),
                          mean=torch.as_tensor(mean, **f32), cov=torch.as_tensor(cov, **f32))


def compose_config(controller: str, estimator: str, model: str, K: int) -> Config:
    overrides = [f"controller={controller}", f"controller.mppi.K={K}"]
    if controller != "vanilla":
        overrides += [f"controller.risk.estimator={estimator}", f"controller.risk.model={model}"]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return to_config(compose(config_name="config", overrides=overrides))


def grid_vs_mc(risk: RiskConfig, positions, robot_cov, tube, mc_p, mc_se) -> tuple[float, float]:
    """grid on the rollouts positions (K, T, 2) against an mc estimate of them (mc_p,
    mc_se (K, T)): mean |grid - mc| / se over the entries with se > 0, and the share
    within 3 se."""
    grid = estimate_risk(RiskConfig.from_any(risk, estimator="grid"), positions, robot_cov, tube).p
    ok = mc_se > 0
    if not bool(ok.any()):
        return 0.0, 1.0
    z = (grid - mc_p).abs()[ok] / mc_se[ok]
    return float(z.mean()), float((z <= 3.0).float().mean())


def bench_row(controller: str, estimator: str, model: str, K: int, n_peds: int, cycles: int, warmup: int,
              device: str) -> tuple[dict, dict]:
    """Time ``cycles`` controller cycles after ``warmup`` ones. -> (row, context) with the
    last cycle's rollouts, robot covariance, tube and risk config for ``grid_vs_mc``."""
    cfg = compose_config(controller, estimator, model, K)
    T, dt = cfg.controller.mppi.T, cfg.controller.mppi.dt
    rng = np.random.default_rng(1000 + n_peds)
    tube = synthetic_tube(n_peds, T, dt, cfg.calibration.prediction.sigma_init, cfg.prediction.process_noise,
                          device, rng)
    gen = torch.Generator(device=device).manual_seed(0)
    ctrl = build_controller(cfg, CorridorMap.rectangle(40, 6), [38.0, 3.0], np.array([[2.0, 3.0], [38.0, 3.0]]),
                            device, gen)  # the episode's builder: controller._target_ is honoured
    cruise = torch.tensor([0.8, 0.0], device=device)  # the warm start every cycle begins from
    belief = PoseBelief(np.array([12.0, 3.0, 0.0]), np.diag([0.05, 0.01, 0.003]))
    inp = PlannerInput(belief, tube.current, tube if cfg.controller.use_risk else None)
    stash: dict = {}
    for critic in ctrl.critics:  # keep the risk critic's last estimate and mc standard error
        if critic.name == "risk":
            def score(batch, _orig=critic.score):
                out = _orig(batch)
                stash.update(p=batch.risk, se=batch.extras.get("risk_stderr"))
                return out
            critic.score = score
    times, risk_ms = [], []
    record = None
    for i in range(warmup + cycles):
        # the same input every cycle: reset the warm start so each cycle sees the same rollout spread
        ctrl.mppi.set_warm_start(cruise, cruise)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        _, record = ctrl.step(inp)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        if i >= warmup:
            times.append((time.perf_counter() - t0) * 1e3)
            risk_ms.append(record.timings_ms.get("risk_ms", 0.0))
    risky = cfg.controller.use_risk
    row = {"controller": controller, "estimator": (estimator if model == "paper" else "-") if risky else "-",
           "model": model if risky else "-", "K": K, "T": T, "n_peds": n_peds,
           "n_mc": cfg.controller.risk.n_mc if risky and estimator == "mc" and model == "paper" else 0,
           "device": device, "median_ms": float(np.median(times)), "p95_ms": float(np.percentile(times, 95)),
           "risk_median_ms": float(np.median(risk_ms)), "cycles": cycles,
           "n_rejected": int(record.rejected.sum()), "rejected_frac": float(record.rejected.float().mean()), "max_risk": float(record.risk.max()) if record.risk is not None else 0.0}
    ctx = {}
    if risky:
        states = record.rollouts.to(device)
        robot_cov = ctrl.robot_cov(torch.as_tensor(belief.mean, dtype=torch.float32, device=device),
                                   torch.as_tensor(belief.cov, dtype=torch.float32, device=device))[2]
        ctx = {"risk": cfg.controller.risk, "positions": states[:, 1:, :2], "robot_cov": robot_cov[1:], "tube": tube,
               "p": stash.get("p"), "se": stash.get("se")}
    return row, ctx


TABLE_COLS = [("controller", "{}"), ("estimator", "{}"), ("model", "{}"), ("K", "{}"), ("T", "{}"), ("n_peds", "{}"),
              ("n_mc", "{}"), ("device", "{}"), ("cycles", "{}"), ("median_ms", "{:.1f}"), ("p95_ms", "{:.1f}"),
              ("risk_median_ms", "{:.1f}"), ("rejected_frac", "{:.2f}"), ("grid_mc_z_mean", "{:.2f}"), ("grid_mc_within_3se", "{:.3f}")]


def format_table(rows: list[dict]) -> str:
    """Plain fixed-width table (any terminal width, pasteable into markdown as code)."""
    def cell(r, c, fmt):
        v = r.get(c)
        return "" if v is None else fmt.format(v)

    body = [[cell(r, c, f) for c, f in TABLE_COLS] for r in rows]
    heads = [c for c, _ in TABLE_COLS]
    w = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(heads)]
    line = lambda xs: "  ".join(x.rjust(w[i]) for i, x in enumerate(xs))
    return "\n".join([line(heads), line(["-" * n for n in w])] + [line(b) for b in body])


def _csv(s: str, cast=str) -> list:
    return [cast(x) for x in s.split(",") if x]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ducct-bench", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--episodes", action="store_true",
                    help="closed-loop throughput instead of cycle latency: short episodes, real-time factor and "
                         "per-stage ms (sim/harness/bench_episodes.py)")
    ap.add_argument("--scenarios", default="c3p3,c9p9", help="--episodes: scenarios")
    ap.add_argument("--sim-s", type=float, default=20.0, help="--episodes: simulated seconds per episode")
    ap.add_argument("--seed", type=int, default=0, help="--episodes: episode seed")
    ap.add_argument("--override", action="append", default=[], metavar="KEY=VALUE",
                    help="--episodes: extra ducct-run override (repeatable)")
    ap.add_argument("--controllers", default="vanilla,dra,ducct", help="controllers (comma-separated)")
    ap.add_argument("--estimators", default="grid,mc", help="risk estimators of the paper model")
    ap.add_argument("--models", default="paper", help="risk.model values: paper,exact")
    ap.add_argument("--K", default="100,400,1600", help="rollout counts")
    ap.add_argument("--peds", default="6,12,18", help="pedestrian counts of the synthetic scene")
    ap.add_argument("--cycles", type=int, default=20, help="measured cycles per row")
    ap.add_argument("--mc-cycles", type=int, default=None, help="measured cycles for estimator=mc rows (default: --cycles)")
    ap.add_argument("--warmup", type=int, default=3, help="unmeasured cycles before each row")
    ap.add_argument("--devices", default="cpu,cuda" if torch.cuda.is_available() else "cpu", help="devices")
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads (1, as each ducct-run worker; 0 = torch's default)")
    ap.add_argument("--no-compare", action="store_true", help="skip the grid-vs-mc accuracy column")
    ap.add_argument("--json", type=Path, default=None, metavar="FILE",
                    help="write one JSON record per row to FILE (every column, stage medians and means)")
    args = ap.parse_args(argv)
    if args.threads < 0:
        print("ducct-bench: error: --threads must be >= 0", file=sys.stderr)
        return 2
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.episodes:
        return _episodes(args)  # each episode applies its config's keep_freed_memory
    keep_freed_memory()  # the cycle rows run under a ducct-run worker's heap policy too
    register_configs()
    try:
        controllers, estimators, models = _csv(args.controllers), _csv(args.estimators), _csv(args.models)
        Ks, peds, devices = _csv(args.K, int), _csv(args.peds, int), _csv(args.devices)
    except ValueError as exc:
        print(f"ducct-bench: error: {exc}", file=sys.stderr)
        return 2
    bad = [c for c in controllers if c not in ("vanilla", "dra", "ducct")]
    bad += [e for e in estimators if e not in ("grid", "mc")] + [m for m in models if m not in ("paper", "exact")]
    bad += [d for d in devices if not (d == "cpu" or d.startswith("cuda"))]
    if bad or args.cycles < 1 or (args.mc_cycles is not None and args.mc_cycles < 1) or min(Ks) < 1 or min(peds) < 0:
        print(f"ducct-bench: error: bad option value {bad[0] if bad else '(cycles/K/peds)'}", file=sys.stderr)
        return 2
    if any(d.startswith("cuda") for d in devices) and not torch.cuda.is_available():
        print("ducct-bench: error: cuda requested but not available", file=sys.stderr)
        return 2
    if args.mc_cycles is None:
        args.mc_cycles = args.cycles
    rows = []
    compare: dict[tuple, dict] = {}  # (device, controller, K, n) -> the mc row's grid-vs-mc numbers
    for device in devices:
        for controller in controllers:
            for model in (models if controller != "vanilla" else ["paper"]):
                ests = estimators if controller != "vanilla" and model == "paper" else estimators[:1]
                for estimator in ests:
                    for K in Ks:
                        for n in peds:
                            cyc, wu = (args.mc_cycles, 0) if estimator == "mc" and model == "paper" and controller != "vanilla" else (args.cycles, args.warmup)
                            row, ctx = bench_row(controller, estimator, model, K, n, cyc, wu, device)
                            key = (device, controller, K, n)
                            if ctx and ctx["se"] is not None and not args.no_compare:
                                z_mean, within = grid_vs_mc(ctx["risk"], ctx["positions"], ctx["robot_cov"], ctx["tube"],
                                                            ctx["p"], ctx["se"])
                                compare[key] = {"grid_mc_z_mean": z_mean, "grid_mc_within_3se": within}
                            rows.append(row)
                            print(f"ducct-bench: {device} {controller} {estimator} {model} K={K} n={n}: "
                                  f"median {row['median_ms']:.1f} ms", file=sys.stderr, flush=True)
    for row in rows:  # the paper-model rows of a (controller, K, n) share the mc row's comparison
        if row["model"] == "paper":
            row.update(compare.get((row["device"], row["controller"], row["K"], row["n_peds"]), {}))
    print(f"ducct-bench: controller cycle latency, torch {torch.__version__}, threads {torch.get_num_threads()}; "
          "grid_mc_z_mean = mean |grid - mc| / se_mc over the (k, t) entries of the last cycle's rollouts")
    print(format_table(rows))
    if args.json:
        args.json.write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    return 0


def _episodes(args: argparse.Namespace) -> int:
    from sim.harness import bench_episodes

    register_configs()
    controllers, scenarios = _csv(args.controllers), _csv(args.scenarios)
    bad = [c for c in controllers if c not in ("vanilla", "dra", "ducct")]
    if bad or not scenarios or not args.sim_s > 0:
        print(f"ducct-bench: error: bad option value {bad[0] if bad else '(scenarios/sim-s)'}", file=sys.stderr)
        return 2
    rows = []
    n = len(scenarios) * len(controllers)
    for scenario in scenarios:
        for controller in controllers:
            t0 = time.perf_counter()
            row = bench_episodes.episode_row(controller, scenario, args.sim_s, args.seed, args.override)
            rows.append(row)
            print(f"ducct-bench: [{len(rows)}/{n}] {controller}/{scenario}: rtf {row['rtf']:.2f} "
                  f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    print("\n".join(bench_episodes.header()))
    print(bench_episodes.format_rows(rows))
    if args.json:
        args.json.write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
