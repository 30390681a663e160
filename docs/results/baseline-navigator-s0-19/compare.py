"""Motion and outcome counts before / after the navigator (issue 29), from two reports' summary.csv:

    python docs/results/baseline-navigator-s0-19/compare.py BEFORE_DIR AFTER_DIR [--by controller|setup]

One row per scenario x controller (or x localization / prediction setup with --by setup):
outcomes (success / timeout / aborted / false arrival), median reversing per run [s],
recoveries per run (mean; the navigator's Spin / Wait / BackUp / clearing, 0 before it existed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from sim.harness.report.agreement import frame_markdown

OUTCOMES = ("success", "timeout", "aborted", "false_arrival")


def counts(summary: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    s = summary[summary["status"].fillna("ok") != "failed"] if "status" in summary else summary
    rows = []
    for key, g in s.groupby(keys, sort=False):
        oc = g["outcome"].value_counts()
        rows.append({**dict(zip(keys, key if isinstance(key, tuple) else (key,))),
                     "S/T/A/FA": "/".join(str(int(oc.get(o, 0))) for o in OUTCOMES),
                     "reverse_med_s": g["reverse_s"].median() if "reverse_s" in g else float("nan"),
                     "recoveries": g["n_recoveries"].mean() if "n_recoveries" in g else 0.0,
                     "recovery_s": g["recovery_s"].median() if "recovery_s" in g else 0.0})
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--by", choices=("controller", "setup"), default="controller")
    a = ap.parse_args(argv)
    keys = ["scenario", "controller"] if a.by == "controller" else ["scenario", "loc_setup", "pred_setup"]
    b, n = (counts(pd.read_csv(d / "summary.csv"), keys) for d in (a.before, a.after))
    t = b.merge(n, on=keys, how="outer", suffixes=(" before", " after"))
    t = t[keys + [c + s for c in ("S/T/A/FA", "reverse_med_s", "recoveries") for s in (" before", " after")]
          + ["recovery_s after"]]
    print(frame_markdown(t), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
