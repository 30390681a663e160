"""ducct-report end to end on fake multirun folders: every output file, the printed
counts, a corrupt episode.json reported by name while the rest completes."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from report_fakes import episode, failed_episode, fake_nees, fake_steps, make_run

from sim.harness.report.build import build_report
from sim.harness.report.cli import main

ALL_FILES = [
    "summary.csv", "corrupt.txt", "report.md",
    "baseline.md", "baseline.tex", "baseline.csv", "ablation.md", "ablation.tex", "ablation.csv",
    "baseline_boxplots.png", "nees_verification.png", "nees_summary.csv", "nees_horizon.csv",
    "reliability.png", "calibration.csv", "reliability_bins.csv",
    "comparison.md", "comparison.tex", "comparison.csv", "comparison_apr_cr.png",
    "comparison_horizon.csv", "comparison_horizon.png",
]


def build_sweeps(tmp_path, nees=True, horizons=3):
    """A baseline sweep (2 scenarios x 3 controllers x 2 seeds) and an ablation sweep
    (DUCCT, c9p9, C_pred x C_loc x risk.model paper|exact), plus a corrupt, a crashed
    and an unfinished run. Returns (baseline dir, ablation dir, corrupt file)."""
    rng = np.random.default_rng(11)
    base, abl = tmp_path / "multirun" / "baseline", tmp_path / "multirun" / "ablation"
    n = 0
    for sc in ("c3p3", "c9p9"):
        for ctl in ("vanilla", "dra", "ducct"):
            for seed in range(2):
                make_run(base, n, ctl, sc, seed,
                         ep=episode("success" if seed == 0 or ctl != "vanilla" else "timeout",
                                    td=40 + seed, cr=1.0 + seed, apr=np.nan if ctl == "vanilla" else 0.4),
                         steps=fake_steps(rng, 120, vanilla=ctl == "vanilla", horizons=horizons),
                         nees=fake_nees(rng) if nees else None)
                n += 1
    n = 0
    for pred in ("over", "under"):
        for loc in ("over", "under"):
            for model in ("paper", "exact"):
                make_run(abl, n, "ducct", "c9p9", 0, loc=loc, pred=pred, risk={"model": model},
                         overrides=[f"controller.risk.model={model}"],
                         ep=episode(td=45 + n, apr=0.3), steps=fake_steps(rng, 120, horizons=horizons),
                         nees=fake_nees(rng, 3.0 if loc == "over" else 0.5) if nees else None)
                n += 1
    make_run(abl, n, "ducct", "c9p9", 1, ep='{"outcome": "succ')
    corrupt = (abl / str(n) / "episode.json").resolve()
    make_run(abl, n + 1, "ducct", "c9p9", 2, ep=failed_episode())
    make_run(abl, n + 2, "ducct", "c9p9", 3, ep=None)
    return base, abl, corrupt


def test_everything_written_and_counts_printed(tmp_path, capsys):
    base, abl, corrupt = build_sweeps(tmp_path)
    root = tmp_path / "multirun"
    assert main([str(root)]) == 0
    out = capsys.readouterr().out
    rep = root / "report"
    for name in ALL_FILES:
        assert (rep / name).is_file() and (rep / name).stat().st_size > 0, name
    assert "runs: 23 found, 20 used (success 18, timeout 2), 1 incomplete/skipped, 1 failed, 1 corrupt; 1 unreadable file (named below)" in out
    assert f"unreadable: {corrupt}" in out
    assert str(corrupt) in (rep / "corrupt.txt").read_text()
    summary = pd.read_csv(rep / "summary.csv")
    assert len(summary) == 23 and summary["status"].value_counts().to_dict() == {
        "success": 18, "timeout": 2, "failed": 1, "incomplete": 1, "corrupt": 1}
    assert {"controller", "scenario", "seed", "loc_setup", "pred_setup", "risk.model", "run_dir", "status",
            "td_s", "brier"} <= set(summary.columns)
    # the tables were printed, with the paper's values
    assert "Baseline comparison" in out and "Confidence ablation" in out and "Risk-model variants" in out
    md = (rep / "baseline.md").read_text()
    assert "| c3p3 | Vanilla-MPPI | **40.00 (—)** |" in md  # 1 success (ties bold), SR 50 %
    assert "| c3p3 | Vanilla-MPPI | 49.69 (7.62) |" in md  # the paper's row, in the table after ours
    assert "| 50.00 | 1/2 |" in md and "| 91.18 |" in md
    assert "risk.model=exact" in (rep / "ablation.md").read_text()
    comp = pd.read_csv(rep / "comparison.csv")
    assert set(comp["variant"]) == {"DRA-MPPI, risk.model=paper", "DUCCT-MPPI, risk.model=paper",
                                   "DUCCT-MPPI, risk.model=exact"}
    assert np.allclose(comp["pooled_brier"], comp["pooled_reliability"] - comp["pooled_resolution"]
                       + comp["pooled_uncertainty"] + comp["pooled_wbv"] - 2 * comp["pooled_wbc"])
    hz = pd.read_csv(rep / "comparison_horizon.csv")
    assert sorted(hz["h"].unique()) == [1, 2, 3]
    nees = pd.read_csv(rep / "nees_summary.csv").set_index(["kind", "setup"])
    assert nees.loc[("loc", "over"), "nees_mean"] > 4 and nees.loc[("loc", "under"), "nees_mean"] < 1.5
    index = (rep / "report.md").read_text()
    assert str(corrupt) in index and "ddof=1" in index


def test_without_nees_or_horizons_and_out(tmp_path):
    base, abl, corrupt = build_sweeps(tmp_path, nees=False, horizons=0)
    out = tmp_path / "elsewhere"
    rep = build_report([base, abl], out, make_figures=False)
    assert rep.out == out and (out / "summary.csv").is_file() and (out / "baseline.md").is_file()
    assert not (out / "nees_summary.csv").exists() and not (out / "comparison_horizon.csv").exists()
    assert "nees_verification.png" in rep.skipped and "comparison_horizon.csv" in rep.skipped
    index = (out / "report.md").read_text()
    assert "nees_verification.png: no NEES samples" in index
    assert (out / "calibration.csv").is_file() and (out / "comparison.md").is_file()
    assert [f for f, _ in rep.collection.corrupt] == [str(corrupt)]


def test_no_figures_baseline_only(tmp_path, capsys):
    base, _, _ = build_sweeps(tmp_path, nees=False, horizons=0)
    assert main([str(base), "--no-figures", "--no-paper", "-q"]) == 0
    rep = base / "report"
    assert not list(rep.glob("*.png"))
    assert (rep / "baseline.md").is_file() and not (rep / "ablation.md").exists()
    assert not (rep / "comparison.md").exists()  # the risk settings do not vary
    assert "paper" not in (rep / "baseline.md").read_text().split("\n")[2]
    assert "runs: 12 found, 12 used" in capsys.readouterr().out


def test_no_runs_and_bad_dir(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main([str(tmp_path / "empty")]) == 1
    assert "no run folders" in capsys.readouterr().err
    assert main([str(tmp_path / "nope")]) == 2
    with pytest.raises(SystemExit):
        main([str(tmp_path / "empty"), "--bins", "bogus"])


def test_only_keeps_the_runs_with_that_override(tmp_path, capsys):
    """--only KEY=VALUE: the report covers the runs whose overrides set it (the + prefix of
    an appended group does not matter), repeatable; a malformed one is a one-line error."""
    from report_fakes import episode, make_run

    root = tmp_path / "sweep"
    for i, (variant, scen) in enumerate([("paper_square", "c3p3"), ("paper_square", "c9p9"), ("exact_disk", "c3p3")]):
        make_run(root, i, "ducct", scen, seed=i, ep=episode(td=40 + i), overrides=[f"+risk_variant={variant}"])
    assert main([str(root), "--only", "risk_variant=paper_square", "--no-figures", "-q", "--out",
                 str(tmp_path / "a")]) == 0
    got = pd.read_csv(tmp_path / "a" / "summary.csv")
    assert sorted(got["td_s"]) == [40.0, 41.0]
    assert main([str(root), "--only", "+risk_variant=paper_square", "--only", "scenario=c9p9", "--no-figures", "-q",
                 "--out", str(tmp_path / "b")]) == 0
    assert pd.read_csv(tmp_path / "b" / "summary.csv")["td_s"].tolist() == [41.0]
    capsys.readouterr()
    assert main([str(root), "--only", "risk_variant=nope", "-q", "--out", str(tmp_path / "c")]) == 1
    assert "with risk_variant=nope" in capsys.readouterr().err
    assert main([str(root), "--only", "paper_square", "-q"]) == 2
    assert "--only needs KEY=VALUE" in capsys.readouterr().err


def test_variants_only_within_one_controller_and_no_internal_wording(tmp_path):
    """DRA (normalisation self) and DUCCT (paper) pooled: their risk settings differ by
    design, so no variant section; a second DUCCT risk model makes one."""
    rng = np.random.default_rng(5)
    root = tmp_path / "pooled"
    for n, ctl in enumerate(("dra", "dra", "ducct", "ducct")):
        make_run(root, n, ctl, "c3p3", n, risk={"normalisation": "self" if ctl == "dra" else "paper"},
                 ep=episode(apr=0.2), steps=fake_steps(rng, 60))
    rep = build_report([root], tmp_path / "r1", make_figures=False)
    assert "comparison" not in rep.tables and "comparison.md" in rep.skipped
    assert "normalisation" not in (tmp_path / "r1" / "calibration.csv").read_text()
    make_run(root, 4, "ducct", "c3p3", 4, risk={"model": "exact"}, overrides=["controller.risk.model=exact"],
             ep=episode(apr=0.1), steps=fake_steps(rng, 60))
    rep = build_report([root], tmp_path / "r2", make_figures=True)
    comp = pd.read_csv(tmp_path / "r2" / "comparison.csv")
    assert set(comp["variant"]) == {"DRA-MPPI, risk.model=paper", "DUCCT-MPPI, risk.model=paper",
                                   "DUCCT-MPPI, risk.model=exact"}
    assert not (tmp_path / "r2" / "comparison_reliability.png").exists()  # reliability.png has these curves
    for f in (tmp_path / "r2").iterdir():
        if f.suffix in (".md", ".tex", ".csv"):
            assert "issue" not in f.read_text().lower(), f.name
