"""Issue 31 §2: small numbers keep their size (APR 0.0017, not 0.00), and a boxplot cell
without a successful run says so on the figure instead of being left blank."""

from __future__ import annotations

import matplotlib.axes
import pandas as pd
import pytest
from report_fakes import episode, make_run, table_cell

from sim.harness import reference
from sim.harness.report import figures
from sim.harness.report.aggregate import Sig
from sim.harness.report.collect import collect_runs
from sim.harness.report.tables import ablation_table


@pytest.mark.parametrize("x,want", [(0.0017, "0.0017"), (0.05, "0.050"), (0.12, "0.12"), (42.126, "42.13"),
                                    (0.0, "0.00"), (-0.0004, "-0.00040"), (3.6e-9, "0.0000000036")])
def test_sig_keeps_two_significant_digits_below_the_decimals(x, want):
    assert Sig(2).format(x) == want


def test_ablation_apr_of_an_over_confident_row_is_not_zero(tmp_path):
    root = tmp_path / "abl"
    make_run(root, 0, "ducct", "c9p9", 0, pred="over", ep=episode(apr=0.0017))
    make_run(root, 1, "ducct", "c9p9", 1, pred="over", ep=episode(apr=0.0019))
    t = ablation_table(collect_runs([root]).summary, reference.ablation())
    assert table_cell(t, ["c9p9", "over", "standard"], "APR [%]").text == "0.0018 (0.00014)"  # mean, std ddof=1
    # DUCCT alone (the paper's ablation): the paper's 11 columns, then n
    assert [c[0] for c in t.columns] == ["Scenario", "C_pred", "C_loc", "TD [s] ↓", "AV [m/s] ↑", "CR [%] ↓",
                                         "SF [per-sample sum] ↓", "SR [%] ↑", "APR [%]", "BS [1] ↓", "LL [nats] ↓",
                                         "n"]


def test_a_boxplot_cell_without_a_success_is_written_on_the_panel(tmp_path, monkeypatch):
    texts: list[str] = []
    orig = matplotlib.axes.Axes.text

    def spy(self, x, y, s, *a, **k):
        texts.append(str(s))
        return orig(self, x, y, s, *a, **k)

    monkeypatch.setattr(matplotlib.axes.Axes, "text", spy)
    runs = pd.DataFrame({"scenario": ["c3p3"] * 4, "controller": ["ducct", "ducct", "vanilla", "vanilla"],
                         "status": ["success", "success", "timeout", "timeout"],
                         "td_s": [40.0, 41.0, 150.0, 150.0], "av_mps": [0.9, 0.8, 0.2, 0.2],
                         "cr_pct": [0.0, 1.0, 2.0, 3.0], "sf": [10.0, 12.0, 30.0, 31.0]})
    out = figures.baseline_boxplots(runs, tmp_path / "box.png", expected=runs)
    assert out is not None and out.exists()
    assert texts.count("no successful run (2/2 timeout)") == 4  # one per metric panel
