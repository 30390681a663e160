"""The online-calibration table: runs with ``calibration/online`` aci or aci_cdt beside
the ``none`` runs of the same setups, so before and after sit side by side.

One row per scenario (× controller when several) × C_pred × C_loc (× variant: a
factor that varies inside a group, e.g. ``+risk_variant``) × online mode. The
``none`` rows are the runs without online calibration of the scenarios, controllers and
calibration setups that some online run has. Columns, with their populations:

- per-run means (std, ddof 1) over the successful runs (``over="all"``: every finished
  run), as every table of the report: the calibrator's coverage of its scored
  re-detections, overall and at the logged horizon steps (episode.json
  ``online_coverage``, ``online_coverage_h{h}`` for h in
  :data:`ducct.estimation.online_calibration.LOG_HORIZONS`; the calibrator counts them,
  so ``none`` rows have no value), the truth coverage (share of the run's prediction
  NEES samples, nees.parquet, ≤ χ²₂(1 − α): every row has it), NEES_pred, APR, Brier,
  log loss, CR, TD, all-rejected steps; SR over success + timeout + aborted;
- the target 1 − α (``calibration.online.alpha`` of the runs; the ellipse the coverage
  columns count, also for the ``none`` rows' truth coverage);
- pooled over every step with a finite P̂ of every complete run (as the comparison
  table): APR and the observed frequency of C_t, the calibration-in-the-large pair.

The section (``online.{md,tex,csv}``) is written only when some run has online
calibration; the reliability diagram splits by the online mode through
:func:`.compare.calibration_groups`. With it come two profiles per row of the table,
pooled over the complete runs (success + timeout + aborted) of the row
(:func:`online_section`):

- ``online_horizon.csv``: per horizon step h = 1..T, the truth coverage (prediction
  NEES samples of step h ≤ χ²₂(1 − α), pooled), the calibrator's own coverage of its
  scored re-detections and its final scale (means over runs of episode.json
  ``online_coverage_by_h`` / ``online_scale_final_by_h``; empty for ``none``);
- ``online_warmup.csv``: the truth coverage per ``WARMUP_BIN_S`` bin of the time the
  NEES sample was scored, i.e. how fast a start from a wrong setup is pulled in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ducct.estimation.online_calibration import LOG_HORIZONS
from sim.harness import runfolder
from sim.harness.report import compare as cmp
from sim.harness.report.aggregate import METRICS
from sim.harness.report.collect import COMPLETE, COUNTED
from sim.harness.report.nees import read_nees
from sim.harness.report.tables import (CONTROLLER_NAMES, NO_RISK, Cell, TableData, _drop_explained_setup, _fmt, _has,
                                       _norm, build_table, prefer_presets, variant_columns, variant_label)

COLUMN = "online_setup"
METRIC_KEYS = ("ocov", *(f"ocov_h{h}" for h in LOG_HORIZONS), "otarget", "tcov", "nees_pred", "othr", "oevent",
               "apr", "brier", "ll",
               "cr", "td", "sr", "all_rej")
# pooled columns (compare.COMPARISON_COLUMNS entries), inserted after APR
POOLED = ("pooled_apr", "pooled_base_rate")
RANK_NOTE = ("BS↓ LL↓ CR↓ TD↓ SR↑ all-rejected↓; coverage, target, NEES_pred, 1−σ, near-collision rate, APR and "
             "C_t freq not ranked: they aim at a value, not an extreme")
DEFAULT_ALPHA = 0.05  # OnlineCalibrationConfig.alpha, for a config from before calibration.online


def _keys(runs: pd.DataFrame) -> list[str]:
    keys = [c for c in ("scenario",) if _has(runs, c)]
    if _has(runs, "controller") and runs["controller"].nunique() > 1:
        keys.append("controller")
    return keys + [c for c in ("pred_setup", "loc_setup") if _has(runs, c)] + [COLUMN]


def online_population(runs: pd.DataFrame) -> pd.DataFrame | None:
    """The counted runs with online calibration and the ``none`` runs of the same
    scenario, controller and calibration setup; None when no run has online calibration."""
    if COLUMN not in runs:
        return None
    runs = runs[runs["status"].isin(COUNTED)].copy()
    runs[COLUMN] = runs[COLUMN].where(runs[COLUMN].notna(), "none").astype(str)
    online = runs[COLUMN] != "none"
    if not online.any():
        return None
    match = [c for c in ("scenario", "controller", "pred_setup", "loc_setup") if c in runs]
    tup = runs[match].astype(str).agg("\x1f".join, axis=1) if match else pd.Series("", index=runs.index)
    return runs[online | tup.isin(set(tup[online]))]


WARMUP_BIN_S = 5.0  # [s] time bins of online_warmup.csv


@dataclass
class CoverageProfile:
    """One run's prediction-NEES coverage: overall, and hits / samples per horizon step h
    and per ``WARMUP_BIN_S`` bin of the scoring time (index: h or the bin's start [s])."""

    truth: float
    by_h: pd.DataFrame | None = None  # index h, columns hits, n
    by_t: pd.DataFrame | None = None  # index t_bin, columns hits, n


def coverage_profile(run_dir: str, alpha: float, corrupt: list | None = None) -> CoverageProfile:
    """The run's :class:`CoverageProfile` at the ellipse χ²₂(1 − α) = −2 ln α (NaN / None
    without prediction samples); nees.parquet is read once for all three."""
    nees = read_nees(run_dir, corrupt)
    pred = nees[nees["kind"] == "pred"] if nees is not None else None
    if pred is None or not len(pred):
        return CoverageProfile(float("nan"))
    hit = pred["value"].to_numpy(float) <= -2.0 * math.log(alpha)
    frame = pd.DataFrame({"hits": hit.astype(int), "n": 1, "h": pred["h"].to_numpy(float),
                          "t_bin": np.floor(pred["t"].to_numpy(float) / WARMUP_BIN_S) * WARMUP_BIN_S})
    by = lambda col: frame.dropna(subset=[col]).groupby(col)[["hits", "n"]].sum() if frame[col].notna().any() else None
    return CoverageProfile(float(hit.mean()), by("h"), by("t_bin"))


def _episode_lists(run_dir: str, keys: tuple[str, ...]) -> dict:
    """The per-h lists of the run's episode.json (absent or unreadable: {})."""
    try:
        ep = runfolder.read_episode(run_dir)
    except runfolder.RunFolderError:
        return {}
    return {k: np.asarray(ep[k], float) for k in keys if isinstance(ep.get(k), list) and ep[k]}


@dataclass
class OnlineSection:
    """The online table and its two profiles (module docstring); a profile is None when
    no run of the section has the data."""

    table: TableData
    horizon: pd.DataFrame | None
    warmup: pd.DataFrame | None


def _profiles(pop: pd.DataFrame, keys: list[str], profiles: dict) -> tuple[pd.DataFrame | None, pd.DataFrame | None]:
    """Pool the per-run profiles (``profiles``: pop index -> CoverageProfile) of the complete
    runs per row key: (horizon frame, warm-up frame)."""
    hz, wu = [], []
    done = pop[pop["status"].isin(COMPLETE)]
    for key, g in done.groupby(keys, sort=False, dropna=False):
        key = dict(zip(keys, key if isinstance(key, tuple) else (key,)))
        parts_h = [profiles[i].by_h for i in g.index if i in profiles and profiles[i].by_h is not None]
        parts_t = [profiles[i].by_t for i in g.index if i in profiles and profiles[i].by_t is not None]
        lists = [_episode_lists(rd, ("online_coverage_by_h", "online_scale_final_by_h")) for rd in g["run_dir"]]
        if parts_h or any(lists):
            h_max = max([int(p.index.max()) for p in parts_h] + [len(v) for d in lists for v in d.values()] + [0])
            rows = pd.DataFrame(index=pd.RangeIndex(1, h_max + 1, name="h"))
            if parts_h:
                tot = pd.concat(parts_h).groupby(level=0).sum()
                tot.index = tot.index.astype(int)
                rows["truth_coverage"] = tot["hits"] / tot["n"]
                rows["nees_samples"] = tot["n"]
            for col, src in (("online_coverage", "online_coverage_by_h"), ("online_scale_final", "online_scale_final_by_h")):
                vals = [d[src] for d in lists if src in d]
                if vals:
                    pad = np.full((len(vals), h_max), np.nan)
                    for r, v in enumerate(vals):
                        pad[r, : len(v)] = v
                    rows[col] = np.nanmean(pad, axis=0) if np.isfinite(pad).any() else np.nan
            hz.append(rows.reset_index().assign(**key, runs=len(g), target=float(g["online_target"].mean())))
        if parts_t:
            tot = pd.concat(parts_t).groupby(level=0).sum()
            wu.append(pd.DataFrame({"t_start_s": tot.index, "truth_coverage": (tot["hits"] / tot["n"]).to_numpy(),
                                    "nees_samples": tot["n"].to_numpy()}).assign(**key, runs=len(g),
                                                                                 target=float(g["online_target"].mean())))
    return _stack(hz, keys), _stack(wu, keys)


def _stack(frames: list[pd.DataFrame], keys: list[str]) -> pd.DataFrame | None:
    """The frames one under the other, the row keys and run count first."""
    if not frames:
        return None
    f = pd.concat(frames, ignore_index=True)
    return f[[*keys, "runs", *[c for c in f.columns if c not in (*keys, "runs")]]]


def online_table(runs: pd.DataFrame, cache: cmp.StepCache, bins: str = "log", n_bins: int = 12,
                 over: str = "success") -> TableData | None:
    """The online-calibration table (module docstring), or None without online runs."""
    sec = online_section(runs, cache, bins, n_bins, over)
    return sec.table if sec is not None else None


def online_section(runs: pd.DataFrame, cache: cmp.StepCache, bins: str = "log", n_bins: int = 12,
                   over: str = "success") -> OnlineSection | None:
    """The online-calibration table and its profiles (module docstring), or None without online runs."""
    pop = online_population(runs)
    if pop is None:
        return None
    alpha = pd.to_numeric(pop["online_alpha"], errors="coerce") if "online_alpha" in pop \
        else pd.Series(np.nan, index=pop.index)
    alpha = alpha.fillna(DEFAULT_ALPHA)
    pop["online_target"] = 1.0 - alpha
    profiles = {i: coverage_profile(rd, a, cache.corrupt)
                for i, rd, a, st in zip(pop.index, pop["run_dir"], alpha, pop["status"]) if st in COMPLETE}
    pop["truth_coverage"] = [profiles[i].truth if i in profiles else np.nan for i in pop.index]
    keys = _keys(pop)
    notes = []
    vcols = _drop_explained_setup(pop, keys, prefer_presets(variant_columns(pop, keys, ("setup",))))
    if vcols:
        pop["variant"] = variant_label(pop, vcols)
        keys.insert(keys.index(COLUMN), "variant")  # before the online mode: none beside aci of one variant
        notes.append("variant: factors that vary inside a group (" + ", ".join(
            c.removeprefix("ov:") for c in vcols) + ")")
    if "controller" not in keys and _has(pop, "controller"):
        notes.append("controller: " + ", ".join(CONTROLLER_NAMES.get(c, c) for c in
                                                sorted(pop["controller"].dropna().astype(str).unique())))
    metrics = tuple(m for m in METRIC_KEYS if m == "sr" or METRICS[m].column in pop.columns)
    t = build_table("online", "Online calibration: before (none) and after (aci, aci_cdt)", pop, keys, metrics,
                    None, None, paper=False, notes=notes, over=over, rank_note=RANK_NOTE)
    _add_pooled(t, pop, keys, cache, bins, n_bins)
    eps = sorted(pd.to_numeric(pop.loc[pop[COLUMN] == "aci_cdt", "online_epsilon"], errors="coerce").dropna()
                 .unique()) if "online_epsilon" in pop else []
    if eps:
        t.notes.append("aci_cdt target rate ε (calibration.online.epsilon): " + ", ".join(f"{e:g}" for e in eps))
    t.notes.append("APR pooled [%], C_t freq [%]: pooled over every step with a "
                   "finite P̂ of every complete run (success + timeout + aborted) of the row; C_t freq is the "
                   "share of those steps closer than l_robot + l_person to a pedestrian (what P̂ predicts).")
    horizon, warmup = _profiles(pop, keys, profiles)
    return OnlineSection(t, horizon, warmup)


def _add_pooled(t: TableData, pop: pd.DataFrame, keys: list[str], cache: cmp.StepCache, bins: str,
                n_bins: int) -> None:
    """Insert the pooled APR and C_t frequency columns after APR (cells and frame)."""
    cal = cmp.pooled_calibration(pop, keys, cache, bins, n_bins)
    frame = t.frame
    for col in POOLED:
        frame[col] = np.nan
    if cal is not None:
        idx = {tuple(_norm(r[k]) for k in keys): i for i, r in cal.scores.iterrows()}
        for i, r in frame.iterrows():
            j = idx.get(tuple(_norm(r[k]) for k in keys))
            if j is not None:
                for col in POOLED:
                    frame.at[i, col] = cal.scores.at[j, col]
    labels = [c[0] for c in t.columns]
    at = labels.index(METRICS["apr"].label) + 1 if METRICS["apr"].label in labels else len(labels) - 1
    spec = {c[0]: c for c in cmp.COMPARISON_COLUMNS}
    t.columns[at:at] = [(spec[c][1], spec[c][2]) for c in POOLED]
    for row, (_, r) in zip(t.rows, frame.iterrows()):
        row[at:at] = [Cell(NO_RISK if not r["has_risk"] else _fmt(r[c], spec[c][4])) for c in POOLED]
