"""Aggregation and the tables on hand-written episode.json fixtures (hand-computed
means, stds with ddof = 1, SR over success + timeout, crashed runs excluded), and bolding."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from report_fakes import episode, failed_episode, make_run, table_cell as _cell

from sim.harness import reference
from sim.harness.report.aggregate import DDOF, aggregate, best_rows
from sim.harness.report.collect import collect_runs
from sim.harness.report.tables import DASH, ablation_table, baseline_table, latex_escape


@pytest.fixture
def sweep(tmp_path):
    """c3p3: DRA 3 successes (TD 40, 44, 48; AV .8 .9 1.0) + 1 timeout (TD 150) + 1
    crashed; DUCCT 2 successes (TD 42, 43) + 2 timeouts; c6p6: DRA 1 success, DUCCT
    only timeouts. One incomplete (no episode.json)."""
    root = tmp_path / "multirun"
    n = 0

    def add(ctl, sc, ep):
        nonlocal n
        make_run(root, n, ctl, sc, seed=n, ep=ep)
        n += 1

    for td, av, cr, sf in ((40, 0.8, 1.0, 10.0), (44, 0.9, 2.0, 20.0), (48, 1.0, 6.0, 60.0)):
        add("dra", "c3p3", episode("success", td=td, av=av, cr=cr, sf=sf))
    add("dra", "c3p3", episode("timeout", td=150, av=0.1, cr=50.0, sf=999.0))
    add("dra", "c3p3", failed_episode())
    add("ducct", "c3p3", episode("success", td=42, av=0.85, cr=0.5, sf=5.0, apr=0.2, brier=0.01, ll=0.1))
    add("ducct", "c3p3", episode("success", td=43, av=0.95, cr=1.5, sf=15.0, apr=0.4, brier=0.03, ll=0.3))
    add("ducct", "c3p3", episode("timeout", td=150))
    add("ducct", "c3p3", episode("timeout", td=150))
    add("dra", "c6p6", episode("success", td=50, av=0.7, cr=3.0, sf=100.0))
    add("ducct", "c6p6", episode("timeout", td=150))
    add("ducct", "c6p6", None)  # incomplete
    return root


def test_collect_statuses(sweep):
    col = collect_runs([sweep])
    c = col.counts()
    assert c == {"found": 12, "used": 10, "success": 6, "timeout": 4, "failed": 1, "incomplete": 1, "corrupt": 0,
                 "unreadable_files": 0, "aborted": 0, "false_arrival": 0}
    s = col.summary
    assert set(s["controller"]) == {"dra", "ducct"}
    assert s.loc[s["status"] == "failed", "error"].iloc[0] == "RuntimeError: boom"
    assert (s["loc_setup"] == "standard").all() and (s["pred_setup"] == "standard").all()


def test_aggregate_hand_computed(sweep):
    runs = collect_runs([sweep]).summary
    agg = aggregate(runs, ["scenario", "controller"]).set_index(["scenario", "controller"])
    dra = agg.loc[("c3p3", "dra")]
    assert DDOF == 1
    assert dra["n_runs"] == 4 and dra["n_success"] == 3 and dra["n_failed"] == 1
    assert dra["sr"] == pytest.approx(75.0)  # 3 of 4 non-failed; the crashed run counts nowhere
    assert dra["td_s_mean"] == pytest.approx(44.0)  # the timeout's 150 s is not averaged
    assert dra["td_s_std"] == pytest.approx(4.0)  # sqrt(((-4)^2 + 0 + 4^2) / (3 - 1))
    assert dra["av_mps_mean"] == pytest.approx(0.9)
    assert dra["av_mps_std"] == pytest.approx(0.1)
    assert dra["cr_pct_mean"] == pytest.approx(3.0)
    assert dra["cr_pct_std"] == pytest.approx(math.sqrt((4 + 1 + 9) / 2))
    assert dra["sf_mean"] == pytest.approx(30.0)
    assert dra["sf_std"] == pytest.approx(math.sqrt((400 + 100 + 900) / 2))
    duc = agg.loc[("c3p3", "ducct")]
    assert duc["sr"] == pytest.approx(50.0)
    assert duc["td_s_mean"] == pytest.approx(42.5)
    assert duc["td_s_std"] == pytest.approx(math.sqrt(0.5))
    assert duc["apr_pct_mean"] == pytest.approx(0.3)
    assert duc["brier_mean"] == pytest.approx(0.02)
    assert duc["log_loss_mean"] == pytest.approx(0.2)
    one = agg.loc[("c6p6", "dra")]
    assert one["sr"] == 100.0 and one["td_s_mean"] == 50.0 and np.isnan(one["td_s_std"])  # ddof=1, n=1
    none = agg.loc[("c6p6", "ducct")]
    assert none["n_runs"] == 1 and none["sr"] == 0.0 and np.isnan(none["td_s_mean"])


def test_aggregate_pure_on_a_frame():
    runs = pd.DataFrame({"status": ["success", "success", "timeout", "failed", "incomplete", "corrupt"],
                         "g": ["a"] * 6, "td_s": [1.0, 3.0, 100.0, np.nan, np.nan, np.nan]})
    agg = aggregate(runs, ["g"], metrics=("td", "sr"))
    assert agg.loc[0, "n_runs"] == 3 and agg.loc[0, "sr"] == pytest.approx(200 / 3)
    assert agg.loc[0, "td_s_mean"] == 2.0 and agg.loc[0, "td_s_std"] == pytest.approx(math.sqrt(2))


def test_aborted_runs_count_in_sr_but_not_in_the_means():
    # success, success, aborted (Nav2 abort), failed (crash): SR = 2 / 3, TD mean over the successes
    runs = pd.DataFrame({"status": ["success", "success", "aborted", "failed"], "g": ["a"] * 4,
                         "td_s": [1.0, 3.0, 7.0, np.nan]})
    agg = aggregate(runs, ["g"], metrics=("td", "sr"))
    assert agg.loc[0, "n_runs"] == 3 and agg.loc[0, "sr"] == pytest.approx(200 / 3)
    assert agg.loc[0, "td_s_mean"] == 2.0 and agg.loc[0, "n_failed"] == 1


def test_best_rows_direction_ties_nan():
    v = pd.Series([3.0, 1.0, np.nan, 1.0])
    assert best_rows(v, -1).tolist() == [False, True, False, True]
    assert best_rows(v, +1).tolist() == [True, False, False, False]
    assert not best_rows(v, 0).any()
    assert not best_rows(pd.Series([np.nan, np.nan]), -1).any()



def test_baseline_table_bold_and_paper(sweep):
    runs = collect_runs([sweep]).summary
    t = baseline_table(runs, reference.baseline())
    assert t is not None and t.n_keys == 2
    # c3p3: DRA TD 44.00 vs DUCCT 42.50 -> DUCCT bold (lower); AV .90 vs .90 -> tie, both bold
    assert _cell(t, ["c3p3", "DUCCT-MPPI"], "TD [s] ↓").bold
    assert not _cell(t, ["c3p3", "DRA-MPPI"], "TD [s] ↓").bold
    assert _cell(t, ["c3p3", "DRA-MPPI"], "TD [s] ↓").text == "44.00 (4.00)"
    assert _cell(t, ["c3p3", "DRA-MPPI"], "AV [m/s] ↑").bold and _cell(t, ["c3p3", "DUCCT-MPPI"], "AV [m/s] ↑").bold
    # SR: DRA 75 > DUCCT 50; CR: DUCCT 1.0 < DRA 3.0; SF: DUCCT 10 < DRA 30
    assert _cell(t, ["c3p3", "DRA-MPPI"], "SR [%] ↑").bold and not _cell(t, ["c3p3", "DUCCT-MPPI"], "SR [%] ↑").bold
    assert _cell(t, ["c3p3", "DUCCT-MPPI"], "CR [%] ↓").bold
    # best is per scenario: c6p6 has DRA alone with a value -> bold; DUCCT has no success
    assert _cell(t, ["c6p6", "DRA-MPPI"], "TD [s] ↓").bold
    assert _cell(t, ["c6p6", "DUCCT-MPPI"], "TD [s] ↓").text == DASH
    assert _cell(t, ["c6p6", "DRA-MPPI"], "TD [s] ↓").text == "50.00 (—)"
    # the paper's value beside each measured one
    assert _cell(t, ["c3p3", "DRA-MPPI"], "paper", 0).text == "43.62 (14.66)"
    assert _cell(t, ["c3p3", "DUCCT-MPPI"], "paper", 4).text == "97.17"  # SR's paper column
    assert _cell(t, ["c3p3", "DRA-MPPI"], "n").text == "3/4 (+1 failed)"
    md = t.to_markdown()
    assert "| c3p3 | DRA-MPPI | 44.00 (4.00) | **0.90 (0.10)** |" in md  # the paper's columns, in its order
    assert "| c3p3 | DRA-MPPI | 43.62 (14.66) | 0.88 (0.12) |" in t.companion.to_markdown()
    assert "**42.50 (0.71)**" in md
    tex = t.to_latex()
    assert "\\toprule" in tex and "\\bottomrule" in tex and "\\multirow{2}{*}{c3p3}" in tex
    assert "\\textbf{42.50 (0.71)}" in tex and "\\textbf{44.00" not in tex


def test_baseline_without_paper_and_missing_groups(sweep):
    runs = collect_runs([sweep]).summary
    t = baseline_table(runs, reference.baseline(), paper=False)
    assert "paper" not in [c[0] for c in t.columns]
    assert baseline_table(runs.drop(columns=["scenario"]), reference.baseline()) is None
    assert ablation_table(runs, reference.ablation()) is None  # only standard calibration


def test_ablation_table(tmp_path):
    root = tmp_path / "abl"
    n = 0
    tds = {("over", "over"): (40, 44), ("over", "under"): (44, 46), ("under", "over"): (60, 62),
           ("under", "under"): (41, 41)}
    for (pred, loc), vals in tds.items():
        for td in vals:
            make_run(root, n, "ducct", "c9p9", seed=n, pred=pred, loc=loc,
                     ep=episode(td=td, brier=0.05 if pred == "over" else 0.03, ll=1.0 if pred == "over" else 0.1))
            n += 1
    runs = collect_runs([root]).summary
    t = ablation_table(runs, reference.ablation())
    assert t is not None and [c[0] for c in t.columns[:3]] == ["Scenario", "C_pred", "C_loc"]
    assert _cell(t, ["c9p9", "under", "under"], "TD [s] ↓").bold
    assert _cell(t, ["c9p9", "under", "under"], "TD [s] ↓").text == "41.00 (0.00)"
    assert not _cell(t, ["c9p9", "over", "over"], "TD [s] ↓").bold
    assert _cell(t, ["c9p9", "under", "over"], "BS [1] ↓").bold and _cell(t, ["c9p9", "under", "under"], "BS [1] ↓").bold
    assert not _cell(t, ["c9p9", "over", "over"], "APR [%]").bold  # APR is not ranked
    # paper values of the ablation (DUCCT) table
    assert _cell(t, ["c9p9", "under", "over"], "paper", 0).text == "56.93 (8.17)"
    assert _cell(t, ["c9p9", "over", "under"], "paper", 4).text == "47.25"
    tex = t.to_latex()
    assert "\\cmidrule(lr){2-" in tex and "$C_{\\text{pred}}$" in tex


def test_latex_escape():
    assert latex_escape("a_b 5% & #") == r"a\_b 5\% \& \#"
    assert latex_escape("—† −1.5") == r"---\textsuperscript{\dag} $-$1.5"
    assert latex_escape("—") == "---"
