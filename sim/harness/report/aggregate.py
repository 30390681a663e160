"""Aggregation of per-run metrics into the paper's table cells (pure functions).

Paper §V-B-4 / DESIGN.md §9: each metric's mean and standard deviation are over the
**successful** runs of a group only; SR is over **all non-failed** runs of the group
(outcome success, timeout or aborted). Runs whose outcome is ``failed`` (crashed) and runs
without an ``episode.json`` are not navigation outcomes and count nowhere.
Standard deviations are the sample std, ``ddof = 1`` (pandas' default); a group with
one successful run has std NaN (printed "—").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

DDOF = 1


@dataclass(frozen=True)
class Metric:
    """One table column: summary-frame column, header, better direction (+1 higher,
    -1 lower, 0 not ranked), number format, and the column stem in the paper's CSVs."""

    key: str
    column: str
    label: str
    latex: str
    direction: int
    fmt: str
    paper: str | None
    std: bool = True


METRICS = {
    "td": Metric("td", "td_s", "TD [s] ↓", r"TD [s] $\downarrow$", -1, "{:.2f}", "td"),
    "av": Metric("av", "av_mps", "AV [m/s] ↑", r"AV [m/s] $\uparrow$", +1, "{:.2f}", "av"),
    "cr": Metric("cr", "cr_pct", "CR [%] ↓", r"CR [\%] $\downarrow$", -1, "{:.2f}", "cr"),
    "sf": Metric("sf", "sf", "SF [m/s²] ↓", r"SF [m/s$^2$] $\downarrow$", -1, "{:.2f}", "sf"),
    "sr": Metric("sr", "sr", "SR [%] ↑", r"SR [\%] $\uparrow$", +1, "{:.2f}", "sr", std=False),
    "apr": Metric("apr", "apr", "APR [%]", r"APR [\%]", 0, "{:.2f}", "apr"),
    "brier": Metric("brier", "brier", "BS ↓", r"BS $\downarrow$", -1, "{:.4f}", "brier"),
    "ll": Metric("ll", "log_loss", "LL ↓", r"LL $\downarrow$", -1, "{:.4f}", "ll"),
}
BASELINE_METRICS = ("td", "av", "cr", "sf", "sr")
ABLATION_METRICS = ("td", "av", "cr", "sf", "sr", "apr", "brier", "ll")


def aggregate(runs: pd.DataFrame, by: list[str], metrics=ABLATION_METRICS) -> pd.DataFrame:
    """Per group of ``by``: ``n_runs`` (success + timeout), ``n_success``, ``n_failed``
    (crashed, excluded), ``sr`` [%] = 100 n_success / n_runs, and for every metric
    column present ``<col>_mean`` / ``<col>_std`` (ddof = 1) over the successful runs.

    ``runs`` is the summary frame (column ``status``; rows of any status — only
    success/timeout/failed are looked at). Groups are sorted by ``by``; NaN keys kept.
    """
    runs = runs[runs["status"].isin(("success", "timeout", "aborted", "failed"))]
    cols = [METRICS[m].column for m in metrics if METRICS[m].std and METRICS[m].column in runs.columns]
    out = []
    if runs.empty:
        return pd.DataFrame(columns=[*by, "n_runs", "n_success", "n_failed", "sr",
                                     *[f"{c}_{s}" for c in cols for s in ("mean", "std")]])
    for key, grp in runs.groupby(by, dropna=False, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        rec = dict(zip(by, key))
        counted = grp[grp["status"].isin(("success", "timeout", "aborted"))]
        succ = counted[counted["status"] == "success"]
        rec["n_runs"] = len(counted)
        rec["n_success"] = len(succ)
        rec["n_failed"] = int((grp["status"] == "failed").sum())
        rec["sr"] = 100.0 * len(succ) / len(counted) if len(counted) else np.nan
        for c in cols:
            vals = pd.to_numeric(succ[c], errors="coerce").dropna()
            rec[f"{c}_mean"] = float(vals.mean()) if len(vals) else np.nan
            rec[f"{c}_std"] = float(vals.std(ddof=DDOF)) if len(vals) > DDOF else np.nan
        out.append(rec)
    return pd.DataFrame(out)


def best_rows(values: pd.Series, direction: int) -> pd.Series:
    """Boolean mask of the best entries of ``values`` in ``direction`` (+1: max, -1: min,
    0: none). Ties (equal to a relative 1e-9, so float noise is a tie) are all best;
    NaN is never best."""
    v = pd.to_numeric(values, errors="coerce").astype(float)
    if direction == 0 or v.notna().sum() == 0:
        return pd.Series(False, index=values.index)
    target = v.max() if direction > 0 else v.min()
    return pd.Series(np.isclose(v.to_numpy(), target, rtol=1e-9, atol=0.0), index=values.index) & v.notna()
