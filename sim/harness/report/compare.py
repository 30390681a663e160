"""Calibration of the executed-step risk per group of runs, and the comparison of
risk-model variants (``controller.risk.model`` / ``region`` / ``footprint`` /
``estimator`` / ``normalisation``).

Two populations, stated in every output:

- *pooled* scores (APR, observed collision frequency, Brier score with its Murphy
  decomposition, log loss, reliability bins) are over every control step with a finite
  P̂_t of every complete run (outcome success **or** timeout — the steps of a run that
  timed out are as much evidence about P̂ as any other);
- *per-run* means (CR, APR, Brier of episode.json) follow the paper: over successful
  runs only.

Per horizon step h (when steps.parquet has ``p_hat_h{h}`` / ``c_t_h{h}``) the same pooled
scores are computed per h.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from sim.harness.report.calibration import brier_decomposition, make_edges, read_step_predictions, reliability_table
from sim.harness.report.tables import (CONTROLLER_NAMES, DASH, KEY_LABELS, Cell, TableData, _has, best_rows,
                                       prefer_presets, sort_groups, variant_columns, variant_label)
from sim.harness.report.collect import COMPLETE, RISK_COLUMNS


@dataclass
class StepCache:
    """Reads each run's steps.parquet once (executed-step and per-horizon P̂, labels)."""

    data: dict[str, tuple[pd.DataFrame | None, pd.DataFrame | None]] = field(default_factory=dict)
    notes: dict[str, str] = field(default_factory=dict)
    corrupt: list = field(default_factory=list)  # (file, reason) of unreadable files, appended to

    def get(self, run_dir: str):
        if run_dir not in self.data:
            ex, hor, note = read_step_predictions(Path(run_dir), self.corrupt)
            self.data[run_dir] = (ex, hor)
            if note:
                self.notes[run_dir] = note
        return self.data[run_dir]


def _pool(runs: pd.DataFrame, cache: StepCache) -> tuple[pd.DataFrame, pd.DataFrame]:
    ex, hor = [], []
    for rd in runs["run_dir"]:
        e, h = cache.get(rd)
        if e is not None and len(e):
            ex.append(e)
        if h is not None and len(h):
            hor.append(h)
    empty_ex = pd.DataFrame({"p_hat": pd.Series(dtype=float), "c_t": pd.Series(dtype=float)})
    empty_h = pd.DataFrame({"h": pd.Series(dtype=int), "p_hat": pd.Series(dtype=float),
                            "c_t": pd.Series(dtype=float)})
    return (pd.concat(ex, ignore_index=True) if ex else empty_ex,
            pd.concat(hor, ignore_index=True) if hor else empty_h)


def risk_runs(runs: pd.DataFrame) -> pd.DataFrame:
    """Complete runs of risk-aware controllers (finite APR, or use_risk when APR is absent)."""
    ok = runs[runs["status"].isin(COMPLETE)]
    col = "apr_pct" if "apr_pct" in ok else "apr"
    if col in ok:
        return ok[np.isfinite(pd.to_numeric(ok[col], errors="coerce").to_numpy(float))]
    if "use_risk" in ok:
        return ok[ok["use_risk"].astype(bool)]
    return ok


@dataclass
class CalibrationResult:
    """Pooled calibration per group: ``scores`` (one row per group), ``bins`` (the
    reliability bins of every group), ``horizon`` (per group and h), the binning text,
    and ``panels`` (facet label -> curve label -> reliability table) for the figures.
    Every frame carries ``facet`` and ``curve`` labels (facets: the setup columns)."""

    group_cols: list[str]
    scores: pd.DataFrame
    bins: pd.DataFrame
    horizon: pd.DataFrame
    panels: dict[str, dict[str, pd.DataFrame]]
    binning: str


FACET_COLS = ("scenario", "pred_setup", "loc_setup")


def _label(rec: dict, cols) -> str:
    parts = []
    for c in cols:
        v = rec[c]
        v = DASH if v is None or (isinstance(v, float) and np.isnan(v)) else str(v)
        if c == "controller":
            v = CONTROLLER_NAMES.get(v, v)
        elif c in ("pred_setup", "loc_setup", "online_setup"):
            v = f"{KEY_LABELS[c][0]}={v}"
        elif c.startswith("risk."):
            v = f"{c}={v}"
        parts.append(v)
    return " / ".join(parts)


def pooled_calibration(runs: pd.DataFrame, group_cols: list[str], cache: StepCache, scheme: str = "log",
                       n_bins: int = 12, facet_cols=FACET_COLS) -> CalibrationResult | None:
    """Pooled P̂ calibration per group of ``group_cols`` over the complete risk runs;
    the figures facet by the ``facet_cols`` among them, one curve per rest."""
    from sim.harness.report.calibration import describe_bins

    pop = risk_runs(runs)
    if pop.empty:
        return None
    group_cols = [c for c in group_cols if c in pop.columns]
    facets = [c for c in group_cols if c in facet_cols]
    curves = [c for c in group_cols if c not in facet_cols]
    score_rows, bin_frames, hor_rows, panels = [], [], [], {}
    pop = sort_groups(pop, group_cols) if group_cols else pop  # groups, panels and curves in the tables' order
    grouped = pop.groupby(group_cols, dropna=False, sort=False) if group_cols else [((), pop)]
    for key, g in grouped:
        key = key if isinstance(key, tuple) else (key,)
        rec = dict(zip(group_cols, key))
        ex, hor = _pool(g, cache)
        if ex.empty:
            continue
        p, y = ex["p_hat"].to_numpy(float), ex["c_t"].to_numpy(float)
        edges = make_edges(p, scheme, n_bins) if scheme != "unique" else None
        dec = brier_decomposition(p, y, edges=edges, scheme=scheme, n_bins=n_bins)
        facet = _label(rec, facets) if facets else ""
        curve = _label(rec, curves) if curves else "all"
        labels = {"facet": facet, "curve": curve}
        succ = g[g["status"] == "success"]
        score_rows.append({**rec, **labels, "n_runs": len(g), "n_success": len(succ),
                           **{f"pooled_{k}": v for k, v in dec.items()},
                           "run_cr_mean": _mean(succ, "cr_pct"),
                           "run_apr_pct_mean": _mean(succ, "apr_pct" if "apr_pct" in succ else "apr"),
                           "run_brier_mean": _mean(succ, "brier"), "run_log_loss_mean": _mean(succ, "log_loss")})
        t = reliability_table(p, y, edges if edges is not None else make_edges(p, "unique"))
        panels.setdefault(facet, {})[curve] = t
        bin_frames.append(t.assign(**rec, **labels))
        for h, gh in hor.groupby("h"):
            ph, yh = gh["p_hat"].to_numpy(float), gh["c_t"].to_numpy(float)
            dh = brier_decomposition(ph, yh, edges=make_edges(ph, scheme, n_bins) if scheme != "unique" else None,
                                     scheme=scheme, n_bins=n_bins)
            hor_rows.append({**rec, **labels, "h": int(h), **dh})
    if not score_rows:
        return None
    return CalibrationResult(group_cols, pd.DataFrame(score_rows), pd.concat(bin_frames, ignore_index=True),
                             pd.DataFrame(hor_rows), facets_first(panels), describe_bins(scheme, n_bins))


def _mean(frame: pd.DataFrame, col: str) -> float:
    if col not in frame:
        return float("nan")
    v = pd.to_numeric(frame[col], errors="coerce").dropna()
    return float(v.mean()) if len(v) else float("nan")


def calibration_groups(runs: pd.DataFrame) -> list[str]:
    """Default grouping of the reliability diagram: controller, then each calibration
    setup (C_pred, C_loc, the online-calibration mode) that varies among the risk runs,
    then each risk setting that varies among the runs of one controller (DRA and DUCCT
    differ in their kernel and normalisation by design: that is the controller, not a
    variant)."""
    pop = risk_runs(runs)
    cols = [c for c in ("scenario", "controller", "pred_setup", "loc_setup", "online_setup")
            if _has(pop, c) and pop[c].astype(str).nunique() > 1]
    cols += risk_variants_vary(runs)
    return cols or [c for c in ("controller",) if _has(pop, c)]


RELIABILITY_FIRST = "c9p9"  # the paper's calibration checks are on c9p9: its panel comes first


def facets_first(panels: dict) -> dict:
    """The reliability panels with the c9p9 ones first (the others in their order)."""
    return dict(sorted(panels.items(), key=lambda kv: not str(kv[0]).split(" / ")[0] == RELIABILITY_FIRST))


def risk_variants_vary(runs: pd.DataFrame) -> list[str]:
    """The risk settings (controller.risk.*) that take more than one value among the
    complete risk runs of one controller."""
    pop = risk_runs(runs)
    out = []
    for c in RISK_COLUMNS:
        if not _has(pop, c):
            continue
        vals = pop[c].astype(str)
        n = vals.groupby(pop["controller"].astype(str)).nunique() if _has(pop, "controller") else vals.nunique()
        if int(np.max(n)) > 1:
            out.append(c)
    return out


# ----------------------------------------------------------------------------- risk-model variants

@dataclass
class Comparison:
    """The comparison table, its pooled calibration, the varying settings, the runs
    (with their ``variant`` label) and the facet columns of the figures."""

    table: TableData
    calibration: CalibrationResult
    variant_cols: list[str]
    runs: pd.DataFrame
    facet_cols: list[str]


COMPARISON_COLUMNS = (
    # (score column, label, LaTeX label, direction, format)
    ("run_cr_mean", "CR [%] ↓", r"CR [\%] $\downarrow$", -1, "{:.2f}"),
    ("run_apr_pct_mean", "APR [%]", r"APR [\%]", 0, "{:.3f}"),
    ("pooled_apr", "APR pooled [%]", r"APR$_{\text{pool}}$ [\%]", 0, "{:.3f}"),
    ("pooled_base_rate", "C_t freq [%]", r"$\bar C_t$ [\%]", 0, "{:.3f}"),
    ("pooled_brier", "BS [1] ↓", r"BS [1] $\downarrow$", -1, "{:.5f}"),
    ("pooled_reliability", "REL ↓", r"REL $\downarrow$", -1, "{:.2e}"),
    ("pooled_resolution", "RES ↑", r"RES $\uparrow$", +1, "{:.2e}"),
    ("pooled_uncertainty", "UNC", "UNC", 0, "{:.2e}"),
    ("pooled_residual", "BS−(REL−RES+UNC)", r"BS$-$(REL$-$RES$+$UNC)", 0, "{:.1e}"),
    ("pooled_log_loss", "LL [nats] ↓", r"LL [nats] $\downarrow$", -1, "{:.4f}"),
)


def comparison_variant(pop: pd.DataFrame, vcols: list[str]) -> pd.Series:
    """The variant label of each run: the varying settings, controller by its paper name."""
    if not vcols:
        return pd.Series("all", index=pop.index, dtype=object)
    shown = pop.copy()
    if "controller" in vcols:
        shown["controller"] = shown["controller"].map(lambda v: CONTROLLER_NAMES.get(str(v), v))
    lab = variant_label(shown, vcols).str.replace(r"^controller=", "", regex=True)
    return lab.replace("", "all")


def comparison(runs: pd.DataFrame, cache: StepCache, scheme: str = "log", n_bins: int = 12,
               force: bool = False) -> Comparison | None:
    """Per (scenario when several) × variant × prediction setup (× localization setup
    when several): APR against CR, pooled Brier with Murphy decomposition, log loss.
    None unless the risk settings vary (or ``force``)."""
    pop = risk_runs(runs)
    if pop.empty or not (force or risk_variants_vary(runs)):
        return None
    keys = [c for c in ("scenario", "pred_setup", "loc_setup") if _has(pop, c) and
            (c == "pred_setup" or pop[c].astype(str).nunique() > 1)]
    vcols = variant_columns(pop, keys, extra=("controller",))
    varying = set(risk_variants_vary(runs))  # a risk.* column that only differs between controllers is the controller
    vcols = [c for c in vcols if not c.startswith("risk.") or c in varying]
    vcols = prefer_presets(vcols)
    if "controller" not in vcols and _has(pop, "controller") and pop["controller"].nunique() > 1:
        vcols = ["controller", *vcols]
    pop = pop.copy()
    pop["variant"] = comparison_variant(pop, vcols)
    order = [k for k in ("scenario",) if k in keys] + ["variant"] + [k for k in keys if k != "scenario"]
    cal = pooled_calibration(pop, order, cache, scheme, n_bins)
    if cal is None:
        return None
    scores = sort_groups(cal.scores, order)
    cal.scores = scores
    block = "scenario" if "scenario" in order else None
    bold = pd.DataFrame(False, index=scores.index, columns=[c[0] for c in COMPARISON_COLUMNS])
    blocks = scores.groupby(block, sort=False) if block else [(None, scores)]
    for _, blk in blocks:
        for col, _, _, d, _ in COMPARISON_COLUMNS:
            bold.loc[blk.index, col] = best_rows(blk[col], d).to_numpy()
    columns = [KEY_LABELS.get(k, (k, k)) for k in order] + [(c[1], c[2]) for c in COMPARISON_COLUMNS] \
        + [("runs", "runs"), ("steps", "steps")]
    rows = []
    for i, r in scores.iterrows():
        row = [Cell(DASH if pd.isna(r[k]) else str(r[k])) for k in order]
        for col, _, _, _, fmt in COMPARISON_COLUMNS:
            v = r[col]
            row.append(Cell(DASH if not np.isfinite(v) else fmt.format(v), bool(bold.at[i, col])))
        row.append(Cell(f"{int(r['n_success'])}/{int(r['n_runs'])}"))
        row.append(Cell(str(int(r["pooled_n"]))))
        rows.append(row)
    notes = [
        "variant: " + (", ".join(c.removeprefix("ov:") for c in vcols) if vcols else "none varies"),
        "CR, APR: per-run means over successful runs (paper convention); pooled columns: every step with a "
        "finite P̂ of every complete run (success + timeout + aborted).",
        f"Brier decomposition BS = REL − RES + UNC + WBV − 2·WBC over bins: {cal.binning}; "
        "the residual column is BS − (REL − RES + UNC) = WBV − 2·WBC (the within-bin terms).",
        "log loss with P̂ clipped to [1e-6, 1 − 1e-6]; bold: best per "
        + ("scenario" if block else "table") + " (BS↓ REL↓ RES↑ LL↓ CR↓).",
        "runs = successful/complete.",
    ]
    table = TableData("comparison", "Risk-model variants: calibration of P̂_t", columns, rows,
                      len(order), scores, notes)
    return Comparison(table, cal, vcols, pop, [k for k in order if k != "variant"])
