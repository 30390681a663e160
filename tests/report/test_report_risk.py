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
