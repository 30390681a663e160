"""``ducct-report RUN``: one run folder's report (time series, reliability, re-scoring
with the cycles it used stated)."""

from __future__ import annotations

import numpy as np
from report_fakes import episode, fake_steps, make_run

from sim.harness.episode import horizon_labels
from sim.harness.report.cli import main
from sim.harness.report.run import run_report


def _record(run, steps_idx, T=40):
    """Cycles at ``steps_idx``: robot still at (10, 3), one pedestrian 0.5 m away with
    zero covariance (inside the 0.8-m disk: exact_disk = 1)."""
    C = len(steps_idx)
    nominal = np.zeros((C, T + 1, 3), np.float32)
    nominal[..., 0], nominal[..., 1] = 10.0, 3.0
    tube_mean = np.zeros((C, 1, T, 2), np.float32)
    tube_mean[:, 0] = [10.5, 3.0]
    np.savez(run / "record.npz", cycle_step=np.asarray(steps_idx), nominal=nominal,
             robot_tube_cov=np.zeros((C, T + 1, 3, 3), np.float32), tube_ids=np.full((C, 1), 7),
             tube_mean=tube_mean, tube_cov=np.zeros((C, 1, T, 2, 2), np.float32))


def test_one_run_report(tmp_path, capsys):
    rng = np.random.default_rng(2)
    steps = fake_steps(rng, 100)
    steps["c_t"] = steps["c_t"].astype(bool)
    for h in (1, 2, 5, 10, 20, 40):
        steps[f"p_hat_h{h}"] = 0.25
    run = make_run(tmp_path / "m", 0, "ducct", "c3p3", 0, ep=episode(), config={"log": {"record_every": 2}})
    horizon_labels(steps).to_parquet(run / "steps.parquet")
    _record(run, list(range(0, 40, 2)))
    rep = run_report(run, tmp_path / "out")
    names = {f.name for f in rep.files}
    assert {"timeseries.png", "reliability.png", "reliability_bins.csv", "rescore.csv", "rescore_scores.csv",
            "run.md"} <= names
    md = (tmp_path / "out" / "run.md").read_text()
    assert "re-scored 20 cycles: every 2nd control cycle (the run recorded every 2nd, log.record_every=2)" in md
    assert "| TD [s] | 40 |" in md and "| CR [%] |" in md
    sc = rep.rescore.set_index(["h", "model"])
    assert sc.loc[(1, "exact_disk"), "apr_pct"] == 100.0  # inside the disk at every cycle
    # every 4th cycle: half of them; 3 is not a multiple of 2 -> one-line error
    assert main([str(run), "--out", str(tmp_path / "o4"), "--record-every", "4", "-q"]) == 0
    assert "re-scored 10 cycles: every 4th control cycle" in (tmp_path / "o4" / "run.md").read_text()
    assert main([str(run), "--out", str(tmp_path / "o3"), "--record-every", "3"]) == 2
    assert "not a multiple of the run's log.record_every=2" in capsys.readouterr().err


def test_one_run_without_risk_or_record(tmp_path):
    rng = np.random.default_rng(4)
    run = make_run(tmp_path / "m", 0, "vanilla", "c3p3", 0, ep=episode(apr=float("nan"), brier=float("nan")),
                   steps=fake_steps(rng, 50, vanilla=True))
    rep = run_report(run, tmp_path / "out", make_figures=True)
    assert "reliability.png" in rep.skipped and "rescore.csv" in rep.skipped
    assert (tmp_path / "out" / "timeseries.png").is_file()
    md = (tmp_path / "out" / "run.md").read_text()
    assert "| APR [%] | —† (no risk model) |" in md and "nan" not in md.lower()
