"""The agreement table: the paper's own numbers agree with the paper in every cell, bold
cell and claim; a perturbed table fails exactly where it was perturbed."""

import math

import pandas as pd
import pytest

from sim.harness import reference
from sim.harness.report import agreement as ag


def paper_as_ours() -> dict[str, pd.DataFrame]:
    """The paper's tables written in the report's column names (what ducct-report writes)."""
    names = {paper: ours for paper, (ours, _, _) in ag.METRICS.items()}
    base = reference.baseline().rename(columns=names)
    abl = reference.ablation().rename(columns={**names, "pred": "pred_setup", "loc": "loc_setup"})
    return {"baseline": ag.our_table(base, "baseline"), "ablation": ag.our_table(abl, "ablation")}


def test_the_paper_agrees_with_itself():
    ours = paper_as_ours()
    cells = ag.cell_table(ours)
    assert len(cells) == 9 * 5 + 12 * 8  # every cell of both tables
    judged = cells.dropna(subset=["within"])
    assert len(judged) == (9 + 12) * 4 and judged["within"].all()
    assert (cells["diff"] == 0).all()
    assert ag.bold_table(ours)["held"].all()
    claims = ag.claims(ours)
    assert len(claims) == 14 and all(c.held is True for c in claims), [c.text for c in claims if not c.held]


def test_tolerances_at_their_edges():
    sr, td, av, cr = (ag.TOLERANCE[k][1] for k in ("sr", "td_mean", "av_mean", "cr_mean"))
    assert sr(75.0, 90.0) and not sr(74.9, 90.0)
    assert td(60.0, 50.0) and not td(60.1, 50.0) and td(40.0, 50.0) and not td(39.9, 50.0)
    assert av(0.68, 0.76) and not av(0.67, 0.76)
    assert cr(3.0, 2.0) and cr(2.0, 3.0) and not cr(3.1, 2.0) and not cr(0.0, 2.0)


def test_a_perturbed_table_fails_where_it_was_changed():
    ours = paper_as_ours()
    b = ours["baseline"]
    b.loc[(b["scenario"] == "c9p9") & (b["row"] == "ducct"), "sr"] = 50.0  # below DRA's 50.38
    b.loc[(b["scenario"] == "c3p3") & (b["row"] == "vanilla"), "td_mean"] = math.nan  # no successful run
    cells = ag.cell_table(ours).set_index(["table", "scenario", "row", "metric"])
    assert not cells.loc[("baseline", "c9p9", "ducct", "SR"), "within"]
    assert cells.loc[("baseline", "c3p3", "vanilla", "TD"), "within"] is None
    assert cells["within"].dropna().sum() == (9 + 12) * 4 - 2
    bold = ag.bold_table(ours).set_index(["table", "scenario", "metric"])
    assert not bold.loc[("baseline", "c9p9", "SR"), "held"]
    assert bold.loc[("baseline", "c9p9", "SR"), "our_best"] == "dra"
    held = {c.text: c.held for c in ag.claims(ours)}
    assert held["DUCCT achieves the highest SR in every scenario"] is False
    assert held["c9p9: DUCCT outperforms DRA by nearly 28 SR points (held: a gap of at least 14, half of it)"] is False
    assert held["c3p3: DRA navigates aggressively (lowest TD and highest AV)"] is None  # a value is missing
    assert sum(v is True for v in held.values()) == 11


def test_cli_writes_both_files_and_refuses_a_folder_without_tables(tmp_path, capsys):
    names = {paper: o for paper, (o, _, _) in ag.METRICS.items()}
    reference.baseline().rename(columns=names).to_csv(tmp_path / "baseline.csv", index=False)
    assert ag.main([str(tmp_path)]) == 0
    text = (tmp_path / "agreement.md").read_text()
    assert "Cells within tolerance: **36 of 36**" in text and "Claims held: **7 of 7**" in text
    assert len(pd.read_csv(tmp_path / "agreement.csv")) == 45
    empty = tmp_path / "empty"
    empty.mkdir()
    assert ag.main([str(empty)]) == 2
    assert "no baseline.csv or ablation.csv" in capsys.readouterr().err
