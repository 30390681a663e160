"""Aggregation of per-run metrics into the paper's table cells (pure functions).

Paper §V-B-4 / docs/design.md §9: each metric's mean and standard deviation are over the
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

from ducct.estimation.online_calibration import LOG_HORIZONS
from sim.harness.report.collect import COMPLETE, COUNTED

DDOF = 1


class Sig:
    """A ``"{:.2f}"``-like number format that never rounds a small value to zero: ``decimals``
    fixed decimals while they show at least ``digits`` significant digits, else ``digits``
    significant digits (APR 0.0017, not 0.00; 42.13 stays 42.13). ``Sig(2).format(x)``."""

    def __init__(self, decimals: int = 2, digits: int = 2):
        self.decimals, self.digits = decimals, digits

    def format(self, x) -> str:
        x = float(x)
        if x == 0 or not np.isfinite(x) or abs(x) >= 10.0 ** (self.digits - 1 - self.decimals):
            return f"{x:.{self.decimals}f}"
        return f"{x:.{self.digits - 1 - int(np.floor(np.log10(abs(x))))}f}"

    def __repr__(self) -> str:
        return f"Sig({self.decimals}, {self.digits})"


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
    "cr": Metric("cr", "cr_pct", "CR [%] ↓", r"CR [\%] $\downarrow$", -1, Sig(2), "cr"),
    "sf": Metric("sf", "sf", "SF [per-sample sum] ↓", r"SF [$\Sigma$ per sample] $\downarrow$", -1, "{:.2f}", "sf"),
    "sr": Metric("sr", "sr", "SR [%] ↑", r"SR [\%] $\uparrow$", +1, "{:.2f}", "sr", std=False),
    "apr": Metric("apr", "apr_pct", "APR [%]", r"APR [\%]", 0, Sig(2), "apr", risk=True),
    "brier": Metric("brier", "brier", "BS [1] ↓", r"BS [1] $\downarrow$", -1, Sig(4), "brier", risk=True),
    "ll": Metric("ll", "log_loss", "LL [nats] ↓", r"LL [nats] $\downarrow$", -1, Sig(4), "ll", risk=True),
    # online calibration (calibration/online; episode.json online_*): coverage and NEES aim at a
    # value (1 - alpha, 2), not an extreme, so they are not ranked
    "ocov": Metric("ocov", "online_coverage", "cov [1]", "cov [1]", 0, "{:.3f}", None),
    **{f"ocov_h{h}": Metric(f"ocov_h{h}", f"online_coverage_h{h}", f"cov h={h} [1]", f"cov $h={h}$ [1]", 0,
                            "{:.3f}", None) for h in LOG_HORIZONS},
    "otarget": Metric("otarget", "online_target", "target 1−α [1]", r"target $1-\alpha$ [1]", 0, "{:.3f}", None,
                      std=False),
    "tcov": Metric("tcov", "truth_coverage", "truth cov [1]", "truth cov [1]", 0, "{:.3f}", None),
    "nees_pred": Metric("nees_pred", "nees_pred_mean", "NEES_pred [1]", r"NEES$_{\text{pred}}$ [1]", 0, "{:.2f}",
                        None),
    "othr": Metric("othr", "online_threshold_final", "1−σ end [1]", r"$1-\sigma$ end [1]", 0, "{:.3g}", None),
    "oevent": Metric("oevent", "online_event_rate", "near-coll. rate [1]", "near-coll.\\ rate [1]", 0, "{:.4f}", None),
    "all_rej": Metric("all_rej", "n_all_rejected", "all-rejected [steps] ↓", r"all-rejected [steps] $\downarrow$",
                      -1, "{:.1f}", None),
}
# what each header's unit means (printed under every table that has the metric)
UNIT_NOTES = {
    "sf": "SF [per-sample sum]: Σ over the 20 Hz steps and the pedestrians of |F_soc(robot → pedestrian)| "
          "(HuNavSim social force, factor 2.1); a sum of per-sample magnitudes, not a rate.",
    "brier": "BS [1]: Brier score, mean of (P̂_t − C_t)², dimensionless.",
    "ll": "LL [nats]: log loss with natural log, P̂_t clipped to [1e-6, 1 − 1e-6].",
    "apr": "APR [%]: mean executed-step risk P̂_t in percent (same unit as CR).",
    "ocov": "cov [1]: share of the online calibrator's scored re-detections inside the (1 − α) χ²₂ ellipse of "
            "s_h Σ_h + R, judged with the current scale (episode.json online_coverage; cov h=…: at horizon step "
            "h, online_coverage_h{h}); the calibrator's own count, from detections, so online=none rows have none.",
    "otarget": "target 1−α [1]: the level of the ellipse the coverage columns count (calibration.online.alpha); "
               "the ACI guarantee is cov → 1 − α at every h.",
    "tcov": "truth cov [1]: share of the run's prediction NEES samples (nees.parquet: the true pedestrian "
            "position against the tube the planner got, all horizon steps) ≤ χ²₂(1 − α); the before/after "
            "check against the truth, for every row.",
    "nees_pred": "NEES_pred [1]: mean prediction NEES of the run (episode.json nees_pred_mean), 2 = E[χ²₂] when "
                 "the tube is consistent; above 2 over-confident, below under-confident.",
    "othr": "1−σ end [1]: the chance-constraint threshold at the end of the run (aci_cdt: CDT moves it from "
            "1 − controller.risk.sigma; episode.json online_threshold_final).",
    "oevent": "near-coll. rate [1]: share of steps with a detected pedestrian within l_robot + l_person of the "
              "estimated robot position (aci_cdt's loss; target ≤ calibration.online.epsilon; online_event_rate).",
    "all_rej": "all-rejected [steps]: control steps where every rollout was rejected (episode.json n_all_rejected).",
}
OVER = ("success", "all")
BASELINE_METRICS = ("td", "av", "cr", "sf", "sr")
ABLATION_METRICS = ("td", "av", "cr", "sf", "sr", "apr", "brier", "ll")


def aggregate(runs: pd.DataFrame, by: list[str], metrics=ABLATION_METRICS, over: str = "success") -> pd.DataFrame:
    """Per group of ``by``: ``n_runs`` (success + timeout + aborted), ``n_success``,
    ``n_timeout``, ``n_aborted``, ``n_false_arrival``,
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
    cols = [METRICS[m].column for m in metrics if m != "sr" and METRICS[m].column in runs.columns]
    out = []
    if runs.empty:
        return pd.DataFrame(columns=[*by, "n_runs", "n_success", "n_timeout", "n_aborted", "n_false_arrival", "n_failed", "sr", "has_risk",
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
        rec["n_false_arrival"] = int((counted["status"] == "false_arrival").sum())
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
