"""Offline re-scoring of logged cycles with other risk models.

The closed-loop comparison of risk variants confounds two effects: a variant changes
the predicted risk *and* the robot's behaviour (hence the collisions that label it).
Re-scoring separates them: on the cycles of one run (``record.npz``, written with
``log.cycles=true log.record_every=1``), every model is evaluated on the *same*
planner state — the cycle's nominal trajectory (the rollout of U*), its one-tube robot
covariance and the pedestrian tubes the planner used — and scored against the *same*
labels (``c_t_h{h}`` of steps.parquet, i.e. the true centre distance h steps after the
cycle's start < 0.8 m).

Models (``MODELS``): the exact probability for the disk and for the paper square, and
the paper model's clipped-density integral with ``normalisation=area`` (the unbiased
integral; on one trajectory the paper factor l^2 / A_t is 1, so this isolates the
clipping / square-footprint bias from the rollout-box factor). The run's own logged
``p_hat_h{h}`` (weighted over all K rollouts, the estimator it ran with) is kept as
``logged``.

Which cycles: ``record.npz`` holds every ``log.record_every``-th control cycle (2 by
default: every second one); ``--record-every N`` re-scores every N-th cycle (a multiple
of the run's record_every). The output states both. ``ducct-report RUN`` runs this too.

    python -m sim.harness.report.rescore RUN_DIR [RUN_DIR ...] [--csv FILE] [--record-every N]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from ducct.messages import PredictionTube
from ducct.planning.risk import RiskConfig, estimate_risk
from sim.harness import runfolder
from sim.harness.runfolder import HORIZON_STEPS

MODELS = {
    "exact_disk": RiskConfig(model="exact", region="disk"),
    "exact_square": RiskConfig(model="exact", region="square"),
    "paper_area": RiskConfig(kernel="erf", normalisation="area"),
}
P_CLIP = 1e-6


def run_record_every(run_dir: Path) -> int:
    """The run's ``log.record_every``: from .hydra/config.yaml, else the gcd of the
    recorded cycle steps (1 when neither says)."""
    import math

    try:
        return int(runfolder.read_config(run_dir, resolve=False)["log"]["record_every"])
    except (runfolder.RunFolderError, KeyError, TypeError, ValueError):
        pass
    try:
        steps = runfolder.read_record(run_dir, ("cycle_step",))["cycle_step"].astype(int)
        return max(1, math.gcd(*steps.tolist())) if len(steps) > 1 else 1
    except runfolder.RunFolderError:
        return 1


def _nth(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"


def check_every(run_dir: Path, every: int | None) -> tuple[int, int]:
    """(every, the run's record_every); ``every`` None -> every recorded cycle. ValueError
    when ``every`` is not a positive multiple of record_every (those cycles were not recorded)."""
    rec_every = run_record_every(run_dir)
    every = rec_every if every is None else int(every)
    if every < 1 or every % rec_every:
        raise ValueError(f"--record-every {every} is not a multiple of the run's log.record_every={rec_every} "
                         f"(only every {_nth(rec_every)} cycle was recorded; rerun with log.record_every=1 for all)")
    return every, rec_every


def describe_every(every: int, rec_every: int, n_cycles: int) -> str:
    which = "every control cycle" if every == 1 else f"every {_nth(every)} control cycle"
    return (f"re-scored {n_cycles} cycles: {which} (the run recorded "
            + ("every cycle" if rec_every == 1 else f"every {_nth(rec_every)}") + f", log.record_every={rec_every})")


RESCORE_ARRAYS = ("cycle_step", "nominal", "robot_tube_cov", "tube_ids", "tube_mean", "tube_cov")  # of record.npz


def rescore_run(run_dir: Path, models: dict[str, RiskConfig] | None = None, every: int | None = None) -> pd.DataFrame:
    """One row per (logged cycle, h in HORIZON_STEPS): step, h, label c, logged P_hat
    and each model's P_hat at the nominal trajectory's step h. ``every``: use the cycles
    whose step is a multiple of it (see :func:`check_every`; default all recorded)."""
    models = MODELS if models is None else models
    run_dir = Path(run_dir)
    every, _ = check_every(run_dir, every)
    rec = runfolder.read_record(run_dir, RESCORE_ARRAYS)
    steps = runfolder.read_steps(run_dir)
    T = rec["nominal"].shape[1] - 1
    hs = [h for h in HORIZON_STEPS if h <= T and f"c_t_h{h}" in steps]
    rows = []
    sel = np.array(hs) - 1  # only the scored horizon steps (each step is an independent integral)
    for c, s in enumerate(rec["cycle_step"]):
        s = int(s)
        if s % every:
            continue
        ok = rec["tube_ids"][c] >= 0
        pos = torch.as_tensor(rec["nominal"][c, 1:, :2][sel], dtype=torch.float32).unsqueeze(0)  # (1, H, 2)
        rc = rec["robot_tube_cov"][c, 1:, :2, :2][sel]
        rc = torch.as_tensor(np.nan_to_num(rc, nan=0.0), dtype=torch.float32)
        mean = torch.as_tensor(rec["tube_mean"][c][ok][:, sel], dtype=torch.float32)
        cov = torch.as_tensor(rec["tube_cov"][c][ok][:, sel], dtype=torch.float32)
        tube = PredictionTube(rec["tube_ids"][c][ok], mean[:, 0] if len(mean) else torch.zeros(0, 2), mean, cov)
        est = {name: dict(zip(hs, estimate_risk(cfg, pos, rc, tube).p[0].tolist())) for name, cfg in models.items()}
        for h in hs:
            lab = steps.at[s, f"c_t_h{h}"]
            if not np.isfinite(lab):
                continue
            row = {"step": s, "h": h, "c": float(lab), "logged": float(steps.at[s, f"p_hat_h{h}"])}
            row.update({name: p[h] for name, p in est.items()})
            rows.append(row)
    return pd.DataFrame(rows)


def scores(frame: pd.DataFrame, cols) -> pd.DataFrame:
    """APR [%], base rate [%], Brier, log loss (P clipped to [1e-6, 1 - 1e-6]) per
    column and h, plus h = 'all' pooled."""
    out = []
    for h, g in [*frame.groupby("h"), ("all", frame)]:
        y = g["c"].to_numpy(float)
        for col in cols:
            p = np.clip(g[col].to_numpy(float), 0.0, 1.0)
            pc = np.clip(p, P_CLIP, 1 - P_CLIP)
            out.append({"h": h, "model": col, "n": len(g), "apr_pct": 100 * p.mean(), "base_rate_pct": 100 * y.mean(),
                        "brier": float(np.mean((p - y) ** 2)),
                        "log_loss": float(-np.mean(y * np.log(pc) + (1 - y) * np.log(1 - pc)))})
    return pd.DataFrame(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.harness.report.rescore", description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders with record.npz (log.record_every=1)")
    ap.add_argument("--csv", type=Path, default=None, help="write the per-(cycle, h) frame here")
    ap.add_argument("--record-every", type=int, default=None, metavar="N",
                    help="re-score every N-th control cycle (a multiple of the run's log.record_every; "
                         "default: every recorded cycle)")
    args = ap.parse_args(argv)
    frames = []
    for rd in args.runs:
        if not (rd / runfolder.RECORD).is_file():
            print(f"rescore: error: {rd}: no record.npz (run with log.cycles=true)", file=sys.stderr)
            return 2
        try:
            every, rec_every = check_every(rd, args.record_every)
        except ValueError as exc:
            print(f"rescore: error: {rd}: {exc}", file=sys.stderr)
            return 2
        f = rescore_run(rd, every=every).assign(run=str(rd))
        print(f"{rd}: {describe_every(every, rec_every, f['step'].nunique() if len(f) else 0)}")
        frames.append(f)
    frame = pd.concat(frames, ignore_index=True)
    if args.csv:
        frame.to_csv(args.csv, index=False)
    tab = scores(frame, ["logged", *MODELS])
    print(tab.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
