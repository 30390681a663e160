"""Issue 7 plumbing: per-horizon labels written by the episode and read by the report,
and the comparison's variant labels for the conf/risk_variant presets."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from report_fakes import episode, fake_steps, make_run

from sim.harness.episode import HORIZON_STEPS, horizon_labels
from sim.harness.report.calibration import brier_decomposition, read_step_predictions
from sim.harness.report.compare import StepCache, comparison
from sim.harness.report.collect import collect_runs


def test_horizon_labels_are_c_t_shifted_and_read_back(tmp_path):
    n = 50
    c = np.zeros(n, dtype=bool)
    c[[3, 20, 21, 49]] = True
    steps = pd.DataFrame({"t": np.arange(n) * 0.05, "p_hat": np.linspace(0, 0.5, n), "c_t": c})
    for h in HORIZON_STEPS:
        steps[f"p_hat_h{h}"] = np.full(n, 0.01 * h)
    out = horizon_labels(steps.copy())
    for h in HORIZON_STEPS:  # row t's label h steps ahead is c_t of row t + h - 1
        lab = out[f"c_t_h{h}"].to_numpy()
        np.testing.assert_array_equal(lab[: n - h + 1], c[h - 1:].astype(float))
        assert np.isnan(lab[n - h + 1:]).all()
    out.to_parquet(tmp_path / "steps.parquet")
    ex, hor, note = read_step_predictions(tmp_path)
    assert note is None and len(ex) == n
    for h in HORIZON_STEPS:  # the steps past the episode's end are dropped
        g = hor[hor["h"] == h]
        assert len(g) == max(0, n - h + 1)
        want = brier_decomposition(np.full(len(g), 0.01 * h), c[h - 1:].astype(float), scheme="unique")["brier"]
        assert brier_decomposition(g["p_hat"], g["c_t"], scheme="unique")["brier"] == pytest.approx(want)


VARIANTS = {  # conf/risk_variant/*.yaml
    "paper_square": {"model": "paper", "footprint": "paper", "region": "square"},
    "paper_circumscribed": {"model": "paper", "footprint": "circumscribed", "region": "square"},
    "exact_disk": {"model": "exact", "region": "disk", "footprint": "paper"},
}


def test_comparison_labels_the_risk_variants(tmp_path):
    rng = np.random.default_rng(2)
    root = tmp_path / "multirun" / "risk_models"
    n = 0
    for name, risk in VARIANTS.items():
        for pred in ("standard", "over"):
            make_run(root, n, "ducct", "c9p9", 0, pred=pred, risk=risk, overrides=[f"+risk_variant={name}"],
                     ep=episode(outcome="timeout"), steps=fake_steps(rng, 80, horizons=2))
            n += 1
    runs = collect_runs([root]).summary
    assert set(runs["ov:risk_variant"]) == set(VARIANTS)
    comp = comparison(runs, StepCache())
    # the preset's name alone labels the variant (its risk.* values are implied)
    assert comp.variant_cols == ["ov:risk_variant"]
    assert set(comp.runs["variant"]) == {f"risk_variant={v}" for v in VARIANTS}
    assert len(comp.table.rows) == 6  # variant x prediction setup; timeouts count in the pooled scores
    frame = comp.calibration.scores
    assert (frame["n_success"] == 0).all() and (frame["pooled_n"] == 80).all()


def test_rescore_evaluates_models_on_the_logged_cycles(tmp_path):
    """Two logged cycles with T = 40: a deterministic robot at (10, 3) standing still, one
    pedestrian with zero covariance 0.5 m away (inside the 0.8-m disk, outside the
    0.8-m square) in cycle 0 and 2 m away in cycle 1: exact_disk = 1 / 0, exact_square
    = 0 / 0; labels and logged P_hat come from steps.parquet."""
    from sim.harness.report.rescore import rescore_run, scores

    T, C = 40, 2
    nominal = np.zeros((C, T + 1, 3), np.float32)
    nominal[..., 0], nominal[..., 1] = 10.0, 3.0
    tube_mean = np.zeros((C, 1, T, 2), np.float32)
    tube_mean[0, 0] = [10.5, 3.0]
    tube_mean[1, 0] = [12.0, 3.0]
    np.savez(tmp_path / "record.npz", cycle_step=np.array([0, 1]), nominal=nominal,
             robot_tube_cov=np.zeros((C, T + 1, 3, 3), np.float32), tube_ids=np.array([[7], [7]]),
             tube_mean=tube_mean, tube_cov=np.zeros((C, 1, T, 2, 2), np.float32))
    n = 45
    steps = pd.DataFrame({"c_t": np.r_[True, np.zeros(n - 1, bool)]})
    for h in HORIZON_STEPS:
        steps[f"p_hat_h{h}"] = 0.25
    horizon_labels(steps).to_parquet(tmp_path / "steps.parquet")
    f = rescore_run(tmp_path)
    h1 = f[f["h"] == 1].set_index("step")
    assert h1.loc[0, "exact_disk"] == 1.0 and h1.loc[1, "exact_disk"] == 0.0
    assert h1.loc[0, "exact_square"] == 0.0 and h1.loc[0, "c"] == 1.0 and h1.loc[1, "c"] == 0.0
    assert (f["logged"] == 0.25).all() and set(f["h"]) == set(HORIZON_STEPS)
    s = scores(f[f["h"] == 1], ["exact_disk", "logged"]).set_index(["h", "model"])
    assert s.loc[(1, "exact_disk"), "brier"] == 0.0
    assert s.loc[(1, "logged"), "brier"] == pytest.approx((0.75 ** 2 + 0.25 ** 2) / 2)


def test_rescore_every_is_a_multiple_of_record_every(tmp_path):
    from sim.harness.report.rescore import check_every, describe_every, main

    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "config.yaml").write_text("log:\n  record_every: 2\n")
    assert check_every(tmp_path, None) == (2, 2)
    assert check_every(tmp_path, 6) == (6, 2)
    with pytest.raises(ValueError, match="not a multiple of the run's log.record_every=2"):
        check_every(tmp_path, 3)
    assert describe_every(4, 2, 10) == ("re-scored 10 cycles: every 4th control cycle "
                                        "(the run recorded every 2nd, log.record_every=2)")
    assert main([str(tmp_path)]) == 2  # no record.npz: one-line error
