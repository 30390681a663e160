"""Aggregation of per-run metrics into the paper's table cells (pure functions).

Paper §V-B-4 / DESIGN.md §9: each metric's mean and standard deviation are over the
**successful** runs of a group only (``over="success"``, the default; ``over="all"``
averages over every finished run); SR is over **all non-failed** runs of the group
(outcome success, timeout or aborted). Runs whose outcome is ``failed`` (crashed) and runs
without an ``episode.json`` are not navigation outcomes and count nowhere.
Standard deviations are the sample std, ``ddof = 1`` (pandas' default); a group with
one successful run has std NaN (printed "—").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from sim.harness.report.collect import COMPLETE, COUNTED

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
    risk: bool = False  # needs a risk model (P̂_t): "—†" for a controller without one


METRICS = {
    "td": Metric("td", "td_s", "TD [s] ↓", r"TD [s] $\downarrow$", -1, "{:.2f}", "td"),
    "av": Metric("av", "av_mps", "AV [m/s] ↑", r"AV [m/s] $\uparrow$", +1, "{:.2f}", "av"),
    "cr": Metric("cr", "cr_pct", "CR [%] ↓", r"CR [\%] $\downarrow$", -1, "{:.2f}", "cr"),
    "sf": Metric("sf", "sf", "SF [per-sample sum] ↓", r"SF [$\Sigma$ per sample] $\downarrow$", -1, "{:.2f}", "sf"),
    "sr": Metric("sr", "sr", "SR [%] ↑", r"SR [\%] $\uparrow$", +1, "{:.2f}", "sr", std=False),
    "apr": Metric("apr", "apr_pct", "APR [%]", r"APR [\%]", 0, "{:.2f}", "apr", risk=True),
    "brier": Metric("brier", "brier", "BS [1] ↓", r"BS [1] $\downarrow$", -1, "{:.4f}", "brier", risk=True),
    "ll": Metric("ll", "log_loss", "LL [nats] ↓", r"LL [nats] $\downarrow$", -1, "{:.4f}", "ll", risk=True),
}
# what each header's unit means (printed under every table that has the metric)
UNIT_NOTES = {
    "sf": "SF [per-sample sum]: Σ over the 20 Hz steps and the pedestrians of |F_soc(robot → pedestrian)| "
          "(HuNavSim social force, factor 2.1); a sum of per-sample magnitudes, not a rate.",
    "brier": "BS [1]: Brier score, mean of (P̂_t − C_t)², dimensionless.",
    "ll": "LL [nats]: log loss with natural log, P̂_t clipped to [1e-6, 1 − 1e-6].",
    "apr": "APR [%]: mean executed-step risk P̂_t in percent (same unit as CR).",
}
OVER = ("success", "all")
BASELINE_METRICS = ("td", "av", "cr", "sf", "sr")
ABLATION_METRICS = ("td", "av", "cr", "sf", "sr", "apr", "brier", "ll")


def aggregate(runs: pd.DataFrame, by: list[str], metrics=ABLATION_METRICS, over: str = "success") -> pd.DataFrame:
    """Per group of ``by``: ``n_runs`` (success + timeout + aborted), ``n_success``,
    ``n_timeout``, ``n_aborted``,
    ``n_failed`` (crashed, excluded), ``sr`` [%] = 100 n_success / n_runs, ``has_risk``
    (some run has ``use_risk``; True when the column is absent), and for every metric
    column present ``<col>_mean`` / ``<col>_std`` (ddof = 1) over the successful runs
    (``over="success"``, the paper's) or over every complete run (``over="all"``).

    ``runs`` is the summary frame (column ``status``; rows of any status — only
    success/timeout/failed are looked at). Groups are sorted by ``by``; NaN keys kept.
    """
    if over not in OVER:
        raise ValueError(f"over must be one of {', '.join(OVER)}, got {over!r}")
    runs = runs[runs["status"].isin(COUNTED)]
    cols = [METRICS[m].column for m in metrics if METRICS[m].std and METRICS[m].column in runs.columns]
    out = []
    if runs.empty:
        return pd.DataFrame(columns=[*by, "n_runs", "n_success", "n_timeout", "n_aborted", "n_failed", "sr", "has_risk",
                                     *[f"{c}_{s}" for c in cols for s in ("mean", "std")]])
    for key, grp in runs.groupby(by, dropna=False, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        rec = dict(zip(by, key))
        counted = grp[grp["status"].isin(COMPLETE)]
        succ = counted[counted["status"] == "success"]
        rec["n_runs"] = len(counted)
        rec["n_success"] = len(succ)
        rec["n_timeout"] = int((counted["status"] == "timeout").sum())
        rec["n_aborted"] = int((counted["status"] == "aborted").sum())
        rec["n_failed"] = int((grp["status"] == "failed").sum())
        rec["sr"] = 100.0 * len(succ) / len(counted) if len(counted) else np.nan
        rec["has_risk"] = bool(grp["use_risk"].map(_truthy).any()) if "use_risk" in grp else True
        pop = succ if over == "success" else counted
        for c in cols:
            vals = pd.to_numeric(pop[c], errors="coerce").dropna()
            rec[f"{c}_mean"] = float(vals.mean()) if len(vals) else np.nan
            rec[f"{c}_std"] = float(vals.std(ddof=DDOF)) if len(vals) > DDOF else np.nan
        out.append(rec)
    return pd.DataFrame(out)


def _truthy(v) -> bool:
    """use_risk cell -> bool; unknown (None/NaN) counts as True (do not hide a metric)."""
    return True if v is None or (isinstance(v, float) and np.isnan(v)) else bool(v)


def best_rows(values: pd.Series, direction: int) -> pd.Series:
    """Boolean mask of the best entries of ``values`` in ``direction`` (+1: max, -1: min,
    0: none). Ties (equal to a relative 1e-9, so float noise is a tie) are all best;
    NaN is never best."""
    v = pd.to_numeric(values, errors="coerce").astype(float)
    if direction == 0 or v.notna().sum() == 0:
        return pd.Series(False, index=values.index)
    target = v.max() if direction > 0 else v.min()
    return pd.Series(np.isclose(v.to_numpy(), target, rtol=1e-9, atol=0.0), index=values.index) & v.notna()
