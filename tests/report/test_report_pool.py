"""``ducct-report --pool`` (issue 31 §1): runs of different setups are split into variants
unless the user asks to average them; with --pool the differing keys are still listed and
the table says that it pooled them."""

from __future__ import annotations

from report_fakes import episode, make_run, table_cell

from sim.harness.report.build import build_report
from sim.harness.report.cli import main

SHORT = {"world": {"goal": [7.0, 3.0]}, "episode": {"time_limit_s": 8.0}}


def _two_weights(tmp_path):
    """The issue's case: two sweeps of DUCCT c3p3 seeds 0, 1 differing only in controller.risk.weight."""
    a, b = tmp_path / "a_w100", tmp_path / "b_w10"
    for root, weight, td in ((a, 100.0, 4.0), (b, 10.0, 6.0)):
        for seed in (0, 1):
            make_run(root, seed, "ducct", "c3p3", seed, ep=episode(td=td + seed),
                     config={**SHORT, "controller": {"risk": {"weight": weight}}})
    return a, b


def test_without_pool_the_two_weights_are_two_rows(tmp_path):
    a, b = _two_weights(tmp_path)
    rep = build_report([a, b], tmp_path / "split", make_figures=False)
    t = rep.tables["baseline"]
    assert sorted(r[2].text for r in t.rows) == ["risk.weight=10", "risk.weight=100"]
    assert table_cell(t, ["c3p3", "DUCCT-MPPI", "risk.weight=10"], "TD [s] ↓").text == "6.50 (0.71)"
    assert table_cell(t, ["c3p3", "DUCCT-MPPI", "risk.weight=100"], "TD [s] ↓").text == "4.50 (0.71)"
    assert any("controller.risk.weight: 100 (2 runs), 10 (2 runs)" == d or
               "controller.risk.weight: 10 (2 runs), 100 (2 runs)" == d for d in rep.differences), rep.differences


def test_pool_averages_them_and_says_so(tmp_path, capsys):
    a, b = _two_weights(tmp_path)
    rep = build_report([a, b], tmp_path / "pooled", make_figures=False, pool=True)
    t = rep.tables["baseline"]
    assert [[c.text for c in r[:2]] for r in t.rows] == [["c3p3", "DUCCT-MPPI"]]  # one row: 4 runs averaged
    assert table_cell(t, ["c3p3", "DUCCT-MPPI"], "TD [s] ↓").text == "5.50 (1.29)"
    assert t.rows[0][-1].text == "4/4"
    assert any(d.startswith("controller.risk.weight:") for d in rep.differences)  # still listed
    md = (tmp_path / "pooled" / "report.md").read_text()
    assert "--pool: runs of different setups are averaged together" in md
    assert "`controller.risk.weight`" in md
    assert main([str(a), str(b), "--pool", "--no-figures", "--out", str(tmp_path / "cli")]) == 0
    assert "4/4" in (tmp_path / "cli" / "baseline.md").read_text()


def test_by_sweep_names_the_differing_key_first_and_has_the_calibration_metrics(tmp_path):
    a, b = _two_weights(tmp_path)
    rep = build_report([a, b], tmp_path / "by", make_figures=False, by="sweep")
    t = rep.tables["sweeps"]
    labels = [c[0] for c in t.columns]
    for want in ("A: APR [%]", "A: BS [1]", "A: LL [nats]", "B: APR [%]", "B: BS [1]", "B: LL [nats]"):
        assert want in labels, want
    assert table_cell(t, ["c3p3", "DUCCT-MPPI"], "B−A: TD [s]").text == "+2.00"  # 6.5 − 4.5, signed
    md = (tmp_path / "by" / "report.md").read_text()
    key = md.index("`controller.risk.weight`: 100 (A), 10 (B)")
    assert key < md.index("differs: controller.risk.weight: 100 (A), 10 (B)") < md.index("| Scenario |")
