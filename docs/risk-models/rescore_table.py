"""The re-scoring table of docs/risk-models.md §2, split by the prediction setup:

    python docs/risk-models/rescore_table.py rescore.csv > docs/risk-models/rescore.md

rescore.csv is `python -m sim.harness.report.rescore RUNS... --csv rescore.csv`; the scores are
that module's (`scores`), per C_pred (read from each run folder's name) and h."""

from __future__ import annotations

import sys

import pandas as pd

from sim.harness.report.rescore import scores

MODELS = ("logged", "exact_disk", "exact_square", "paper_area")


def main(path: str) -> None:
    frame = pd.read_csv(path)
    frame["c_pred"] = frame["run"].str.extract(r"calibration\.prediction=(\w+)", expand=False)
    print("| C_pred | h | steps | C freq [%] | model | APR [%] | Brier | log loss |")
    print("|---|---|---|---|---|---|---|---|")
    for c_pred, g in frame.groupby("c_pred", sort=False):
        s = scores(g, list(MODELS))
        for _, r in s.iterrows():
            print(f"| {c_pred} | {r.h} | {r.n} | {r.base_rate_pct:.2f} | {r.model} | {r.apr_pct:.4f} | {r.brier:.5f} | {r.log_loss:.4f} |")


if __name__ == "__main__":
    main(sys.argv[1])
