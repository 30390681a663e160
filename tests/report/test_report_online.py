"""The online-calibration section of ducct-report: its numbers are the hand-computed
means of the fake episode.json / nees.parquet / steps.parquet values, the none runs of
the same setups sit beside the online ones, and the section is absent without online runs."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from report_fakes import episode, failed_episode, make_run, table_cell

from sim.harness.report import compare as cmp
from sim.harness.report.build import build_report
from sim.harness.report.collect import collect_runs
from sim.harness.report.online import online_table


def _nees(pred_values, loc_values=(100.0,)):
    return pd.DataFrame({"kind": ["pred"] * len(pred_values) + ["loc"] * len(loc_values),
                         "h": [1.0] * len(pred_values) + [np.nan] * len(loc_values),
                         "value": [*pred_values, *loc_values]})


def _steps(p, c):
    return pd.DataFrame({"t": np.arange(len(p)) * 0.05, "p_hat": p, "c_t": np.asarray(c, bool),
                         "min_dist": np.full(len(p), 2.0)})


def _online(cov, h1, h10, h40, **extra):
    return {"online_coverage": cov, "online_coverage_h1": h1, "online_coverage_h10": h10, "online_coverage_h40": h40,
            "online_planned_coverage": cov, "online_n_scores": 500, "online_clip_low": 0, "online_clip_high": 0,
            "online_scale_h1_final": 3.0, "online_scale_h10_final": 2.0, "online_scale_h40_final": 1.0, **extra}


def build_online_sweep(root):
    """ducct c3p3 pred=over: none x2, aci x2 + a timeout + a crash, aci_cdt (alpha 0.1) x2;
    pred=under: none, aci; plus runs without an online counterpart (Vanilla, standard/standard)."""
    n = 0

    def run(online, ep, pred="over", ctl="ducct", nees=None, steps=None, alpha=0.05):
        nonlocal n
        make_run(root, n, ctl, "c3p3", seed=n, pred=pred, loc="standard", online=online, alpha=alpha, ep=ep,
                 nees=nees, steps=steps)
        n += 1

    run("none", episode(td=50, nees_pred_mean=13.0, apr=0.2, brier=0.01, ll=0.05, cr=1.0, n_all_rejected=0),
        nees=_nees([7, 8, 9, 1]), steps=_steps([0.0, 0.0], [1, 1]))
    run("none", episode(td=54, nees_pred_mean=15.0, apr=0.4, brier=0.03, ll=0.07, cr=2.0, n_all_rejected=2),
        nees=_nees([10, 10, 10, 10]), steps=_steps([0.02, 0.0], [0, 1]))
    run("aci", episode(td=60, nees_pred_mean=2.2, apr=0.1, brier=0.02, ll=0.04, cr=0.0, n_all_rejected=1,
                       online_mode="aci", **_online(0.94, 0.93, 0.95, 0.90)),
        nees=_nees([1, 2, 7, 9]), steps=_steps([0.1, 0.3], [0, 1]))
    run("aci", episode(td=64, nees_pred_mean=1.8, apr=0.3, brier=0.04, ll=0.06, cr=0.5, n_all_rejected=3,
                       online_mode="aci", **_online(0.96, 0.97, 0.95, None)),
        nees=_nees([1, 1, 1, 10]), steps=_steps([0.2, np.nan, 0.0], [0, 1, 0]))
    run("aci", episode("timeout", td=150, nees_pred_mean=40.0, online_mode="aci", **_online(0.5, 0.5, 0.5, 0.5)),
        nees=_nees([1, 1]), steps=_steps([0.5], [1]))
    run("aci", failed_episode())
    run("aci_cdt", episode(td=70, nees_pred_mean=2.0, online_mode="aci_cdt", online_threshold_final=0.1,
                           online_event_rate=0.0, online_epsilon=0.01, **_online(0.88, 0.9, 0.9, 0.9)),
        nees=_nees([5, 5, 1, 1]), alpha=0.1)
    run("aci_cdt", episode(td=72, nees_pred_mean=2.4, online_mode="aci_cdt", online_threshold_final=0.2,
                           online_event_rate=0.02, online_epsilon=0.01, **_online(0.92, 0.9, 0.9, 0.9)),
        nees=_nees([4, 4, 4, 4]), alpha=0.1)
    run("none", episode(td=80, nees_pred_mean=0.02), pred="under")
    run("aci", episode(td=66, nees_pred_mean=1.2, online_mode="aci", **_online(0.95, 0.95, 0.95, 0.95)),
        pred="under")
    run("none", episode(td=45, apr=math.nan), ctl="vanilla")  # no Vanilla run has online calibration
    run(None, episode(td=41), pred="standard")  # standard/standard, a config from before calibration.online


def test_online_table_equals_hand_computed_means(tmp_path):
    build_online_sweep(tmp_path / "sweep")
    runs = collect_runs([tmp_path / "sweep"]).summary
    t = online_table(runs, cmp.StepCache())
    assert t is not None and t.name == "online"
    assert [c[0] for c in t.columns[:3]] == ["Scenario", "C_pred", "C_loc"]  # one controller: no column
    assert t.columns[3][0] == "online"
    keys = [[c.text for c in r[:4]] for r in t.rows]
    assert keys == [["c3p3", "over", "standard", "none"], ["c3p3", "over", "standard", "aci"],
                    ["c3p3", "over", "standard", "aci_cdt"], ["c3p3", "under", "standard", "none"],
                    ["c3p3", "under", "standard", "aci"]]  # no Vanilla, no standard/standard rows
    f = t.frame.set_index(["pred_setup", "online_setup"])
    aci, cdt, none = f.loc[("over", "aci")], f.loc[("over", "aci_cdt")], f.loc[("over", "none")]
    # means over the successful runs (the timeout's 0.5 and the crash count nowhere)
    assert aci["online_coverage_mean"] == pytest.approx((0.94 + 0.96) / 2)
    assert aci["online_coverage_std"] == pytest.approx(np.std([0.94, 0.96], ddof=1))
    assert aci["online_coverage_h1_mean"] == pytest.approx((0.93 + 0.97) / 2)
    assert aci["online_coverage_h40_mean"] == pytest.approx(0.90) and np.isnan(aci["online_coverage_h40_std"])
    assert cdt["online_coverage_mean"] == pytest.approx(0.90)
    assert np.isnan(none["online_coverage_mean"])  # no calibrator, no count
    assert aci["online_target_mean"] == pytest.approx(0.95) and cdt["online_target_mean"] == pytest.approx(0.90)
    # truth coverage: share of pred NEES <= -2 ln(alpha) per run (loc samples ignored), then the mean
    assert none["truth_coverage_mean"] == pytest.approx((1 / 4 + 0) / 2)
    assert aci["truth_coverage_mean"] == pytest.approx((2 / 4 + 3 / 4) / 2)
    assert cdt["truth_coverage_mean"] == pytest.approx((2 / 4 + 4 / 4) / 2)  # 4.61 at alpha 0.1, not 5.99
    assert aci["nees_pred_mean_mean"] == pytest.approx(2.0) and none["nees_pred_mean_mean"] == pytest.approx(14.0)
    assert cdt["online_threshold_final_mean"] == pytest.approx(0.15)
    assert cdt["online_event_rate_mean"] == pytest.approx(0.01)
    assert aci["td_s_mean"] == pytest.approx(62.0) and aci["apr_pct_mean"] == pytest.approx(0.2)
    assert aci["brier_mean"] == pytest.approx(0.03) and aci["log_loss_mean"] == pytest.approx(0.05)
    assert aci["cr_pct_mean"] == pytest.approx(0.25) and aci["n_all_rejected_mean"] == pytest.approx(2.0)
    assert aci["sr"] == pytest.approx(200 / 3) and none["sr"] == pytest.approx(100.0)
    # pooled over every step with a finite P̂ of every complete run (the timeout's step included)
    assert aci["pooled_apr"] == pytest.approx(100 * (0.1 + 0.3 + 0.2 + 0.0 + 0.5) / 5)
    assert aci["pooled_base_rate"] == pytest.approx(100 * 2 / 5)
    assert none["pooled_apr"] == pytest.approx(100 * 0.02 / 4) and none["pooled_base_rate"] == pytest.approx(75.0)
    assert np.isnan(cdt["pooled_apr"])  # no steps.parquet
    # the cells show the same numbers, with units in the headers
    row = ["c3p3", "over", "standard", "aci"]
    expected = {"cov [1]": "0.950 (0.014)", "cov h=40 [1]": "0.900 (—)", "target 1−α [1]": "0.950",
                "truth cov [1]": "0.625 (0.177)", "NEES_pred [1]": "2.00 (0.28)", "APR [%]": "0.20 (0.14)",
                "APR pooled [%]": "22.000", "C_t freq [%]": "40.000", "TD [s] ↓": "62.00 (2.83)",
                "SR [%] ↑": "66.67", "all-rejected [steps] ↓": "2.0 (1.4)", "n": "2/3 (+1 failed)"}
    assert {col: table_cell(t, row, col).text for col in expected} == expected
    assert table_cell(t, ["c3p3", "over", "standard", "none"], "cov [1]").text == "—"
    assert table_cell(t, ["c3p3", "over", "standard", "aci_cdt"], "1−σ end [1]").text == "0.15 (0.0707)"
    labels = [c[0] for c in t.columns]
    assert labels.index("APR pooled [%]") == labels.index("APR [%]") + 1
    assert labels[-1] == "n" and all(len(r) == len(labels) for r in t.rows)
    assert any("ε (calibration.online.epsilon): 0.01" in n for n in t.notes)
    assert not table_cell(t, row, "cov [1]").bold  # coverage aims at 1 - alpha: not ranked
    assert table_cell(t, ["c3p3", "over", "standard", "none"], "TD [s] ↓").bold  # best TD of the scenario
    assert "\\toprule" in t.to_latex()


def test_online_section_in_the_report_and_absent_without_online_runs(tmp_path):
    build_online_sweep(tmp_path / "sweep")
    rep = build_report([tmp_path / "sweep"], tmp_path / "r1", make_figures=False)
    assert "online" in rep.tables
    for ext in ("md", "tex", "csv"):
        assert (tmp_path / "r1" / f"online.{ext}").is_file()
    assert "**Online calibration: before (none) and after (aci, aci_cdt)**" in (tmp_path / "r1" / "report.md").read_text()
    csv = pd.read_csv(tmp_path / "r1" / "online.csv")
    assert {"online_setup", "online_coverage_mean", "truth_coverage_mean", "pooled_apr"} <= set(csv.columns)
    cal = pd.read_csv(tmp_path / "r1" / "calibration.csv")  # the reliability curves split by the online mode
    assert {"none", "aci"} <= set(cal["online_setup"])
    nees = pd.read_csv(tmp_path / "r1" / "nees_summary.csv").set_index(["kind", "setup"])  # never pooled either
    assert nees.loc[("pred", "over, online=none"), "nees_mean"] == pytest.approx(np.mean([7, 8, 9, 1, 10, 10, 10, 10]))
    assert {"over, online=aci", "over, online=aci_cdt"} <= set(nees.loc["pred"].index)

    base = tmp_path / "base"  # online none everywhere (explicit or from before the key): no section
    make_run(base, 0, "ducct", "c3p3", 0, pred="over", online="none", ep=episode(), steps=_steps([0.1], [0]))
    make_run(base, 1, "ducct", "c3p3", 1, pred="over", ep=episode(), steps=_steps([0.1], [0]))
    rep = build_report([base], tmp_path / "r2", make_figures=False)
    assert "online" not in rep.tables and "online.md" in rep.skipped
    assert not list((tmp_path / "r2").glob("online.*"))
    assert "Online calibration:" not in (tmp_path / "r2" / "report.md").read_text()
    assert online_table(collect_runs([base]).summary, cmp.StepCache()) is None


def test_risk_variant_presets_split_rows_and_the_online_override_is_no_variant(tmp_path):
    """The study sweeps +risk_variant and calibration/online: rows split by the preset
    name alone, and the swept calibration/online is the online key, not a variant."""
    root = tmp_path / "sweep"
    n = 0
    for preset, risk in (("paper_square", {}), ("exact_disk", {"model": "exact", "region": "disk"})):
        for online in ("none", "aci"):
            make_run(root, n, "ducct", "c9p9", n, pred="under", online=online, risk=risk,
                     overrides=[f"+risk_variant={preset}"], ep=episode(td=40 + n))
            n += 1
    t = online_table(collect_runs([root]).summary, cmp.StepCache())
    assert [c[0] for c in t.columns[:5]] == ["Scenario", "C_pred", "C_loc", "Variant", "online"]
    assert [[c.text for c in r[3:5]] for r in t.rows] == [  # none beside aci within each variant
        ["risk_variant=exact_disk", "none"], ["risk_variant=exact_disk", "aci"],
        ["risk_variant=paper_square", "none"], ["risk_variant=paper_square", "aci"]]
    assert table_cell(t, ["c9p9", "under", "standard", "risk_variant=paper_square", "aci"], "TD [s] ↓").text \
        == "41.00 (—)"


def test_coverage_profiles_pool_hand_counted_samples(tmp_path):
    """online_horizon / online_warmup: per h and per 5-s bin, the hits (NEES <= -2 ln 0.05
    = 5.99) over the samples of both complete runs of the row, the calibrator's per-h lists
    averaged over runs (a shorter list pads with NaN), nothing from the crashed run."""
    from sim.harness.report.online import online_section

    def nees(rows):  # (h, t, value)
        h, t, v = zip(*rows)
        return pd.DataFrame({"kind": "pred", "h": h, "t": t, "value": v})

    ep = lambda cov, scale: episode(online_mode="aci", online_coverage_by_h=cov, online_scale_final_by_h=scale,
                                    **_online(0.9, 0.9, 0.9, 0.9))
    root = tmp_path / "sweep"
    make_run(root, 0, pred="over", online="none", ep=episode(), nees=nees([(1, 0.5, 9.0), (2, 6.0, 1.0)]))
    make_run(root, 1, pred="over", online="aci", ep=ep([0.8, 0.9], [2.0, 4.0]),
             nees=nees([(1, 0.5, 1.0), (1, 1.0, 7.0), (2, 5.5, 2.0)]))
    make_run(root, 2, pred="over", online="aci", ep=episode("timeout", online_mode="aci", online_coverage_by_h=[1.0],
                                                             online_scale_final_by_h=[6.0]),
             nees=nees([(1, 12.0, 3.0), (2, 4.0, 8.0)]))
    make_run(root, 3, pred="over", online="aci", ep=failed_episode(), nees=nees([(1, 0.0, 100.0)]))
    sec = online_section(collect_runs([root]).summary, cmp.StepCache())
    hz = sec.horizon.set_index(["online_setup", "h"])
    assert hz.loc[("aci", 1), "truth_coverage"] == pytest.approx(2 / 3)  # 1.0, 3.0 in; 7.0 out
    assert hz.loc[("aci", 2), "truth_coverage"] == pytest.approx(1 / 2)  # 2.0 in; 8.0 out
    assert hz.loc[("aci", 1), "nees_samples"] == 3 and hz.loc[("aci", 1), "runs"] == 2
    assert hz.loc[("aci", 1), "online_coverage"] == pytest.approx(0.9)  # (0.8 + 1.0) / 2
    assert hz.loc[("aci", 2), "online_coverage"] == pytest.approx(0.9)  # 0.9 alone (the other list ends at h = 1)
    assert hz.loc[("aci", 2), "online_scale_final"] == pytest.approx(4.0)
    assert hz.loc[("none", 1), "truth_coverage"] == 0.0 and hz.loc[("none", 2), "truth_coverage"] == 1.0
    assert np.isnan(hz.loc[("none", 1), "online_coverage"])  # no calibrator, no count
    assert np.allclose(hz["target"], 0.95)
    wu = sec.warmup.set_index(["online_setup", "t_start_s"])
    assert wu.loc[("aci", 0.0), "truth_coverage"] == pytest.approx(1 / 3)  # t 0.5, 1.0, 4.0: 1.0 in; 7.0, 8.0 out
    assert wu.loc[("aci", 0.0), "nees_samples"] == 3
    assert wu.loc[("aci", 5.0), "truth_coverage"] == pytest.approx(1.0)  # t 5.5: 2.0
    assert wu.loc[("aci", 10.0), "truth_coverage"] == pytest.approx(1.0)  # t 12: 3.0 (the timeout counts)
    assert sorted(wu.loc["none"].index) == [0.0, 5.0]
