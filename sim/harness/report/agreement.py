"""Agreement of a study's tables with the paper's: every cell, every bold cell, every claim.

Input: the report's ``baseline.csv`` / ``ablation.csv`` (one row per scenario and
controller, or per scenario and C_pred x C_loc) and the paper's tables
(:mod:`sim.harness.reference`). Output, for each cell of the paper's two tables: ours,
paper, difference and whether it is within the tolerance that issue 29 set before the
re-run (:data:`TOLERANCE`); for each bold cell, whether our best row is the paper's; for
each claim of the paper's text, held / not held with the numbers it rests on.

The rules are fixed here, in code, so they are written before any table is read:

- SR within +-15 points; TD within +-20 % of the paper's; AV within +-0.08 m/s; CR within
  a factor 1.5 (either way). SF, APR, BS and LL have no tolerance: the difference and the
  ratio are shown, "within" is empty.
- A bold cell holds when a row we measure best in that scenario (lowest TD, CR, SF, BS,
  LL; highest AV, SR) is one the paper set bold. A cell of ours with no value (no
  successful run) loses to every row that has one.
- Each text claim is a predicate over the two tables (:func:`claims`).

``python -m sim.harness.report.agreement REPORT_DIR [--ablation REPORT_DIR]`` writes
``agreement.md`` and ``agreement.csv`` into the first folder.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from sim.harness import reference

# paper column -> (our column, label, unit)
METRICS = {
    "td_mean": ("td_s_mean", "TD", "s"),
    "av_mean": ("av_mps_mean", "AV", "m/s"),
    "cr_mean": ("cr_pct_mean", "CR", "%"),
    "sf_mean": ("sf_mean", "SF", ""),
    "sr": ("sr", "SR", "%"),
    "apr_mean": ("apr_pct_mean", "APR", "%"),
    "brier_mean": ("brier_mean", "BS", ""),
    "ll_mean": ("log_loss_mean", "LL", ""),
}
HIGHER_IS_BETTER = {"av_mean", "sr"}


def _within_abs(bound):
    return lambda ours, paper: abs(ours - paper) <= bound


def _within_rel(frac):
    return lambda ours, paper: abs(ours - paper) <= frac * abs(paper)


def _within_factor(f):
    return lambda ours, paper: (paper == 0 and ours == 0) or (ours > 0 and paper > 0 and max(ours / paper, paper / ours) <= f)


# the tolerances of issue 29 §6 (written before the re-run)
TOLERANCE = {
    "sr": ("±15 points", _within_abs(15.0)),
    "td_mean": ("±20 %", _within_rel(0.20)),
    "av_mean": ("±0.08 m/s", _within_abs(0.08)),
    "cr_mean": ("factor 1.5", _within_factor(1.5)),
}

# The paper's bold cells (tex tab:experiment_metrics and the ablation table): the rows
# set bold per (table, scenario, metric); several where the paper bolds a tie. Baseline
# rows are controllers, ablation rows "pred/loc". A bold cell holds when our best row is
# one of them.
BOLD = {
    ("baseline", "c3p3"): {"td_mean": {"dra"}, "av_mean": {"dra"}, "cr_mean": {"dra"}, "sf_mean": {"dra"},
                           "sr": {"ducct"}},
    ("baseline", "c6p6"): {"td_mean": {"ducct"}, "av_mean": {"ducct"}, "cr_mean": {"dra"}, "sf_mean": {"dra"},
                           "sr": {"ducct"}},
    ("baseline", "c9p9"): {"td_mean": {"ducct"}, "av_mean": {"ducct"}, "cr_mean": {"ducct"}, "sf_mean": {"ducct"},
                           "sr": {"ducct"}},
    ("ablation", "c3p3"): {"td_mean": {"over/over"}, "av_mean": {"over/over"}, "cr_mean": {"under/under"},
                           "sf_mean": {"under/under"}, "sr": {"over/over"}, "brier_mean": {"under/under"},
                           "ll_mean": {"under/under"}},
    ("ablation", "c6p6"): {"td_mean": {"over/under"}, "av_mean": {"under/under"}, "cr_mean": {"under/over"},
                           "sf_mean": {"over/over"}, "sr": {"over/over"}, "brier_mean": {"under/over"},
                           "ll_mean": {"under/over"}},
    ("ablation", "c9p9"): {"td_mean": {"over/under"}, "av_mean": {"over/over", "over/under", "under/under"},
                           "cr_mean": {"under/over"}, "sf_mean": {"over/over"}, "sr": {"under/over"},
                           "brier_mean": {"under/over"}, "ll_mean": {"under/over"}},
}


def paper_tables() -> dict[str, pd.DataFrame]:
    """The paper's two tables with one row key: ``row`` = controller or "pred/loc"."""
    base = reference.baseline().rename(columns={"controller": "row"})
    abl = reference.ablation()
    abl = abl.assign(row=abl["pred"] + "/" + abl["loc"]).drop(columns=["pred", "loc"])
    return {"baseline": base, "ablation": abl}


def our_table(frame: pd.DataFrame, kind: str) -> pd.DataFrame:
    """A report CSV (baseline.csv or ablation.csv) in the paper's column names, row key ``row``."""
    out = frame.copy()
    if kind == "baseline":
        out["row"] = out["controller"]
    else:
        out["row"] = out["pred_setup"] + "/" + out["loc_setup"]
    cols = {ours: paper for paper, (ours, _, _) in METRICS.items() if ours in out}
    return out.rename(columns=cols)[["scenario", "row", *cols.values()]]


def _value(frame: pd.DataFrame, scenario: str, row: str, col: str) -> float:
    hit = frame[(frame["scenario"] == scenario) & (frame["row"] == row)]
    if hit.empty or col not in hit:
        return math.nan
    v = hit[col].iloc[0]
    return float(v) if pd.notna(v) else math.nan


def cell_table(ours: dict[str, pd.DataFrame], paper: dict[str, pd.DataFrame] | None = None) -> pd.DataFrame:
    """One row per cell of the paper's tables present in ``ours``: ours, paper, diff, ratio, within."""
    paper = paper_tables() if paper is None else paper
    rows = []
    for kind, ref in paper.items():
        if kind not in ours:
            continue
        for _, r in ref.iterrows():
            for col, (_, label, unit) in METRICS.items():
                if col not in ref:
                    continue
                p, o = float(r[col]), _value(ours[kind], r["scenario"], r["row"], col)
                tol = TOLERANCE.get(col)
                within = None if tol is None or math.isnan(o) else bool(tol[1](o, p))
                rows.append({"table": kind, "scenario": r["scenario"], "row": r["row"], "metric": label,
                             "unit": unit, "ours": o, "paper": p, "diff": o - p,
                             "ratio": o / p if p else math.nan, "tolerance": tol[0] if tol else "",
                             "within": within})
    return pd.DataFrame(rows)


def best_rows(frame: pd.DataFrame, scenario: str, col: str) -> list[str]:
    """The rows with the best value of ``col`` in ``scenario`` (several on a tie; none if no row has one)."""
    sub = frame[(frame["scenario"] == scenario)].dropna(subset=[col]) if col in frame else frame.iloc[:0]
    if sub.empty:
        return []
    best = sub[col].max() if col in HIGHER_IS_BETTER else sub[col].min()
    return sorted(map(str, sub.loc[sub[col] == best, "row"]))


def bold_table(ours: dict[str, pd.DataFrame]) -> pd.DataFrame:
    rows = []
    for (kind, scenario), cells in BOLD.items():
        if kind not in ours:
            continue
        for col, bold in cells.items():
            mine = best_rows(ours[kind], scenario, col)
            rows.append({"table": kind, "scenario": scenario, "metric": METRICS[col][1],
                         "paper_bold": ", ".join(sorted(bold)), "our_best": ", ".join(mine) or "—",
                         "held": bool(bold.intersection(mine))})
    return pd.DataFrame(rows)


@dataclass
class Claim:
    text: str
    held: bool | None  # None: a table it needs is missing or a value is NaN
    evidence: str


def _fmt(v: float) -> str:
    return "—" if math.isnan(v) else f"{v:.4g}"


def claims(ours: dict[str, pd.DataFrame]) -> list[Claim]:
    """The paper's text claims (Sec. V-C and the ablation's three findings) as predicates."""
    out: list[Claim] = []

    def add(text, needs, test, evidence):
        vals = [v for v in needs]
        if any(math.isnan(v) for v in vals):
            out.append(Claim(text, None, evidence + " (a value is missing)"))
        else:
            out.append(Claim(text, bool(test()), evidence))

    if "baseline" in ours:
        b = ours["baseline"]

        def v(s, r, c):
            return _value(b, s, r, c)

        td = {r: v("c3p3", r, "td_mean") for r in ("vanilla", "dra", "ducct")}
        av = {r: v("c3p3", r, "av_mean") for r in ("vanilla", "dra", "ducct")}
        sr3 = {r: v("c3p3", r, "sr") for r in ("vanilla", "dra", "ducct")}
        add("c3p3: DRA navigates aggressively (lowest TD and highest AV)", [*td.values(), *av.values()],
            lambda: min(td, key=td.get) == "dra" and max(av, key=av.get) == "dra",
            f"TD {', '.join(f'{k} {_fmt(x)}' for k, x in td.items())}; AV {', '.join(f'{k} {_fmt(x)}' for k, x in av.items())}")
        add("c3p3: DRA records the lowest SR", list(sr3.values()), lambda: min(sr3, key=sr3.get) == "dra",
            "SR " + ", ".join(f"{k} {_fmt(x)}" for k, x in sr3.items()))
        for s in ("c6p6", "c9p9"):
            sr = {r: v(s, r, "sr") for r in ("vanilla", "dra", "ducct")}
            sf = {r: v(s, r, "sf_mean") for r in ("vanilla", "dra", "ducct")}
            add(f"{s}: Vanilla degrades in SR and social compliance (lowest SR, highest SF)",
                [*sr.values(), *sf.values()],
                lambda sr=sr, sf=sf: min(sr, key=sr.get) == "vanilla" and max(sf, key=sf.get) == "vanilla",
                f"SR {', '.join(f'{k} {_fmt(x)}' for k, x in sr.items())}; SF {', '.join(f'{k} {_fmt(x)}' for k, x in sf.items())}")
        srs = {s: {r: v(s, r, "sr") for r in ("vanilla", "dra", "ducct")} for s in ("c3p3", "c6p6", "c9p9")}
        add("DUCCT achieves the highest SR in every scenario", [x for d in srs.values() for x in d.values()],
            lambda: all(d["ducct"] >= max(d.values()) for d in srs.values()),
            "; ".join(f"{s}: " + ", ".join(f"{k} {_fmt(x)}" for k, x in d.items()) for s, d in srs.items()))
        gap = v("c9p9", "ducct", "sr") - v("c9p9", "dra", "sr")
        add("c9p9: DUCCT outperforms DRA by nearly 28 SR points (held: a gap of at least 14, half of it)", [gap],
            lambda: gap >= 14.0, f"DUCCT − DRA = {_fmt(gap)} points (paper 27.6)")
        c9 = {c: {r: v("c9p9", r, c) for r in ("vanilla", "dra", "ducct")} for c in ("td_mean", "av_mean", "sf_mean")}
        add("c9p9: no freezing — DUCCT has the lowest TD, highest AV and lowest SF",
            [x for d in c9.values() for x in d.values()],
            lambda: (min(c9["td_mean"], key=c9["td_mean"].get) == "ducct"
                     and max(c9["av_mean"], key=c9["av_mean"].get) == "ducct"
                     and min(c9["sf_mean"], key=c9["sf_mean"].get) == "ducct"),
            "; ".join(f"{METRICS[c][1]} " + ", ".join(f"{k} {_fmt(x)}" for k, x in d.items()) for c, d in c9.items()))
    if "ablation" in ours:
        a = ours["ablation"]

        def w(s, r, c):
            return _value(a, s, r, c)

        ll_over = [w("c9p9", f"over/{loc}", "ll_mean") for loc in ("over", "under")]
        ll_under = [w("c9p9", f"under/{loc}", "ll_mean") for loc in ("over", "under")]
        add("Overconfidence: in c9p9 over-confident prediction has a higher LL than under-confident (each C_loc)",
            ll_over + ll_under, lambda: all(o > u for o, u in zip(ll_over, ll_under)),
            f"LL over-pred {', '.join(map(_fmt, ll_over))} vs under-pred {', '.join(map(_fmt, ll_under))} (loc over, under)")
        apr_over = [w(s, f"over/{loc}", "apr_mean") for s in ("c3p3", "c6p6", "c9p9") for loc in ("over", "under")]
        add("Overconfidence: APR < 0.1 % with over-confident prediction (every scenario and C_loc)", apr_over,
            lambda: all(x < 0.1 for x in apr_over), "APR [%] " + ", ".join(map(_fmt, apr_over)))
        for s in ("c3p3", "c6p6", "c9p9"):
            rows = ("over/over", "over/under", "under/over", "under/under")
            td = {r: w(s, r, "td_mean") for r in rows}
            av = {r: w(s, r, "av_mean") for r in rows}
            add(f"Freezing: {s} under-pred/over-loc has the highest TD and lowest AV of the four setups",
                [*td.values(), *av.values()],
                lambda td=td, av=av: max(td, key=td.get) == "under/over" and min(av, key=av.get) == "under/over",
                f"TD {', '.join(f'{k} {_fmt(x)}' for k, x in td.items())}; AV {', '.join(f'{k} {_fmt(x)}' for k, x in av.items())}")
        sr_uo = [w(s, "under/over", "sr") for s in ("c3p3", "c6p6", "c9p9")]
        add("Freezing: under-pred/over-loc keeps SR ≥ 80 % in every scenario (paper 95–99 %, held within 15 points)",
            sr_uo, lambda: min(sr_uo) >= 80.0, "SR " + ", ".join(map(_fmt, sr_uo)))
        uo = {c: w("c9p9", "under/over", c) for c in ("sr", "av_mean", "apr_mean")}
        uu = {c: w("c9p9", "under/under", c) for c in ("sr", "av_mean", "apr_mean")}
        add("Dilution: in c9p9 under/under has a lower SR, a higher AV and a lower APR than under/over",
            [*uo.values(), *uu.values()],
            lambda: uu["sr"] < uo["sr"] and uu["av_mean"] > uo["av_mean"] and uu["apr_mean"] < uo["apr_mean"],
            f"under/over SR {_fmt(uo['sr'])}, AV {_fmt(uo['av_mean'])}, APR {_fmt(uo['apr_mean'])}; "
            f"under/under SR {_fmt(uu['sr'])}, AV {_fmt(uu['av_mean'])}, APR {_fmt(uu['apr_mean'])}")
    return out


def _cell(v) -> str:
    if isinstance(v, float):
        return _fmt(v)
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    return str(v)


def frame_markdown(frame: pd.DataFrame, cell=None) -> str:
    """A DataFrame as a markdown table (no tabulate needed); ``cell`` formats each value
    (default: floats to 3 significant digits, None as a dash, booleans as yes / **no**)."""
    cell = cell or _cell
    head = "| " + " | ".join(map(str, frame.columns)) + " |\n|" + "---|" * len(frame.columns) + "\n"
    return head + "".join("| " + " | ".join(cell(v) for v in r) + " |\n" for r in frame.itertuples(index=False))


_md = frame_markdown


def render(ours: dict[str, pd.DataFrame]) -> tuple[str, pd.DataFrame]:
    """agreement.md's text and the cell table."""
    cells = cell_table(ours)
    bold = bold_table(ours)
    cl = claims(ours)
    judged = cells.dropna(subset=["within"]) if not cells.empty else cells
    n_in = int(judged["within"].astype(bool).sum()) if not judged.empty else 0
    lines = ["# Agreement with the paper's tables", "",
             f"Cells within tolerance: **{n_in} of {len(judged)}** (SR ±15 points, TD ±20 %, AV ±0.08 m/s, "
             "CR within a factor 1.5; SF, APR, BS, LL are shown without a tolerance). "
             f"Bold cells held: **{int(bold['held'].sum()) if not bold.empty else 0} of {len(bold)}**. "
             f"Claims held: **{sum(c.held is True for c in cl)} of {len(cl)}**.", "",
             "## Cells", "", _md(cells.drop(columns=["ratio"])) if not cells.empty else "(no table)", "",
             "## Bold cells", "", _md(bold) if not bold.empty else "(no table)", "",
             "## Claims of the paper's text", "",
             "| claim | held | numbers |", "|---|---|---|",
             *(f"| {c.text} | {'—' if c.held is None else 'held' if c.held else '**not held**'} | {c.evidence} |"
               for c in cl), ""]
    return "\n".join(lines), cells


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.harness.report.agreement", description=__doc__.split("\n")[0])
    ap.add_argument("report", type=Path, help="a ducct-report output folder with baseline.csv and/or ablation.csv")
    ap.add_argument("--ablation", type=Path, help="another report folder to take ablation.csv from")
    args = ap.parse_args(argv)
    ours: dict[str, pd.DataFrame] = {}
    try:
        for kind, folder in (("baseline", args.report), ("ablation", args.ablation or args.report)):
            f = folder / f"{kind}.csv"
            if f.exists():
                ours[kind] = our_table(pd.read_csv(f), kind)
    except (KeyError, ValueError, pd.errors.ParserError) as e:
        print(f"agreement: error: unreadable table: {e}", file=sys.stderr)
        return 2
    if not ours:
        print(f"agreement: error: no baseline.csv or ablation.csv in {args.report}", file=sys.stderr)
        return 2
    text, cells = render(ours)
    (args.report / "agreement.md").write_text(text)
    cells.to_csv(args.report / "agreement.csv", index=False)
    print(text.split("\n")[2])
    print(f"wrote {args.report / 'agreement.md'} and agreement.csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
