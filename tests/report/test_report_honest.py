"""What the tables must not claim: bold on SR 0 or empty cells, the paper's numbers beside
runs of another setup, ``nan`` for a controller without a risk model; and the loud
warning when every run of a row timed out, ``--over all``, every unreadable file named."""

from __future__ import annotations

import numpy as np
import pytest
from report_fakes import episode, fake_nees, fake_steps, make_run, table_cell as _cell

from sim.harness import reference
from sim.harness.report.aggregate import aggregate
from sim.harness.report.build import build_report
from sim.harness.report.cli import main
from sim.harness.report.collect import collect_runs, setup_diff
from sim.harness.report.tables import NO_RISK, ablation_table, baseline_table

SHORT = {"world": {"goal": [7.0, 3.0]}, "episode": {"time_limit_s": 8.0}}
PAPER = {"world": {"goal": [38.0, 3.0]}, "episode": {"time_limit_s": 150.0}, "controller": {"mppi": {"K": 400}}}



@pytest.fixture
def timed_out(tmp_path):
    """c3p3: Vanilla and DUCCT 2 timeouts each (TD 8, AV 0.5 / 0.7); c6p6: DUCCT 1 success."""
    root = tmp_path / "short"
    n = 0
    for ctl in ("vanilla", "ducct"):
        for av in (0.5, 0.7):
            make_run(root, n, ctl, "c3p3", n, config=SHORT, ep=episode("timeout", td=8.0, av=av))
            n += 1
    make_run(root, n, "ducct", "c6p6", n, config=PAPER, ep=episode("success", td=50.0))
    return root


def test_all_timed_out_row_warned_and_never_bold(timed_out):
    runs = collect_runs([timed_out]).summary
    t = baseline_table(runs, reference.baseline())
    for ctl in ("Vanilla-MPPI", "DUCCT-MPPI"):
        sr = _cell(t, ["c3p3", ctl], "SR [%] ↑")
        assert sr.text == "0.00" and not sr.bold  # SR 0 of both: a tie, but not "best"
        assert _cell(t, ["c3p3", ctl], "TD [s] ↓").text == "—" and not _cell(t, ["c3p3", ctl], "TD [s] ↓").bold
    assert _cell(t, ["c6p6", "DUCCT-MPPI"], "SR [%] ↑").bold
    assert any("every run of c3p3 / Vanilla-MPPI timed out (2 of 2)" in w for w in t.warnings)
    assert len(t.warnings) == 2
    assert "WARNING" in t.to_markdown() and "WARNING" in t.to_latex()


def test_over_all_averages_the_timeouts(timed_out):
    runs = collect_runs([timed_out]).summary
    agg = aggregate(runs, ["scenario", "controller"], over="all").set_index(["scenario", "controller"])
    assert agg.loc[("c3p3", "vanilla"), "av_mps_mean"] == pytest.approx(0.6)
    assert agg.loc[("c3p3", "vanilla"), "av_mps_std"] == pytest.approx(np.sqrt(0.02))  # ddof 1
    assert agg.loc[("c3p3", "vanilla"), "sr"] == 0.0
    t = baseline_table(runs, reference.baseline(), over="all")
    assert _cell(t, ["c3p3", "Vanilla-MPPI"], "AV [m/s] ↑").text == "0.60 (0.14)"
    assert any("ALL finished runs" in n for n in t.notes)
    with pytest.raises(ValueError):
        aggregate(runs, ["scenario"], over="some")


def test_paper_values_only_beside_the_papers_setup(timed_out):
    runs = collect_runs([timed_out]).summary
    t = baseline_table(runs, reference.baseline())
    paper = t.companion  # the paper's values: same columns, only rows of the paper's setup
    assert [c[0] for c in paper.columns] == [c[0] for c in t.columns[:-1]] and t.columns[-1][0] == "n"
    assert [[c.text for c in r[:2]] for r in paper.rows] == [["c6p6", "DUCCT-MPPI"]]
    assert _cell(paper, ["c6p6", "DUCCT-MPPI"], "TD [s] ↓").text == "46.28 (4.75)"  # paper tab:experiment_metrics
    assert "paper" not in [c[0] for c in t.columns]
    note = next(n for n in t.notes if n.startswith("the paper's values are left out"))
    assert "world.goal=[7, 3] (paper: [38, 3])" in note and "episode.time_limit_s=8 (paper: 150)" in note
    assert "1 of 3 rows" not in note and "2 of 3 rows" in note


def test_setup_diff_hand_checked():
    assert setup_diff({"world": {"goal": [38.0, 3.0]}, "controller": {"mppi": {"K": 400, "T": 40}}}) == ""
    assert setup_diff({"controller": {"mppi": {"K": 800}}}) == "controller.mppi.K=800 (paper: 400)"
    assert setup_diff({"controller": {"risk": {"model": "exact"}}}) == "controller.risk.model=exact (paper: paper)"
    assert setup_diff({"world": {"goal": [38.0]}}) == "world.goal=[38] (paper: [38, 3])"


def test_no_risk_model_is_a_footnoted_dash(tmp_path):
    root = tmp_path / "abl"
    for n, (ctl, pred) in enumerate((("vanilla", "over"), ("ducct", "over"), ("vanilla", "standard"))):
        make_run(root, n, ctl, "c9p9", n, pred=pred,
                 ep=episode(apr=np.nan if ctl == "vanilla" else 0.3, brier=np.nan if ctl == "vanilla" else 0.01,
                            ll=np.nan if ctl == "vanilla" else 0.05))
    t = ablation_table(collect_runs([root]).summary, reference.ablation())
    assert _cell(t, ["c9p9", "Vanilla-MPPI", "over", "standard"], "APR [%]").text == NO_RISK
    assert _cell(t, ["c9p9", "Vanilla-MPPI", "over", "standard"], "LL [nats] ↓").text == NO_RISK
    assert _cell(t, ["c9p9", "DUCCT-MPPI", "over", "standard"], "APR [%]").text == "0.30 (—)"
    assert any(n.startswith("—†") for n in t.notes) and "nan" not in t.to_markdown()


def test_truncated_parquet_files_are_named(tmp_path, capsys):
    rng = np.random.default_rng(3)
    root = tmp_path / "sweep"
    runs = [make_run(root, n, "ducct", "c3p3", n, ep=episode(), steps=fake_steps(rng, 80), nees=fake_nees(rng))
            for n in range(3)]
    for name in ("steps.parquet", "nees.parquet"):
        f = runs[1] / name
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    (runs[2] / "record.npz").write_bytes(b"PK\x03\x04 not a zip")
    rep = build_report([root], tmp_path / "out", make_figures=False)
    bad = {f for f, _ in rep.corrupt}
    assert bad == {str(runs[1] / "steps.parquet"), str(runs[1] / "nees.parquet"), str(runs[2] / "record.npz")}
    assert (tmp_path / "out" / "corrupt.txt").read_text().count("\n") == 3
    assert main([str(root), "--out", str(tmp_path / "o2"), "--no-figures", "-q"]) == 0
    out = capsys.readouterr().out
    assert "3 unreadable files (named below)" in out and f"unreadable: {runs[1] / 'nees.parquet'}" in out


def test_two_sweeps_side_by_side(tmp_path, capsys):
    """A: DUCCT c3p3 TD 40, 42 (paper setup); B: TD 4, 4.2 and one timeout (goal at 7 m)."""
    a, b = tmp_path / "sweepA", tmp_path / "smoke"
    make_run(a, 0, "ducct", "c3p3", 0, config=PAPER, ep=episode(td=40.0, av=0.9))
    make_run(a, 1, "ducct", "c3p3", 1, config=PAPER, ep=episode(td=42.0, av=0.9))
    make_run(b, 0, "ducct", "c3p3", 0, config=SHORT, ep=episode(td=4.0, av=0.7))
    make_run(b, 1, "ducct", "c3p3", 1, config=SHORT, ep=episode(td=4.2, av=0.7))
    make_run(b, 2, "ducct", "c3p3", 2, config=SHORT, ep=episode("timeout", td=8.0))
    make_run(b, 3, "vanilla", "c3p3", 0, config=SHORT, ep=episode("timeout", td=8.0))
    rep = build_report([a, b], tmp_path / "out", by="sweep")
    t = rep.tables["sweeps"]
    assert list(rep.tables) == ["sweeps"]
    assert sorted(f.name for f in (tmp_path / "out").glob("*.png")) == ["sweeps_boxplots.png"]  # no p_hat: no diagram
    assert _cell(t, ["c3p3", "DUCCT-MPPI"], "A: TD [s]").text == "41.00 (1.41)"
    assert _cell(t, ["c3p3", "DUCCT-MPPI"], "B: TD [s]").text == "4.10 (0.14)"
    assert _cell(t, ["c3p3", "DUCCT-MPPI"], "B−A: TD [s]").text == "−36.90"
    assert _cell(t, ["c3p3", "DUCCT-MPPI"], "B−A: SR [%]").text == "−33.33"  # 66.67 − 100 points
    assert _cell(t, ["c3p3", "Vanilla-MPPI"], "A: TD [s]").text == "—"  # not in A
    assert _cell(t, ["c3p3", "Vanilla-MPPI"], "B−A: TD [s]").text == "—"
    assert any("Vanilla-MPPI in B = smoke timed out" in w for w in t.warnings)
    assert f"A = sweepA ({a}): the paper's setup" in t.notes
    assert any(n.startswith("B = smoke") and "world.goal=[7, 3] (paper: [38, 3])" in n for n in t.notes)
    assert main([str(a), str(b), "--by", "sweep", "--out", str(tmp_path / "o2")]) == 0
    assert "Sweeps side by side" in capsys.readouterr().out
    assert main([str(a), "--by", "sweep", "--out", str(tmp_path / "o3")]) == 2
    assert "--by sweep needs two or more DIRs" in capsys.readouterr().err


def test_pooled_sweeps_of_two_setups_are_not_averaged(tmp_path):
    a, b = tmp_path / "sweepA", tmp_path / "smoke"
    make_run(a, 0, "ducct", "c3p3", 0, config=PAPER, ep=episode(td=40.0))
    make_run(b, 0, "ducct", "c3p3", 0, config=SHORT, ep=episode(td=4.0))
    t = baseline_table(collect_runs([a, b]).summary, reference.baseline())
    short = "setup=world.goal=[7, 3], episode.time_limit_s=8"
    assert sorted(c.text for c in (r[2] for r in t.rows)) == ["setup=paper", short]
    assert _cell(t, ["c3p3", "DUCCT-MPPI", short], "TD [s] ↓").text == "4.00 (—)"
    assert [[c.text for c in r[:3]] for r in t.companion.rows] == [["c3p3", "DUCCT-MPPI", "setup=paper"]]


def test_aborted_counts_for_sr_and_is_warned(tmp_path):
    """An aborted run (Nav2's abort after the failure tolerance) is a navigation outcome:
    in SR's denominator, not in the success means; a row without a success is warned."""
    root = tmp_path / "ab"
    make_run(root, 0, "ducct", "c3p3", 0, ep=episode("success", td=40.0))
    make_run(root, 1, "ducct", "c3p3", 1, ep=episode("aborted", td=20.0))
    make_run(root, 2, "dra", "c3p3", 0, ep=episode("aborted", td=20.0))
    make_run(root, 3, "dra", "c3p3", 1, ep=episode("timeout", td=150.0))
    col = collect_runs([root])
    assert col.counts()["aborted"] == 2 and col.counts()["corrupt"] == 0
    t = baseline_table(col.summary, reference.baseline())
    assert _cell(t, ["c3p3", "DUCCT-MPPI"], "SR [%] ↑").text == "50.00"
    assert _cell(t, ["c3p3", "DUCCT-MPPI"], "TD [s] ↓").text == "40.00 (—)"
    assert t.warnings == ["every run of c3p3 / DRA-MPPI did not succeed (1 timeout, 1 aborted of 2): no metric "
                          "mean (—)"]


def test_a_differing_risk_weight_is_named_not_denied():
    """Issue 31: two sweeps differing in controller.risk.weight were reported with "no risk
    setting varies"; the note now says which risk keys the comparison is about and names the
    risk key that differs."""
    from sim.harness.report.build import risk_model_note

    note = risk_model_note(["controller.risk.weight: 100 (A), 10 (B)", "world.goal: [9, 3] (A), [7, 3] (B)"])
    assert note == ("no risk-model setting (controller.risk.{estimator/model/region/footprint/normalisation}) varies "
                    "among the runs of one controller; controller.risk.weight differs: a variant of the other tables")
    assert risk_model_note(["world.goal: [9, 3] (A), [7, 3] (B)"]).endswith("the runs of one controller")


def test_a_scene_named_in_the_config_is_its_own_scenario(tmp_path):
    """experiment=smoke composes over the c3p3 group and names its scene "smoke": the tables
    call it smoke (not c3p3), and no paper value stands beside it."""
    make_run(tmp_path / "s", 0, "ducct", "c3p3", 0, config={**SHORT, "scenario": {"name": "smoke"}},
             ep=episode(td=4.0))
    make_run(tmp_path / "s", 1, "ducct", "c3p3", 1, config=PAPER, ep=episode(td=40.0))
    summary = collect_runs([tmp_path / "s"]).summary.sort_values("seed")
    assert list(summary["scenario"]) == ["smoke", "c3p3"]
    t = baseline_table(summary, reference.baseline())
    assert sorted(r[0].text for r in t.rows if r[0].text) == ["c3p3", "smoke"]
    assert [r[0].text for r in t.companion.rows] == ["c3p3"]  # the paper's values: the paper's scene only


def test_a_paper_scenario_name_with_a_changed_layout_loses_the_papers_values(tmp_path):
    """A run named c3p3 whose pedestrians differ from conf/scenario/c3p3.yaml is not the
    paper's setup: the paper's companion table leaves it out, and the shipped layout itself
    is the paper's."""
    from pathlib import Path

    from omegaconf import OmegaConf

    shipped = OmegaConf.to_container(OmegaConf.load(Path(__file__).resolve().parents[2] / "conf/scenario/c3p3.yaml"))
    peds = [dict(p) for p in shipped["pedestrians"]]
    peds[0]["speed"] = float(peds[0].get("speed", 1.0)) + 0.3  # one pedestrian walks faster
    make_run(tmp_path / "s", 0, "ducct", "c3p3", 0, config={**PAPER, "scenario": {"name": "c3p3", "pedestrians": peds}},
             ep=episode(td=40.0))
    assert "scenario layout of c3p3 changed" in reference.scenario_diff({"name": "c3p3", "pedestrians": peds})
    summary = collect_runs([tmp_path / "s"]).summary
    t = baseline_table(summary, reference.baseline())
    assert [r[0].text for r in t.rows if r[0].text] == ["c3p3"] and (t.companion is None or not t.companion.rows)
    assert reference.scenario_diff({"name": "c3p3", "pedestrians": shipped["pedestrians"]}) == ""
