"""``ducct-report RUN``: the report of one run folder.

Files in ``RUN/report/`` (or ``--out``), each only when its data is there:

- ``run.md`` — outcome and metrics with units, what was drawn and why something was not;
- ``timeseries.png`` — P̂_t (log scale, the steps with P̂ = 0 on a row labelled 0),
  the true minimum robot–pedestrian centre distance against the collision distance
  l_robot + l_person, and the steps with C_t = 1 marked on both panels;
- ``reliability.png`` / ``reliability_bins.csv`` — this run's reliability diagram;
- ``rescore.csv`` / ``rescore_scores.csv`` — the offline re-scoring of the recorded
  cycles (:mod:`.rescore`; needs ``record.npz``), with the cycles it used stated.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from sim.harness import runfolder
from sim.harness.report import figures
from sim.harness.report.calibration import brier_decomposition, describe_bins, make_edges, reliability_table
from sim.harness.report.collect import check_files, get_dotted

L_COMBINED = 0.8  # l_robot + l_person of the paper, when the run's config does not say


@dataclass
class RunReport:
    out: Path
    run_dir: Path
    files: list[Path] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    corrupt: list[tuple[str, str]] = field(default_factory=list)
    rescore: pd.DataFrame | None = None  # rescore.scores of the recorded cycles
    episode: dict = field(default_factory=dict)  # the run's episode.json


def is_run_dir(path: Path) -> bool:
    return runfolder.is_run_dir(path)


def _config(run_dir: Path) -> dict:
    try:
        return runfolder.read_config(run_dir) or {}
    except runfolder.RunFolderError:  # the collector names a broken config; here it only costs labels
        return {}


def timeseries_figure(steps: pd.DataFrame, path: Path, title: str, l_combined: float = L_COMBINED) -> Path | None:
    """Two panels over t [s]: P̂_t (log; 0 on its own row) and min_dist [m] with the
    collision distance; C_t = 1 steps shaded in both. ``steps``: columns t, p_hat,
    min_dist, c_t (any may be absent, NaN P̂ for a controller without a risk model)."""
    if steps.empty or "t" not in steps:
        return None
    t = steps["t"].to_numpy(float)
    fig, axes = figures._new(9.0, 5.6, 2, 1, sharex=True)
    ax_p, ax_d = axes[0][0], axes[1][0]
    c = steps["c_t"].to_numpy(float) if "c_t" in steps else np.zeros(len(t))
    hit = np.nan_to_num(c) > 0.5
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.05
    for a in (ax_p, ax_d):
        for t0 in t[hit]:
            a.axvspan(t0, t0 + dt, color="tab:red", alpha=0.25, lw=0)
        a.grid(alpha=0.3)
    p = pd.to_numeric(steps.get("p_hat", pd.Series(np.nan, index=steps.index)), errors="coerce").to_numpy(float)
    if np.isfinite(p).any():
        pos = p[np.isfinite(p) & (p > 0)]
        floor = max(min(float(pos.min()) if len(pos) else 1e-6, 1e-6) / 10, 1e-12)
        zero_at = floor * 1.8
        shown = np.where(p > 0, np.maximum(p, floor * 5), zero_at)
        ax_p.set_yscale("log")
        ax_p.plot(t, shown, color="tab:blue", lw=1.2, label="P̂_t (executed-step risk)")
        ax_p.axhline(floor * 5, color="grey", lw=0.8, ls=":")
        ax_p.set_ylim(floor, 1.5)
        figures._log_ticks_with_zero(ax_p.yaxis, floor, zero_at)
        ax_p.set_ylabel("P̂_t [1]")
        ax_p.legend(loc="upper right", fontsize=8)
    else:
        ax_p.text(0.5, 0.5, "no P̂_t: the controller has no risk model", transform=ax_p.transAxes,
                  ha="center", va="center", color="grey")
        ax_p.set_yticks([])
    if "min_dist" in steps:
        ax_d.plot(t, steps["min_dist"].to_numpy(float), color="black", lw=1.2,
                  label="min. robot–pedestrian centre distance")
    ax_d.axhline(l_combined, color="tab:red", ls="--", lw=1, label=f"l_robot + l_person = {l_combined:g} m")
    ax_d.set_ylim(bottom=0)
    ax_d.set_ylabel("distance [m]")
    ax_d.set_xlabel("t [s]")
    from matplotlib.patches import Patch

    handles, labels = ax_d.get_legend_handles_labels()
    handles.append(Patch(color="tab:red", alpha=0.25))
    labels.append(f"C_t = 1 ({int(hit.sum())} of {len(t)} steps)")
    ax_d.legend(handles, labels, loc="upper right", fontsize=8)
    figures._wrap_title(fig, title)
    return figures._save(fig, path)


def run_report(run_dir, out=None, bins: str = "log", n_bins: int = 12, make_figures: bool = True,
               record_every: int | None = None, rescore: bool = True, progress=None) -> RunReport:
    """Write the one-run report of ``run_dir`` into ``out`` (default ``run_dir/report``).
    ``progress(step: str)``: called before each stage (the CLI's progress line)."""
    step = progress or (lambda _s: None)
    step("reading the run")
    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "report"
    out.mkdir(parents=True, exist_ok=True)
    rep = RunReport(out, run_dir)
    rep.corrupt += check_files(run_dir)
    cfg = _config(run_dir)
    l_comb = float(get_dotted(cfg, "evaluation.l_robot", 0.3)) + float(get_dotted(cfg, "evaluation.l_person", 0.5))
    ep: dict = {}
    if not (run_dir / runfolder.EPISODE).is_file():
        rep.notes.append("no episode.json (the run did not finish)")
    else:
        try:
            ep = runfolder.read_episode(run_dir)
        except runfolder.RunFolderError as exc:  # named, not fatal
            rep.corrupt.append((str(run_dir / runfolder.EPISODE), f"{type(exc).__name__}: {exc}"[:200]))
    steps = None
    if (run_dir / runfolder.STEPS).is_file() and str(run_dir / runfolder.STEPS) not in dict(rep.corrupt):
        try:
            steps = runfolder.read_steps(run_dir)
        except runfolder.RunFolderError as exc:
            rep.corrupt.append((str(run_dir / runfolder.STEPS), f"{type(exc).__name__}: {exc}"[:200]))
    name = f"{get_dotted(cfg, 'controller.name', '?')} / {get_dotted(cfg, 'scenario.name', '?')} / " \
           f"seed {get_dotted(cfg, 'seed', '?')}"
    if steps is None:
        rep.skipped["timeseries.png"] = "no readable steps.parquet"
    else:
        step("time series and reliability")
        if make_figures:
            title = f"{name}: {ep.get('outcome', 'no outcome')}, TD {ep.get('td_s', float('nan')):.1f} s"
            p = timeseries_figure(steps, out / "timeseries.png", title, l_comb)
            if p is not None:
                rep.files.append(p)
        ph = pd.to_numeric(steps.get("p_hat", pd.Series(dtype=float)), errors="coerce")
        ok = np.isfinite(ph.to_numpy(float)) & ("c_t" in steps)
        if ok.any():
            pv, yv = ph.to_numpy(float)[ok], steps["c_t"].to_numpy(float)[ok]
            edges = make_edges(pv, bins, n_bins)
            tab = reliability_table(pv, yv, edges)
            tab.to_csv(out / "reliability_bins.csv", index=False)
            rep.files.append(out / "reliability_bins.csv")
            dec = brier_decomposition(pv, yv, edges=edges if bins != "unique" else None, scheme=bins, n_bins=n_bins)
            rep.notes.append(f"pooled over its {dec['n']} steps: APR {dec['apr']:.4g} %, C_t frequency "
                             f"{dec['base_rate']:.4g} %, Brier {dec['brier']:.4g}, log loss {dec['log_loss']:.4g} nats "
                             f"(bins {describe_bins(bins, n_bins)})")
            if make_figures:
                p = figures.reliability_figure({"": {name: tab}}, out / "reliability.png",
                                               f"Reliability of P̂_t, {name}; bins {describe_bins(bins, n_bins)}")
                if p is not None:
                    rep.files.append(p)
        else:
            rep.skipped["reliability.png"] = "no finite P̂_t (a controller without a risk model)"
    if rescore:
        step("re-scoring record.npz with every risk model")
        _rescore(rep, record_every)
    rep.episode = ep
    write_run_index(rep, ep, name)
    return rep


def _rescore(rep: RunReport, record_every: int | None) -> None:
    from sim.harness.report import rescore as rs

    run_dir = rep.run_dir
    if not (run_dir / runfolder.RECORD).is_file():
        rep.skipped["rescore.csv"] = "no record.npz (run with log.cycles=true; log.record_every=1 for every cycle)"
        return
    if str(run_dir / runfolder.RECORD) in dict(rep.corrupt):
        rep.skipped["rescore.csv"] = "record.npz unreadable"
        return
    every, rec_every = rs.check_every(run_dir, record_every)  # ValueError -> the CLI's one-line error
    frame = rs.rescore_run(run_dir, every=every)
    if frame.empty:
        rep.skipped["rescore.csv"] = "no recorded cycle with a finite label"
        return
    frame.to_csv(rep.out / "rescore.csv", index=False)
    tab = rs.scores(frame, ["logged", *rs.MODELS])
    tab.to_csv(rep.out / "rescore_scores.csv", index=False)
    rep.files += [rep.out / "rescore.csv", rep.out / "rescore_scores.csv"]
    rep.notes.append("re-scoring: " + rs.describe_every(every, rec_every, int(frame["step"].nunique())))
    rep.rescore = tab


EPISODE_UNITS = (("outcome", ""), ("td_s", "TD [s]"), ("av_mps", "AV [m/s]"), ("cr_pct", "CR [%]"),
                 ("sf", "SF [per-sample sum]"), ("apr", "APR [%]"), ("brier", "BS [1]"), ("log_loss", "LL [nats]"),
                 ("nees_loc_mean", "NEES loc mean [1]"), ("l2_loc", "L2 divergence loc [1]"),
                 ("nees_pred_mean", "NEES pred mean [1]"), ("l2_pred", "L2 divergence pred [1]"),
                 ("cycle_ms_median", "cycle median [ms]"), ("cycle_ms_p95", "cycle p95 [ms]"))


def write_run_index(rep: RunReport, ep: dict, name: str) -> None:
    lines = [f"# ducct-report: one run — {name}", "", f"Run folder: `{rep.run_dir}`", "", "| metric | value |",
             "|:--|--:|"]
    for key, label in EPISODE_UNITS:
        if key in ep:
            v = ep[key]
            if isinstance(v, float) and not np.isfinite(v) and key in ("apr", "brier", "log_loss"):
                v = "—† (no risk model)"
            elif isinstance(v, float):
                v = f"{v:.4g}"
            lines.append(f"| {label or key} | {v} |")
    lines += [""] + [f"- {n}" for n in rep.notes]
    if rep.corrupt:
        lines += ["", "## Unreadable files", ""] + [f"- `{f}`: {why}" for f, why in rep.corrupt]
    tab = rep.rescore
    if tab is not None:
        lines += ["", "## Re-scoring of the recorded cycles (h = all: pooled)", "",
                  "| h | model | n | APR [%] | C_t freq [%] | BS [1] | LL [nats] |", "|--:|:--|--:|--:|--:|--:|--:|"]
        for _, r in tab.iterrows():
            lines.append(f"| {r['h']} | {r['model']} | {int(r['n'])} | {r['apr_pct']:.4g} | {r['base_rate_pct']:.4g} "
                         f"| {r['brier']:.4g} | {r['log_loss']:.4g} |")
    figs = [f for f in rep.files if f.suffix == ".png"]
    if figs:
        lines += ["", "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figs]
    if rep.skipped:
        lines += ["", "## Not produced", ""] + [f"- {k}: {v}" for k, v in rep.skipped.items()]
    path = rep.out / "run.md"
    path.write_text("\n".join(lines) + "\n")
    rep.files.append(path)
