"""Ours beside the paper, one markdown row per (scenario, controller), from a report's
baseline.csv (or ablation.csv with --ablation):

    python docs/results/baseline-navigator-s0-19/side_by_side.py REPORT_DIR [--ablation]
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

NAMES = {"vanilla": "Vanilla", "dra": "DRA", "ducct": "DUCCT"}


def cell(v, fmt):
    return "—" if pd.isna(v) else format(v, fmt)


def main(report: str, ablation: bool) -> None:
    t = pd.read_csv(Path(report) / ("ablation.csv" if ablation else "baseline.csv"))
    keys = ["pred_setup", "loc_setup"] if ablation else ["controller"]
    head = "| Scenario | " + ("C_pred | C_loc |" if ablation else "Controller |")
    cols = [("TD [s]", "td_s", "td", ".1f"), ("AV [m/s]", "av_mps", "av", ".2f"), ("CR [%]", "cr_pct", "cr", ".2f"),
            ("SF", "sf", "sf", ".0f")]
    extra = [("APR [%]", "apr_pct", "apr", ".3g"), ("BS", "brier", "brier", ".4f"), ("LL", "log_loss", "ll", ".3f")] if ablation else []
    names = [c[0] for c in cols] + ["SR [%]"] + [c[0] for c in extra]
    print(head + " " + " | ".join(f"{n} | paper" for n in names) + " | n |")
    print("|---|" + "---|" * len(keys) + "---|---|" * len(names) + "---|")
    for _, r in t.iterrows():
        row = [r.scenario] + ([r.pred_setup, r.loc_setup] if ablation else [NAMES.get(r.controller, r.controller)])
        for _, ours, paper, fmt in cols:
            std = r.get(f"{ours}_std")
            row += [cell(r.get(f"{ours}_mean"), fmt) + ("" if pd.isna(std) else f" ({format(std, fmt)})"),
                    cell(r.get(f"paper_{paper}_mean"), fmt)]
        row += [cell(r.sr, ".0f"), cell(r.get("paper_sr"), ".0f")]
        for _, ours, paper, fmt in extra:
            row += [cell(r.get(f"{ours}_mean"), fmt), cell(r.get(f"paper_{paper}_mean"), fmt)]
        row.append(f"{int(r.n_success)}/{int(r.n_runs - r.n_failed)}")
        print("| " + " | ".join(str(x) for x in row) + " |")


if __name__ == "__main__":
    main(sys.argv[1], "--ablation" in sys.argv[2:])
