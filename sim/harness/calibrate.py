"""``python -m sim.harness.calibrate DIR... [--target 0.76] [--key controller.mppi.noise_std.0]``:
apply the vx_std calibration rule of docs/nav2-mppi.md to ``experiment=calibrate`` runs.

Per value of the swept key: the mean AV over the successful runs (the paper's tables
average over successful runs), SR and the outcome counts. The calibrated value is the
linear interpolation between the two adjacent values whose AVs bracket the target,
rounded to 0.01. Writes ``calibration.csv`` and ``calibration.md`` to ``--out`` (default:
the first DIR) and prints the table.

Exit status: 0 with a bracketed value; 1 when no pair of values brackets the target (the
nearest is reported; widen the grid); 2 for bad arguments or no runs found.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import pandas as pd

from sim.harness.report.agreement import frame_markdown
from sim.harness.report.collect import collect_runs
from sim.harness.runfolder import COMPLETE

KEY = "controller.mppi.noise_std.0"
TARGET = 0.76  # [m/s] the paper's Vanilla c3p3 AV (tab:experiment_metrics)


def per_value(summary: pd.DataFrame, key: str) -> pd.DataFrame:
    """One row per value of ``key`` (float, sorted): n runs, outcome counts, SR [%], AV =
    mean av_mps over the successful runs (NaN without one)."""
    col = f"ov:{key}"
    if col not in summary:
        raise ValueError(f"no run sets {key} (columns: {', '.join(c for c in summary if c.startswith('ov:'))})")
    done = summary[summary["status"].isin(COMPLETE)].copy()
    done["value"] = done[col].astype(float)
    rows = []
    for value, g in done.groupby("value"):
        ok = g[g["status"] == "success"]
        rows.append({"value": value, "n": len(g), "success": len(ok), "timeout": int((g["status"] == "timeout").sum()),
                     "false_arrival": int((g["status"] == "false_arrival").sum()),
                     "aborted": int((g["status"] == "aborted").sum()), "sr_pct": 100.0 * len(ok) / len(g),
                     "av_mps": float(ok["av_mps"].mean()) if len(ok) else math.nan,
                     "td_s": float(ok["td_s"].mean()) if len(ok) else math.nan})
    return pd.DataFrame(rows).sort_values("value").reset_index(drop=True)


def apply_rule(table: pd.DataFrame, target: float = TARGET) -> tuple[float, bool]:
    """(value, bracketed): the linear interpolation of the first pair of adjacent values
    whose AVs bracket ``target``, rounded to 0.01; else the value of the nearest AV, False."""
    t = table.dropna(subset=["av_mps"]).reset_index(drop=True)
    if t.empty:
        raise ValueError("no successful run: no AV to calibrate on")
    for i in range(len(t) - 1):
        (x0, a0), (x1, a1) = t.loc[i, ["value", "av_mps"]], t.loc[i + 1, ["value", "av_mps"]]
        if min(a0, a1) <= target <= max(a0, a1):
            x = x0 if a1 == a0 else x0 + (target - a0) * (x1 - x0) / (a1 - a0)
            return round(float(x), 2), True
    return float(t.loc[(t["av_mps"] - target).abs().idxmin(), "value"]), False


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim.harness.calibrate", description=__doc__.split("\n\n")[0])
    p.add_argument("dirs", nargs="+", help="multirun folder(s) of experiment=calibrate")
    p.add_argument("--key", default=KEY, help=f"the swept override (default {KEY})")
    p.add_argument("--target", type=float, default=TARGET, help=f"target AV [m/s] (default {TARGET})")
    p.add_argument("--out", help="output folder (default: the first DIR)")
    args = p.parse_args(argv)
    coll = collect_runs(args.dirs)
    if coll.summary.empty:
        print(f"error: no run folder below {', '.join(args.dirs)}", file=sys.stderr)
        return 2
    try:
        table = per_value(coll.summary, args.key)
        value, bracketed = apply_rule(table, args.target)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out or args.dirs[0])
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "calibration.csv", index=False)
    verdict = (f"{args.key} = {value:.2f} (AV {args.target} m/s bracketed, linear interpolation)" if bracketed else
               f"not bracketed: nearest {args.key} = {value:.2f}; widen the grid")
    md = frame_markdown(table, lambda v: f"{v:.3f}" if isinstance(v, float) else str(v)) + f"\n{verdict}\n"
    (out / "calibration.md").write_text(md)
    print(md, end="")
    return 0 if bracketed else 1


if __name__ == "__main__":
    sys.exit(main())
