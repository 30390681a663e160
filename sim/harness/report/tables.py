"""The paper's tables from the summary frame, as Markdown, LaTeX (booktabs) and rich.

- :func:`baseline_table` — paper tab:experiment_metrics (baseline): scenario × controller,
  TD, AV, CR, SF mean (std) over successful runs, SR over all non-failed runs.
- :func:`ablation_table` — the confidence-ablation table: scenario × C_pred × C_loc
  (× controller when several), the same plus APR, Brier score, log loss.

Best value per scenario (block) in bold, direction as the paper's arrows (TD↓ AV↑ CR↓
SF↓ SR↑ BS↓ LL↓; APR not ranked), ranked on the unrounded means, ties all bold. Next to
each measured cell a ``paper`` cell with the paper's number (shipped in
:mod:`sim.harness.reference`), "—" where the paper has none. Factors that vary inside a
table's groups (a swept override such as ``controller.risk.model``, a calibration setup
in the baseline table) become a ``variant`` key column instead of being averaged over.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from sim.harness.report.aggregate import (ABLATION_METRICS, BASELINE_METRICS, METRICS, UNIT_NOTES, aggregate,
                                          best_rows)
from sim.harness.report import variants
from sim.harness.report.collect import CHOICE_COLUMNS, COUNTED, RISK_COLUMNS

DASH = "—"
CONTROLLER_NAMES = {"vanilla": "Vanilla-MPPI", "dra": "DRA-MPPI", "dra_official": "DRA-MPPI (official code)",
                    "ducct": "DUCCT-MPPI"}
ORDER = {
    "controller": ["vanilla", "dra", "dra_official", "ducct"],
    "pred_setup": ["over", "under", "standard"],
    "loc_setup": ["over", "under", "standard"],
    "online_setup": ["none", "aci", "aci_cdt"],
}
KEY_LABELS = {
    "scenario": ("Scenario", "Scenario"),
    "controller": ("Controller", "Controller"),
    "pred_setup": ("C_pred", r"$C_{\text{pred}}$"),
    "loc_setup": ("C_loc", r"$C_{\text{loc}}$"),
    "online_setup": ("online", "online"),
    "variant": ("Variant", "Variant"),
}
# override keys that are table keys or bookkeeping, never a variant (+calibration_setup is
# the pair calibration/localization, calibration/prediction: shown as C_loc, C_pred)
_NOT_VARIANT = {"seed", "controller", "scenario", "calibration/localization", "calibration/prediction", "experiment",
                "calibration_setup"}
_GROUP_COLUMN = {group: col for col, (group, _) in CHOICE_COLUMNS.items()}  # config group -> its label column


@dataclass
class Cell:
    text: str
    bold: bool = False


@dataclass
class TableData:
    """A rendered-agnostic table: ``n_keys`` leading key columns (grouped like
    \\multirow), then value columns. ``block`` rows share the first key (a scenario)."""

    name: str
    title: str
    columns: list[tuple[str, str]]  # (markdown/rich label, LaTeX label)
    rows: list[list[Cell]]
    n_keys: int
    frame: pd.DataFrame  # the aggregated numbers (+ paper_* columns) behind the cells
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)  # printed loudly (every run of a row timed out, ...)
    differences: list[str] = field(default_factory=list)  # config keys that differ, printed before the table
    companion: "TableData | None" = None  # the paper's values in the same layout (written beside this one)

    @property
    def preface(self) -> list[str]:
        return [f"differs: {d}" for d in self.differences]

    def to_markdown(self) -> str:
        head = "| " + " | ".join(c[0] for c in self.columns) + " |"
        align = "|" + "|".join(":--" if i < self.n_keys else "--:" for i in range(len(self.columns))) + "|"
        lines = [f"**{self.title}**", ""] + [f"- {p}" for p in self.preface] + ([""] if self.preface else [])
        lines += [f"> **WARNING:** {w}" for w in self.warnings]
        lines += ([""] if self.warnings else []) + [head, align]
        prev = [None] * self.n_keys
        for row in self.rows:
            cells = []
            for i, c in enumerate(row):
                text = c.text
                if i < self.n_keys:
                    same = all(prev[j] == row[j].text for j in range(i + 1))
                    text = "" if same else text
                cells.append(f"**{text}**" if c.bold and text else text.replace("|", "\\|"))
            prev = [row[j].text for j in range(self.n_keys)]
            lines.append("| " + " | ".join(cells) + " |")
        lines += [""] + [f"- {n}" for n in self.notes]
        return "\n".join(lines).rstrip() + "\n"

    def to_latex(self) -> str:
        ncol = len(self.columns)
        spec = "l" * self.n_keys + " " + "r" * (ncol - self.n_keys)
        out = [f"% {self.title}", "% needs \\usepackage{booktabs,multirow}",
               "\\begin{tabular}{" + spec + "}", "\\toprule",
               " & ".join(c[1] for c in self.columns) + " \\\\", "\\midrule"]
        spans = _spans(self.rows, self.n_keys)
        for r, row in enumerate(self.rows):
            if r > 0 and row[0].text != self.rows[r - 1][0].text:
                out.append("\\midrule")
            elif r > 0 and self.n_keys > 2 and row[1].text != self.rows[r - 1][1].text:
                out.append(f"\\cmidrule(lr){{2-{ncol}}}")
            cells = []
            for i, c in enumerate(row):
                if i < self.n_keys:
                    span = spans[r][i]
                    if span == 0:
                        cells.append("")
                        continue
                    text = latex_escape(c.text)
                    cells.append(f"\\multirow{{{span}}}{{*}}{{{text}}}" if span > 1 else text)
                else:
                    text = latex_escape(c.text)
                    cells.append(f"\\textbf{{{text}}}" if c.bold else text)
            out.append(" & ".join(cells) + " \\\\")
        out += ["\\bottomrule", "\\end{tabular}"]
        out += [f"% WARNING: {w}" for w in self.warnings] + [f"% {n}" for n in self.notes]
        return "\n".join(out) + "\n"

    def to_rich(self):
        from rich.table import Table

        t = Table(title=_rich_escape(self.title), show_lines=False)
        for i, c in enumerate(self.columns):
            t.add_column(_rich_escape(c[0]), justify="left" if i < self.n_keys else "right",
                         style="dim" if c[0] == "paper" else None)
        prev = [None] * self.n_keys
        for row in self.rows:
            if prev[0] is not None and row[0].text != prev[0]:
                t.add_section()
            cells = []
            for i, c in enumerate(row):
                text = c.text
                if i < self.n_keys and all(prev[j] == row[j].text for j in range(i + 1)):
                    text = ""
                cells.append(f"[bold]{_rich_escape(text)}[/bold]" if c.bold else _rich_escape(text))
            prev = [row[j].text for j in range(self.n_keys)]
            t.add_row(*cells)
        return t


def _rich_escape(s: str) -> str:
    return s.replace("[", "\\[")


def _spans(rows: list[list[Cell]], n_keys: int) -> list[list[int]]:
    """Row span of each key cell: >0 at the first row of a run of equal keys (with equal
    parents), 0 on the rows it covers."""
    spans = [[1] * n_keys for _ in rows]
    for i in range(n_keys):
        r = 0
        while r < len(rows):
            e = r + 1
            while e < len(rows) and all(rows[e][j].text == rows[r][j].text for j in range(i + 1)):
                e += 1
            spans[r][i] = e - r
            for k in range(r + 1, e):
                spans[k][i] = 0
            r = e
    return spans


_LATEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                  "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
                  "—": "---", "²": "$^2$", "↓": r"$\downarrow$", "↑": r"$\uparrow$",
                  "†": r"\textsuperscript{\dag}", "‡": r"\textsuperscript{\ddag}", "−": "$-$", "·": r"$\cdot$"}


def latex_escape(s: str) -> str:
    return "".join(_LATEX_SPECIAL.get(ch, ch) for ch in str(s))


# ----------------------------------------------------------------------------- helpers

def _order_key(col: str):
    order = ORDER.get(col, [])

    def key(v):
        s = "" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)
        rank = order.index(s) if s in order else len(order)
        return (rank, [(0, int(p), "") if p.isdigit() else (1, 0, p) for p in re.split(r"(\d+)", s) if p])
    return key


def sort_groups(frame: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    if frame.empty:
        return frame
    idx = sorted(frame.index, key=lambda i: tuple(_order_key(k)(frame.at[i, k]) for k in keys))
    return frame.loc[idx].reset_index(drop=True)


def _has(frame: pd.DataFrame, col: str) -> bool:
    return col in frame.columns and frame[col].notna().any()


def variant_columns(runs: pd.DataFrame, keys: list[str], extra: tuple[str, ...] = ()) -> list[str]:
    """Columns (risk settings, swept overrides, ``extra``) that take more than one value
    inside some group of ``keys`` — factors a table must not average over. When the frame
    has the config columns of :mod:`.variants` (``cfg:*``) they decide: the runs of a group
    are split wherever their configs differ in a key but the seed, and named by the fewest
    of these columns (``extra``, overrides, risk settings first, then ``cfg:*``) that tell
    the variants apart."""
    if any(c.startswith(variants.PREFIX) for c in runs.columns):
        return variants.split_columns(runs, keys, [c for c in _candidates(runs, keys, extra) if c != "setup"])
    return _varying(runs, keys, _candidates(runs, keys, extra))


def _candidates(runs: pd.DataFrame, keys: list[str], extra: tuple[str, ...]) -> list[str]:
    cands = [c for c in (*extra, *RISK_COLUMNS) if c in runs.columns and c not in keys]
    covered = {f"controller.{c}" for c in cands if c.startswith("risk.")}
    for c in runs.columns:
        if not c.startswith("ov:"):
            continue
        k = c[3:]
        if k in _NOT_VARIANT or k.startswith("hydra") or k in covered or k in keys or _GROUP_COLUMN.get(k) in keys:
            continue
        # name a variant by the resolved value where the config has the key, so a run that set
        # it in a yaml of its own is not labelled "default" (docs/extending.md's cv_yaml)
        # (an override whose resolved value is the same in every run names no difference)
        cfg_col = variants.PREFIX + k
        if cfg_col in runs.columns:
            cands.append(cfg_col)
        elif not any(col.startswith(variants.PREFIX) for col in runs.columns):
            cands.append(c)  # no config read: the override is all there is
    return cands


def _varying(runs: pd.DataFrame, keys: list[str], cands: list[str]) -> list[str]:
    if runs.empty or not cands:
        return []
    grp = runs.groupby(keys, dropna=False) if keys else None
    out = []
    for c in cands:
        vals = runs[c].astype(object).where(runs[c].notna(), None).astype(str)
        n = vals.groupby([runs[k] for k in keys], dropna=False).nunique() if grp is not None else vals.nunique()
        if int(np.max(n)) > 1:
            out.append(c)
    return out


def prefer_presets(vcols: list[str]) -> list[str]:
    """A swept ``conf/risk_variant`` preset names its risk.* settings: label by it alone."""
    if "ov:risk_variant" in vcols:
        return [c for c in vcols if not c.startswith("risk.")]
    return vcols


def _drop_explained_setup(runs: pd.DataFrame, keys: list[str], vcols: list[str]) -> list[str]:
    """Leave out the ``setup`` variant when the other varying columns already separate
    its values (a swept ``controller.risk.model`` is both a variant and a setup difference)."""
    if "setup" not in vcols or len(vcols) == 1:
        return vcols
    rest = [c for c in vcols if c != "setup"]
    g = runs.assign(**{c: runs[c].astype(str) for c in rest}).groupby(list(keys) + rest, dropna=False)["setup"]
    return rest if int(g.nunique().max()) <= 1 else vcols


def variant_label(runs: pd.DataFrame, cols: list[str]) -> pd.Series:
    """"risk.model=exact, K=800"-style label per run from the varying ``cols``."""
    if not cols:
        return pd.Series("", index=runs.index, dtype=object)
    parts = [runs[c].astype(object).map(lambda v, c=c: variants.item_label(c, v)) for c in cols]
    lab = parts[0]
    for p in parts[1:]:
        lab = lab + ", " + p
    return lab.astype(object)


def _fmt(x, fmt: str) -> str:
    return DASH if x is None or not np.isfinite(x) else fmt.format(x)


def _cell(mean, std, m) -> str:
    if mean is None or not np.isfinite(mean):
        return DASH
    if not m.std:
        return m.fmt.format(mean)
    return f"{m.fmt.format(mean)} ({_fmt(std, m.fmt)})"


NO_RISK = DASH + "†"
NO_RISK_NOTE = "—†: the controller has no risk model (Vanilla-MPPI), so it has no P̂_t to score."
OVER_NOTES = {
    "success": "mean (std) over successful runs (the paper's convention), std with ddof=1; SR over all "
               "non-failed runs (success + timeout + aborted); n = successful/non-failed runs; crashed runs "
               "excluded.",
    "all": "mean (std) over ALL finished runs (success + timeout + aborted; --over all), std with ddof=1; SR "
           "over the same runs; n = successful/non-failed runs; crashed runs excluded.",
}


def build_table(name: str, title: str, runs: pd.DataFrame, keys: list[str], metrics: tuple[str, ...],
                reference: pd.DataFrame | None, ref_keys: dict[str, str] | None, ref_filter=None,
                paper: bool = True, notes: list[str] | None = None, variant_extra: tuple[str, ...] = (),
                over: str = "success", rank_note: str | None = None, pool: bool = False) -> TableData:
    """Aggregate ``runs`` by ``keys`` (+ a variant column if needed) and lay out the cells.

    ``reference``: the paper's frame; ``ref_keys`` maps our key column -> its column;
    ``ref_filter(row) -> bool`` says whether a row may carry the paper's value; a row
    whose runs' setup differs from the paper's (``paper_diff``) never does.
    ``over``: "success" (paper) or "all" — the runs the means are over. ``rank_note``:
    what the bold cells rank, when not the paper tables' directions. ``pool``: average
    over the variants instead of splitting them (``--pool``)."""
    notes = list(notes or [])
    warnings: list[str] = []
    runs = runs.copy()
    vcols = [] if pool else _drop_explained_setup(runs, keys, variant_columns(runs, keys, variant_extra))
    keys = list(keys)
    if vcols:
        runs["variant"] = variant_label(runs, vcols)
        keys = keys + ["variant"]
        notes.append("variant: runs whose configs differ in a key other than the seed are never averaged "
                     "together; named by " + ", ".join(variants.short_key(c) for c in vcols))
    metrics = tuple(m for m in metrics if m == "sr" or METRICS[m].column in runs.columns)
    agg = sort_groups(aggregate(runs, keys, metrics, over=over), keys)
    agg["paper_diff"] = _group_diffs(runs, keys, agg)
    # the paper's numbers
    show_paper = paper and reference is not None and ref_keys is not None
    differs = pd.Series(False, index=agg.index)
    if show_paper:
        ref = reference.rename(columns={v: k for k, v in ref_keys.items()})
        ref = ref.rename(columns={c: f"paper_{c}" for c in ref.columns if c not in ref_keys})
        for k in ref_keys:
            ref[k] = ref[k].astype(str)
            agg[k] = agg[k].astype(object)
        agg = agg.merge(ref, how="left", on=list(ref_keys), sort=False)
        ok = agg.apply(ref_filter, axis=1) if ref_filter is not None and len(agg) else pd.Series(True, index=agg.index)
        differs = agg["paper_diff"].astype(str) != ""
        for c in [c for c in agg.columns if c.startswith("paper_") and c != "paper_diff"]:
            agg[c] = agg[c].where(ok.astype(bool) & ~differs, np.nan)
        if differs.any():
            diffs = sorted({d for v in agg.loc[differs, "paper_diff"] for d in str(v).split("; ") if d})
            notes.append(f"the paper's values are left out for {int(differs.sum())} of {len(agg)} rows because "
                         "their setup is not the paper's: " + "; ".join(diffs))
    # the paper's columns in the paper's order; its values go into a companion table of the same layout
    columns = [KEY_LABELS.get(k, (k, latex_escape(k))) for k in keys]
    columns += [(METRICS[m].label, METRICS[m].latex) for m in metrics]
    paper_columns = list(columns)
    columns.append(("n", "$n$"))
    paper_rows: list[list[Cell]] = []
    # bold: best per block (first key), never an empty cell, an SR of 0 or a cell without successes
    bold = pd.DataFrame(False, index=agg.index, columns=list(metrics))
    if len(agg):
        for _, blk in agg.groupby(keys[0], dropna=False, sort=False):
            for m in metrics:
                md = METRICS[m]
                col = "sr" if m == "sr" else f"{md.column}_mean"
                vals = pd.to_numeric(blk[col], errors="coerce").where(blk["n_runs"] > 0)
                if m == "sr":
                    vals = vals.where(vals > 0)
                bold.loc[blk.index, m] = best_rows(vals, md.direction).to_numpy()
    rows = []
    no_risk_used = False
    for i, r in agg.iterrows():
        row = []
        for k in keys:
            v = r[k]
            text = DASH if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)
            if k == "controller":
                text = CONTROLLER_NAMES.get(text, text)
            row.append(Cell(text))
        for m in metrics:
            md = METRICS[m]
            if md.risk and not r["has_risk"]:
                row.append(Cell(NO_RISK))
                no_risk_used = True
            elif m == "sr":
                row.append(Cell(_cell(r["sr"], None, md), bool(bold.at[i, m])))
            else:
                row.append(Cell(_cell(r[f"{md.column}_mean"], r[f"{md.column}_std"], md), bool(bold.at[i, m])))
        if show_paper and not differs.at[i]:
            prow = [Cell(c.text) for c in row[:len(keys)]]
            for m in metrics:
                md = METRICS[m]
                pm = r.get(f"paper_{md.paper}" if m == "sr" else f"paper_{md.paper}_mean", np.nan)
                ps = np.nan if m == "sr" else r.get(f"paper_{md.paper}_std", np.nan)
                prow.append(Cell(_cell(_num(pm), _num(ps), md)))
            if any(c.text != DASH for c in prow[len(keys):]):
                paper_rows.append(prow)
        n = f"{int(r['n_success'])}/{int(r['n_runs'])}"
        if r["n_failed"]:
            n += f" (+{int(r['n_failed'])} failed)"
        row.append(Cell(n))
        rows.append(row)
        label = " / ".join(c.text for c in row[:len(keys)])
        if r["n_runs"] > 0 and r["n_success"] == 0:
            why = _no_success(r)
            hint = "; the route may be longer than episode.time_limit_s allows" if why.startswith("timed") else ""
            warnings.append(f"every run of {label} {why}: "
                            + ("its means are over these unsuccessful runs (--over all)" if over == "all" else
                               "no metric mean (—)" + hint))
        elif r["n_runs"] == 0 and r["n_failed"] > 0:
            warnings.append(f"every run of {label} crashed ({int(r['n_failed'])} failed): no values")
    notes.append(OVER_NOTES[over])
    notes.append("bold: best per " + KEY_LABELS.get(keys[0], (keys[0],))[0].lower()
                 + " on the unrounded means (" + (rank_note or "TD↓ AV↑ CR↓ SF↓ SR↑ BS↓ LL↓; APR not ranked")
                 + "); never an empty cell or an SR of 0.")
    if no_risk_used:
        notes.append(NO_RISK_NOTE)
    notes += [UNIT_NOTES[m] for m in metrics if m in UNIT_NOTES]
    companion = None
    if paper_rows:
        notes.append(f"the paper's values: the table after this one ({name}_paper), same columns, only the rows "
                     "whose runs have the paper's whole setup")
        companion = TableData(f"{name}_paper", f"{title}: the paper's values (same rows and columns)", paper_columns,
                              paper_rows, len(keys), agg[[c for c in agg.columns if not c.startswith("paper_")
                                                          or c == "paper_diff"][:len(keys)]],
                              ["copied from the paper (sim/harness/reference); bold as the paper prints it is not "
                               "reproduced"])
    elif show_paper:
        notes.append("the paper's values: no row has the paper's whole setup (scenario layout included), so none "
                     "is shown")
    return TableData(name, title, columns, rows, len(keys), agg, notes, warnings, companion=companion)


def _no_success(r, prefix: str = "") -> str:
    """"timed out (2 of 2)" or "did not succeed (1 timeout, 1 aborted of 2)"."""
    n, to, ab = (int(r[f"{prefix}{k}"]) for k in ("n_runs", "n_timeout", "n_aborted"))
    if to == n:
        return f"timed out ({n} of {n})"
    return f"did not succeed ({to} timeout, {ab} aborted of {n})"


def _group_diffs(runs: pd.DataFrame, keys: list[str], agg: pd.DataFrame) -> list[str]:
    """Per row of ``agg``: the union of its runs' ``paper_diff`` entries ("" = paper's setup)."""
    if "paper_diff" not in runs or not len(agg):
        return [""] * len(agg)
    pop = runs[runs["status"].isin(COUNTED)]
    found: dict[tuple, set] = {}
    for key, g in pop.groupby(keys, dropna=False, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        found[tuple(_norm(k) for k in key)] = {d for v in g["paper_diff"].fillna("") for d in str(v).split("; ") if d}
    return ["; ".join(sorted(found.get(tuple(_norm(r[k]) for k in keys), set()))) for _, r in agg.iterrows()]


def _norm(v):
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)


def _num(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


# ----------------------------------------------------------------------------- the two tables

def _counted(runs: pd.DataFrame) -> pd.DataFrame:
    return runs[runs["status"].isin(COUNTED)]


def baseline_population(runs: pd.DataFrame) -> tuple[pd.DataFrame, str | None]:
    """The runs of the baseline table and boxplots: when the runs hold several
    calibration setups and some standard/standard ones, only those (the paper's baseline
    used the standard setup); else all. Returns (runs, note or None)."""
    if _has(runs, "loc_setup") and _has(runs, "pred_setup"):
        std = (runs["loc_setup"] == "standard") & (runs["pred_setup"] == "standard")
        if std.any() and not std.all():
            return runs[std], (f"only the {int(std.sum())} runs with standard localization and prediction "
                               f"calibration ({int((~std).sum())} others left to the ablation table)")
    return runs, None


def baseline_table(runs: pd.DataFrame, reference: pd.DataFrame | None = None, paper: bool = True,
                   over: str = "success", pool: bool = False) -> TableData | None:
    """Scenario × controller table of :func:`baseline_population`, or None without
    scenario/controller columns."""
    runs = _counted(runs)
    if not (_has(runs, "scenario") and _has(runs, "controller")) or runs.empty:
        return None
    runs, note = baseline_population(runs)
    return build_table("baseline", "Baseline comparison (paper tab:experiment_metrics)", runs,
                       ["scenario", "controller"], BASELINE_METRICS, reference,
                       {"scenario": "scenario", "controller": "controller"}, paper=paper,
                       notes=[note] if note else [], variant_extra=("setup", "pred_setup", "loc_setup"), over=over,
                       pool=pool)


def ablation_table(runs: pd.DataFrame, reference: pd.DataFrame | None = None, paper: bool = True,
                   over: str = "success", pool: bool = False) -> TableData | None:
    """Scenario × C_pred × C_loc (× controller when several) table of the runs whose
    calibration is not standard/standard, plus standard/standard runs of the same
    controllers and scenarios as reference rows; None when no run has a non-standard setup or the
    grouping columns are missing. The paper's values are DUCCT-MPPI's."""
    runs = _counted(runs)
    if not all(_has(runs, c) for c in ("scenario", "pred_setup", "loc_setup")) or runs.empty:
        return None
    std = (runs["loc_setup"] == "standard") & (runs["pred_setup"] == "standard")
    if std.all():
        return None
    # standard/standard runs enter as reference rows: same controllers, same scenarios
    keep = ~std
    if _has(runs, "controller"):
        keep |= std & runs["controller"].isin(set(runs.loc[~std, "controller"].dropna()))
    else:
        keep |= std
    keep &= runs["scenario"].isin(set(runs.loc[~std, "scenario"]))
    runs = runs[keep]
    keys = ["scenario"]
    if _has(runs, "controller") and runs["controller"].nunique() > 1:
        keys.append("controller")
    keys += ["pred_setup", "loc_setup"]

    only = set(runs["controller"].dropna()) if _has(runs, "controller") else set()

    def is_ducct(row) -> bool:  # the paper's ablation is DUCCT-MPPI's
        if "controller" in row.index:
            return row["controller"] == "ducct"
        return only <= {"ducct"}

    return build_table("ablation", "Confidence ablation (paper §V-C-3)", runs, keys, ABLATION_METRICS,
                       reference, {"scenario": "scenario", "pred_setup": "pred", "loc_setup": "loc"},
                       ref_filter=is_ducct, paper=paper, over=over, variant_extra=("setup",), pool=pool)


# ----------------------------------------------------------------------------- sweeps side by side

def sweep_labels(runs: pd.DataFrame) -> pd.Series:
    """Per run: the name of its sweep folder (the DIR it was found under); the full
    path where two DIRs share a name."""
    root = runs["sweep_dir"].astype(str)
    names = {r: Path(r).name or r for r in root.unique()}
    if len(set(names.values())) < len(names):
        names = {r: r for r in names}
    return root.map(names)


def sweep_table(runs: pd.DataFrame, metrics: tuple[str, ...] = ABLATION_METRICS, over: str = "success",
                roots: list[str] | None = None, pool: bool = False) -> TableData | None:
    """``ducct-report A B --by sweep``: one row per scenario × controller (× variant), a
    column group per sweep (mean (std), SR, n) and one per later sweep's difference to
    the first (mean B − mean A; SR in points). No bold (the sweeps may differ in setup:
    the notes say how). Sweeps in the order of ``roots`` (the DIRs as given). None with
    fewer than two sweeps. ``differences`` (printed first): every config key in which the
    sweeps' runs differ, with the sweeps holding each value (:mod:`.variants`)."""
    runs = _counted(runs).copy()
    if runs.empty or "sweep_dir" not in runs:
        return None
    runs["sweep"] = sweep_labels(runs)
    rank = {r: i for i, r in enumerate(roots or [])}
    order = sorted(dict.fromkeys(runs["sweep_dir"].astype(str)), key=lambda r: rank.get(r, len(rank)))
    sweeps = list(dict.fromkeys(runs.set_index(runs["sweep_dir"].astype(str))["sweep"].loc[order]))
    if len(sweeps) < 2:
        return None
    keys = [k for k in ("scenario", "controller") if _has(runs, k)]
    vcols = [] if pool else variant_columns(runs, keys + ["sweep"], ("pred_setup", "loc_setup"))
    notes, warnings = [], []
    tag = {sw: chr(ord("A") + i) if i < 26 else f"S{i}" for i, sw in enumerate(sweeps)}  # short column tags
    runs["sweep_tag"] = runs["sweep"].map(tag)
    cfg_keys = [c.removeprefix(variants.PREFIX) for c in runs.columns if c.startswith(variants.PREFIX)]
    differences = variants.describe_differences(runs, cfg_keys, by="sweep_tag")
    if vcols:
        runs["variant"] = variant_label(runs, vcols)
        keys.append("variant")
        notes.append("variant: factors that vary inside a sweep's group (" + ", ".join(
            c.removeprefix("ov:") for c in vcols) + ")")
    metrics = tuple(m for m in metrics if m == "sr" or METRICS[m].column in runs.columns)
    aggs = {sw: aggregate(runs[runs["sweep"] == sw], keys, metrics, over=over) for sw in sweeps}
    frame = None
    for sw, a in aggs.items():
        a = a.copy()
        for k in keys:
            a[k] = a[k].map(_norm)
        a = a.rename(columns={c: f"{sw}:{c}" for c in a.columns if c not in keys})
        frame = a if frame is None else frame.merge(a, how="outer", on=keys)
    frame = sort_groups(frame, keys)

    def col(m: str) -> str:
        return "sr" if m == "sr" else f"{METRICS[m].column}_mean"

    first = sweeps[0]
    for sw in sweeps[1:]:
        for m in metrics:
            frame[f"{sw}-{first}:{col(m)}"] = frame[f"{sw}:{col(m)}"] - frame[f"{first}:{col(m)}"]
    def unit(m: str) -> tuple[str, str]:  # header without the direction arrow
        md = METRICS[m]
        return md.label.rstrip(" ↑↓"), md.latex.split(" $\\")[0]

    columns = [KEY_LABELS.get(k, (k, latex_escape(k))) for k in keys]
    for sw in sweeps:
        columns += [(f"{tag[sw]}: {unit(m)[0]}", f"{tag[sw]}: {unit(m)[1]}") for m in metrics]
        columns.append((f"{tag[sw]}: n", f"{tag[sw]}: $n$"))
    for sw in sweeps[1:]:
        columns += [(f"{tag[sw]}−{tag[first]}: {unit(m)[0]}", f"{tag[sw]}$-${tag[first]}: {unit(m)[1]}")
                    for m in metrics]
    rows = []
    for _, r in frame.iterrows():
        row = [Cell(DASH if r[k] is None else CONTROLLER_NAMES.get(str(r[k]), str(r[k])) if k == "controller"
                    else str(r[k])) for k in keys]
        label = " / ".join(c.text for c in row)
        for sw in sweeps:
            n_runs = r.get(f"{sw}:n_runs")
            present = n_runs is not None and np.isfinite(_num(n_runs))
            for m in metrics:
                md = METRICS[m]
                if not present:
                    row.append(Cell(DASH))
                elif m == "sr":
                    row.append(Cell(_cell(_num(r[f"{sw}:sr"]), None, md)))
                else:
                    row.append(Cell(_cell(_num(r[f"{sw}:{md.column}_mean"]), _num(r[f"{sw}:{md.column}_std"]), md)))
            if present:
                row.append(Cell(f"{int(r[f'{sw}:n_success'])}/{int(n_runs)}"))
                if int(n_runs) > 0 and int(r[f"{sw}:n_success"]) == 0:
                    warnings.append(f"every run of {label} in {tag[sw]} = {sw} "
                                    f"{_no_success(r, prefix=f'{sw}:')}")
            else:
                row.append(Cell("0"))
        for sw in sweeps[1:]:
            for m in metrics:
                d = _num(r[f"{sw}-{first}:{col(m)}"])
                row.append(Cell(DASH if not np.isfinite(d) else ("+" if d >= 0 else "−") + METRICS[m].fmt.format(abs(d))))
        rows.append(row)
    for sw in sweeps:
        diffs = sorted({d for v in runs.loc[runs["sweep"] == sw, "paper_diff"].fillna("") if "paper_diff" in runs
                        for d in str(v).split("; ") if d}) if "paper_diff" in runs else []
        src = runs.loc[runs["sweep"] == sw, "sweep_dir"].iloc[0]
        notes.append(f"{tag[sw]} = {sw} ({src}): " + ("the paper's setup" if not diffs else
                                                      "setup differs from the paper's: " + "; ".join(diffs)))
    notes.append(OVER_NOTES[over])
    notes.append(f"difference columns: mean of the later sweep minus mean of {tag[first]} (SR in percentage points); "
                 "— where either side has no value. No bold: the sweeps are compared, not ranked.")
    notes += [UNIT_NOTES[m] for m in metrics if m in UNIT_NOTES]
    return TableData("sweeps", "Sweeps side by side: " + " | ".join(sweeps), columns, rows, len(keys), frame,
                     notes, warnings, differences)
