"""``build_report``: collect the runs, write every table, figure and CSV into the report
folder, and return what was written (the CLI prints it).

Files (each only when its data is there; ``report.md`` says why one is missing):

=============================  ==============================================================
``summary.csv``                one row per run folder: status, config columns, metrics, run_dir
``baseline.{md,tex,csv}``      scenario × controller (paper tab:experiment_metrics)
``sweeps.{md,tex,csv}``        ``--by sweep``: the DIRs side by side with their differences (replaces the rest)
``ablation.{md,tex,csv}``      scenario × C_pred × C_loc (paper's confidence ablation)
``baseline_boxplots.png``      TD, AV, CR, SF per controller and scenario (fig:baseline_boxplots)
``nees_verification.png``      NEES densities vs χ²(2) per setup (fig:L2_verification; prediction per online mode)
``nees_summary.csv``           pooled NEES mean and L2 divergence per kind and setup
``nees_horizon.csv``           mean prediction NEES per setup and horizon step
``reliability.png``            reliability diagram of P̂_t per controller / setup (/ online mode)
``calibration.csv``            pooled APR, Brier (+ Murphy decomposition), log loss per group
``reliability_bins.csv``       the bins behind reliability.png
``online.{md,tex,csv}``        online calibration: none beside aci / aci_cdt per setup (when some run has it)
``online_horizon.{csv,png}``   its coverage per horizon step (truth and the calibrator's), scale per h
``online_warmup.{csv,png}``    its truth coverage per 5-s bin of the episode (the start from a wrong setup)
``comparison.{md,tex,csv}``    risk-model variants (when a risk setting varies among one controller's runs)
``comparison_apr_cr.png``      APR against CR per run and variant
``comparison_horizon.{csv,png}`` per-horizon Brier / APR (when steps.parquet has p_hat_h*)
``streaks.csv``                per run: all-rejected and failed streaks, where they happened (report/streaks.py)
``corrupt.txt``                every unreadable file, one per line with the reason (when there are any)
``report.md``                  counts, notes and every table in one page
=============================  ==============================================================
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from sim.harness import reference
from sim.harness.report import compare as cmp
from sim.harness.report import figures, variants
from sim.harness.report.aggregate import DDOF
from sim.harness.report.calibration import BIN_SCHEMES
from sim.harness.report.collect import Collection, collect_runs
from sim.harness.report.nees import NeesPool, read_nees
from sim.harness.report.online import online_section
from sim.harness.report.streaks import streak_table
from sim.harness.report.collect import COMPLETE
from sim.harness.report.tables import (CONTROLLER_NAMES, TableData, ablation_table, baseline_population, baseline_table,
                                       sort_groups, sweep_table, variant_columns, variant_label)


@dataclass
class Report:
    out: Path
    collection: Collection
    tables: dict[str, TableData] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)  # output -> why not written
    notes: list[str] = field(default_factory=list)
    differences: list[str] = field(default_factory=list)  # "key: value (where), ..." per differing config key
    warnings: list[str] = field(default_factory=list)  # every table's warnings, printed loudly

    @property
    def corrupt(self) -> list[tuple[str, str]]:
        """Every unreadable file (collection and the readers below), once each (first reason)."""
        first: dict[str, str] = {}
        for f, why in self.collection.corrupt:
            first.setdefault(f, why)
        return list(first.items())


def default_out(dirs: list[Path]) -> Path:
    return Path(dirs[0]) / "report"


def build_report(dirs, out: str | os.PathLike | None = None, bins: str = "log", n_bins: int = 12,
                 paper: bool = True, make_figures: bool = True, compare: str = "auto",
                 nees_scenario: str | None = None, over: str = "success", by: str | None = None,
                 only: list[tuple[str, str]] | None = None, pool: bool = False, progress=None) -> Report:
    """Collect the runs below ``dirs`` and write the report into ``out``
    (default ``dirs[0]/report``). ``compare``: auto (when a risk setting varies among
    one controller's runs), yes, no. ``over``: the runs the means are over (success |
    all). ``by="sweep"``: only the side-by-side table of the DIRs (``sweeps.{md,tex,csv}``)
    — pooling sweeps of different setups into one table or figure would mix them.
    ``only``: (KEY, VALUE) pairs; the report covers the runs whose overrides set each.
    Runs whose configs differ in a key but the seed are split into variants
    (:mod:`.variants`) everywhere; ``pool=True`` averages them (the keys are still listed).
    ``progress(step: str)``: called before each stage (the CLI's progress bar)."""
    step = progress or (lambda _s: None)
    if bins not in BIN_SCHEMES:
        raise ValueError(f"unknown binning {bins!r}")
    dirs = [Path(d) for d in dirs]
    out = Path(out) if out is not None else default_out(dirs)
    out.mkdir(parents=True, exist_ok=True)
    step("reading run folders")
    col = collect_runs(dirs)
    if only:
        col = col.only(only)
    rep = Report(out, col)
    complete_dirs = set(col.complete["run_dir"].astype(str)) if len(col.summary) else set()
    summary, diff_keys = variants.add_config_columns(col.summary, col.configs, among=complete_dirs)
    if diff_keys:
        col.summary = summary
        rep.differences = variants.describe_differences(
            summary[summary["run_dir"].astype(str).isin(complete_dirs)], diff_keys)  # --by sweep: per sweep
        if pool:
            col.summary = summary = summary.drop(columns=[variants.PREFIX + k for k in diff_keys])
            rep.notes.append("--pool: runs of different setups are averaged together (keys listed above)")
        else:
            rep.notes.append("runs whose configs differ in a key other than the seed (listed above) are split "
                             "into variants in every table and figure (--pool averages them)")

    def wrote(p):
        if p is not None:
            rep.files.append(Path(p))
        return p

    summary.to_csv(out / "summary.csv", index=False)
    wrote(out / "summary.csv")
    if by == "sweep":
        step("sweeps side by side")
        t = sweep_table(summary, over=over, roots=[str(r) for r in col.roots], pool=pool) if len(summary) else None
        if t is None:
            rep.skipped["sweeps.md"] = "fewer than two sweeps with complete runs"
        else:
            rep.differences = list(t.differences)
            _write_table(rep, t)
            if make_figures:
                step("figures")
                _sweep_figures(rep, t, bins, n_bins)
        rep.skipped["baseline.md"] = "--by sweep: the side-by-side table replaces the pooled ones"
        _write_corrupt(rep)
        write_index(rep)
        return rep

    # ---- tables
    step("tables")
    for name, fn, ref in (("baseline", baseline_table, reference.baseline()),
                          ("ablation", ablation_table, reference.ablation())):
        t = fn(summary, ref, paper=paper, over=over, pool=pool) if len(summary) else None
        if t is None:
            rep.skipped[f"{name}.md"] = ("no runs with a non-standard calibration setup" if name == "ablation"
                                         else "no complete runs with scenario and controller")
            continue
        _write_table(rep, t)

    # ---- boxplots
    if make_figures:
        step("boxplots")
        runs = summary[summary["status"].isin(COMPLETE)] if len(summary) else summary
        runs, _ = baseline_population(runs) if len(runs) else (runs, None)
        hue, order = "controller", None
        if len(runs) and "controller" in runs:
            runs = runs.copy()
            keys = ["scenario", "controller"]
            vcols = [] if pool else variant_columns(runs, keys, ("pred_setup", "loc_setup"))
            if vcols:  # legend in the tables' order: controller, then the variant columns (C_pred before C_loc)
                runs["box_group"] = runs["controller"].map(lambda c: CONTROLLER_NAMES.get(str(c), str(c))) + \
                    " [" + variant_label(runs, vcols) + "]"
                hue = "box_group"
                order = sort_groups(runs.drop_duplicates("box_group"), ["controller", *vcols])["box_group"].tolist()
        p = figures.baseline_boxplots(runs, out / "baseline_boxplots.png", hue=hue, expected=runs,
                                      hue_order=order) if len(runs) else None
        if wrote(p) is None:
            rep.skipped["baseline_boxplots.png"] = "no successful runs with scenario and controller"

    # ---- NEES
    step("NEES")
    complete = col.complete
    pool = NeesPool()
    nees_runs = complete
    if nees_scenario is not None and "scenario" in complete:
        nees_runs = complete[complete["scenario"] == nees_scenario]
    # the online calibration rescales the tube: its modes are separate prediction setups, never pooled
    by_online = "online_setup" in nees_runs and nees_runs["online_setup"].astype(str).nunique() > 1
    for _, r in nees_runs.iterrows():
        pred = str(r.get("pred_setup") or "unknown") + (f", online={r['online_setup']}" if by_online else "")
        pool.add(read_nees(Path(r["run_dir"]), col.corrupt), str(r.get("loc_setup") or "unknown"), pred)
    if pool.hists:
        pool.summary().to_csv(out / "nees_summary.csv", index=False)
        wrote(out / "nees_summary.csv")
        hz = pool.horizon_frame()
        if len(hz):
            hz.to_csv(out / "nees_horizon.csv", index=False)
            wrote(out / "nees_horizon.csv")
        if make_figures:
            wrote(figures.nees_figure(pool, out / "nees_verification.png"))
        rep.notes.append(f"NEES: {pool.runs_with} runs with samples, {pool.runs_without} without"
                         + (f" (scenario {nees_scenario} only)" if nees_scenario else " (all scenarios pooled)"))
    else:
        rep.skipped["nees_verification.png"] = (f"no NEES samples (nees.parquet) in {len(nees_runs)} complete runs"
                                                + (f" of scenario {nees_scenario}" if nees_scenario else ""))

    # ---- all-rejected / failed streaks per run (deadlock material)
    st = streak_table(summary, col.corrupt) if len(summary) else None
    if st is None:
        rep.skipped["streaks.csv"] = "no complete run with a steps.parquet"
    else:
        st.to_csv(out / "streaks.csv", index=False)
        wrote(out / "streaks.csv")

    # ---- reliability / calibration
    step("calibration")
    cache = cmp.StepCache(corrupt=col.corrupt)
    groups = cmp.calibration_groups(summary) if len(summary) else []
    # one panel per scenario (c9p9 first), one curve per controller / setup / variant
    cal = cmp.pooled_calibration(summary, groups, cache, bins, n_bins, facet_cols=("scenario",)) \
        if len(summary) else None
    if cal is not None:
        cal.scores.to_csv(out / "calibration.csv", index=False)
        cal.bins.to_csv(out / "reliability_bins.csv", index=False)
        wrote(out / "calibration.csv")
        wrote(out / "reliability_bins.csv")
        if make_figures:
            wrote(figures.reliability_figure(cal.panels, out / "reliability.png",
                                             f"Reliability of P̂_t per {' / '.join(groups) or 'run set'}; "
                                             f"bins {cal.binning}"))
        rep.notes.append(f"calibration: {cal.binning}; pooled over the steps of complete runs (success + timeout + aborted)")
    else:
        rep.skipped["reliability.png"] = "no complete run of a risk-aware controller with p_hat in steps.parquet"

    # ---- online calibration (before/after: none beside aci, aci_cdt)
    sec = online_section(summary, cache, bins, n_bins, over=over) if len(summary) else None
    if sec is None:
        rep.skipped["online.md"] = "no run with online calibration (calibration/online=aci or aci_cdt)"
    else:
        _write_table(rep, sec.table)
        for name, frame, x in (("online_horizon", sec.horizon, "h"), ("online_warmup", sec.warmup, "t_start_s")):
            if frame is None:
                rep.skipped[f"{name}.csv"] = "no prediction NEES samples or per-h online lists in the online runs"
                continue
            frame.to_csv(out / f"{name}.csv", index=False)
            wrote(out / f"{name}.csv")
            if make_figures:
                row_keys = list(frame.columns[: list(frame.columns).index("runs")])  # the table's, mode included
                wrote(figures.online_profile_figure(frame, x, out / f"{name}.png", row_keys))

    # ---- risk-model variants
    if compare != "no" and len(summary):
        c = cmp.comparison(summary, cache, bins, n_bins, force=compare == "yes")
        if c is None:
            rep.skipped["comparison.md"] = (risk_model_note(rep.differences) if compare == "auto"
                                            else "no risk runs with p_hat")
        else:
            rep.tables["comparison"] = c.table
            (out / "comparison.md").write_text(c.table.to_markdown())
            (out / "comparison.tex").write_text(c.table.to_latex())
            c.calibration.scores.to_csv(out / "comparison.csv", index=False)
            for ext in ("md", "tex", "csv"):
                wrote(out / f"comparison.{ext}")
            if make_figures:  # the variants' reliability is in reliability.png (its curves include them)
                wrote(figures.apr_vs_cr_figure(c.runs, "variant", out / "comparison_apr_cr.png",
                                               facet_cols=c.facet_cols))
            if len(c.calibration.horizon):
                c.calibration.horizon.to_csv(out / "comparison_horizon.csv", index=False)
                wrote(out / "comparison_horizon.csv")
                if make_figures:
                    wrote(figures.horizon_figure(c.calibration.horizon, out / "comparison_horizon.png"))
            else:
                rep.skipped["comparison_horizon.csv"] = "steps.parquet has no per-horizon p_hat_h*/c_t_h* columns"
    if cache.notes:
        rep.notes.append(f"steps.parquet without usable p_hat / c_t in {len(cache.notes)} runs (e.g. "
                         f"{next(iter(cache.notes.values()))})")
    rep.notes.append(f"means and stds over {'successful runs' if over == 'success' else 'all finished runs'}, "
                     f"std with ddof={DDOF}; SR over success + timeout + aborted")
    _write_corrupt(rep)
    write_index(rep)
    return rep


def _write_table(rep: Report, t: TableData) -> None:
    rep.tables[t.name] = t
    rep.warnings += [f"{t.name}: {w}" for w in t.warnings]
    (rep.out / f"{t.name}.md").write_text(t.to_markdown() + (f"\n{t.companion.to_markdown()}" if t.companion else ""))
    (rep.out / f"{t.name}.tex").write_text(t.to_latex() + (f"\n{t.companion.to_latex()}" if t.companion else ""))
    t.frame.to_csv(rep.out / f"{t.name}.csv", index=False)
    rep.files += [rep.out / f"{t.name}.{ext}" for ext in ("md", "tex", "csv")]
    if t.companion is not None:  # the paper's values, same layout, printed right after ours
        rep.tables[t.companion.name] = t.companion


def _sweep_figures(rep: Report, t: TableData, bins: str, n_bins: int) -> None:
    """``--by sweep``: the boxplots with one box per sweep × controller (× variant) and the
    reliability diagrams one panel per sweep, side by side."""
    from sim.harness.report.tables import sweep_labels

    summary = rep.collection.summary
    runs = summary[summary["status"].isin(COMPLETE)].copy()
    if runs.empty or "controller" not in runs:
        return
    runs["sweep"] = sweep_labels(runs)
    order = list(dict.fromkeys(runs.set_index(runs["sweep_dir"].astype(str))["sweep"].loc[
        [str(r) for r in rep.collection.roots if str(r) in set(runs["sweep_dir"].astype(str))]]))
    tags = {sw: chr(ord("A") + i) for i, sw in enumerate(order)}
    runs["sweep"] = runs["sweep"].map(lambda sw: f"{tags.get(sw, '?')} = {sw}")
    runs["box_group"] = runs["sweep"].str.split(" = ").str[0] + ": " + runs["controller"].map(
        lambda c: CONTROLLER_NAMES.get(str(c), str(c)))
    order = sort_groups(runs.drop_duplicates("box_group"), ["sweep", "controller"])["box_group"].tolist()
    p = figures.baseline_boxplots(runs, rep.out / "sweeps_boxplots.png", hue="box_group", expected=runs,
                                  hue_order=order)
    if p is None:
        rep.skipped["sweeps_boxplots.png"] = "no successful runs"
    else:
        rep.files.append(p)
    cache = cmp.StepCache(corrupt=rep.collection.corrupt)
    cal = cmp.pooled_calibration(runs, ["sweep", "controller"], cache, bins, n_bins, facet_cols=("sweep",))
    if cal is None:
        rep.skipped["sweeps_reliability.png"] = "no complete run of a risk-aware controller with p_hat"
        return
    cal.scores.to_csv(rep.out / "sweeps_calibration.csv", index=False)
    rep.files.append(rep.out / "sweeps_calibration.csv")
    p = figures.reliability_figure(cal.panels, rep.out / "sweeps_reliability.png",
                                   f"Reliability of P̂_t per sweep; bins {cal.binning}")
    if p is not None:
        rep.files.append(p)


def _write_corrupt(rep: Report) -> None:
    if rep.corrupt:
        (rep.out / "corrupt.txt").write_text("".join(f"{f}\t{why}\n" for f, why in rep.corrupt))
        rep.files.append(rep.out / "corrupt.txt")


def write_index(rep: Report) -> None:
    c = rep.collection.counts()
    lines = ["# ducct-report", "", "Sources: " + ", ".join(str(r) for r in rep.collection.roots), "",
             f"- run folders found: {c['found']}",
             f"- used: {c['used']} (success {c['success']}, timeout {c['timeout']}, aborted {c['aborted']}, "
             f"false arrival {c['false_arrival']})",
             f"- incomplete/skipped (no episode.json): {c['incomplete']}",
             f"- failed (crashed; excluded from SR and means): {c['failed']}",
             f"- corrupt runs (episode.json or config unreadable; skipped): {c['corrupt']}",
             f"- unreadable files: {len(rep.corrupt)}"]
    lines += [f"  - `{f}`: {why}" for f, why in rep.corrupt]
    if rep.differences:
        lines += ["", "## Setups: config keys in which the runs differ (the seed aside)", ""]
        lines += [f"- `{d.split(': ', 1)[0]}`: {d.split(': ', 1)[1]}" for d in rep.differences]
    lines += [""] + [f"> **WARNING:** {w}" for w in rep.warnings]
    lines += [""] + [f"- {n}" for n in rep.notes] + [""]
    for t in rep.tables.values():
        lines += [t.to_markdown(), ""]
    figs = [f for f in rep.files if f.suffix == ".png"]
    if figs:
        lines += ["## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figs] + [""]
    if rep.skipped:
        lines += ["## Not produced", ""] + [f"- {k}: {v}" for k, v in rep.skipped.items()] + [""]
    path = rep.out / "report.md"
    path.write_text("\n".join(lines))
    rep.files.append(path)



def risk_model_note(differences: list[str]) -> str:
    """Why comparison.md is not written: no risk-model setting (``controller.risk.`` estimator,
    model, region, footprint, normalisation) varies among one controller's runs; a risk key
    that does differ (e.g. ``controller.risk.weight``, a cost weight) splits the tables'
    variants instead, and is named."""
    from sim.harness.report.collect import RISK_COLUMNS

    models = "/".join(c.removeprefix("risk.") for c in RISK_COLUMNS)
    other = [d.split(": ", 1)[0] for d in differences if d.startswith("controller.risk.")]
    note = f"no risk-model setting (controller.risk.{{{models}}}) varies among the runs of one controller"
    return note + (f"; {', '.join(other)} differs: a variant of the other tables" if other else "")
