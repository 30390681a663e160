"""Binning, the reliability table and the Murphy decomposition of the Brier score."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sim.harness.report.calibration import (assign_bins, brier_decomposition, horizon_steps, make_edges,
                                            read_step_predictions, reliability_table, wilson)


def test_hand_computed_decomposition_unique_bins():
    p = np.array([0.1, 0.1, 0.5, 0.5])
    y = np.array([0, 1, 1, 1])
    d = brier_decomposition(p, y, scheme="unique")
    assert d["brier"] == pytest.approx((0.01 + 0.81 + 0.25 + 0.25) / 4)  # 0.33
    assert d["reliability"] == pytest.approx((2 * 0.4 ** 2 + 2 * 0.5 ** 2) / 4)  # 0.205
    assert d["resolution"] == pytest.approx((2 * 0.25 ** 2 + 2 * 0.25 ** 2) / 4)  # 0.0625
    assert d["uncertainty"] == pytest.approx(0.75 * 0.25)
    assert d["wbv"] == 0.0 and d["wbc"] == 0.0
    assert d["reliability"] - d["resolution"] + d["uncertainty"] == pytest.approx(d["brier"], abs=1e-15)
    assert d["apr"] == pytest.approx(30.0) and d["base_rate"] == pytest.approx(75.0) and d["n_bins"] == 2


@pytest.mark.parametrize("scheme", ["log", "quantile", "unique"])
def test_identity_with_within_bin_terms(scheme):
    rng = np.random.default_rng(3)
    p = np.concatenate([np.zeros(50), rng.beta(0.2, 20, 2000), rng.uniform(0, 1, 50)])
    y = (rng.random(len(p)) < p).astype(float)
    d = brier_decomposition(p, y, scheme=scheme, n_bins=8)
    full = d["reliability"] - d["resolution"] + d["uncertainty"] + d["wbv"] - 2 * d["wbc"]
    assert full == pytest.approx(d["brier"], rel=1e-12, abs=1e-15)
    assert d["residual"] == pytest.approx(d["wbv"] - 2 * d["wbc"], abs=1e-15)
    if scheme == "unique":
        assert abs(d["residual"]) < 1e-15
    elif scheme == "log":  # narrow log bins: REL - RES + UNC is the Brier score up to small within-bin terms
        assert abs(d["residual"]) < 0.1 * d["brier"]


def test_nan_dropped_and_empty():
    d = brier_decomposition([np.nan, 0.2], [1, 0], scheme="unique")
    assert d["n"] == 1 and d["brier"] == pytest.approx(0.04)
    e = brier_decomposition([np.nan], [1])
    assert e["n"] == 0 and np.isnan(e["brier"])


def test_log_edges_and_assignment():
    e = make_edges(np.array([0.0, 0.5]), "log", n_bins=6)
    assert e[0] == 0.0 and e[1] == pytest.approx(1e-6) and e[-1] == 1.0 and len(e) == 8
    assert np.allclose(np.diff(np.log10(e[1:])), 1.0)
    b = assign_bins(np.array([0.0, 5e-7, 1e-6, 0.05, 1.0]), e)
    assert b.tolist() == [0, 0, 1, 5, 6]  # [e_i, e_i+1), last bin closed at 1
    q = make_edges(np.array([0.0] * 90 + list(np.linspace(0.1, 0.9, 10))), "quantile", n_bins=10)
    assert q[0] == 0.0 and q[-1] == 1.0 and np.all(np.diff(q) > 0)  # tied quantiles merged


def test_reliability_table_counts():
    e = np.array([0.0, 0.1, 0.5, 1.0])
    t = reliability_table([0.05, 0.05, 0.2, 0.3, 0.9, np.nan], [0, 1, 0, 0, 1, 1], e)
    assert t["n"].tolist() == [2, 2, 1] and t["n_pos"].tolist() == [1, 0, 1]
    assert t["p_mean"].tolist() == pytest.approx([0.05, 0.25, 0.9])
    assert t["obs_freq"].tolist() == pytest.approx([0.5, 0.0, 1.0])
    assert (t["obs_lo"] <= t["obs_freq"]).all() and (t["obs_freq"] <= t["obs_hi"]).all()
    lo, hi = wilson(np.array([0]), np.array([0]))
    assert np.isnan(lo[0]) and np.isnan(hi[0])


def test_read_steps_with_horizon_columns(tmp_path):
    df = pd.DataFrame({"t": [0.0, 0.05, 0.1], "p_hat": [0.1, np.nan, 0.3], "c_t": [False, True, True],
                       "p_hat_h1": [0.1, 0.2, 0.3], "c_t_h1": [0, 1, 1], "p_hat_h2": [0.2, 0.2, 0.2],
                       "c_t_h2": [0, 0, 1], "p_hat_h3": [0.1, 0.1, 0.1]})  # h3 has no label: ignored
    df.to_parquet(tmp_path / "steps.parquet")
    assert horizon_steps(df.columns) == [1, 2]
    ex, hor, note = read_step_predictions(tmp_path)
    assert note is None and len(ex) == 2 and ex["c_t"].tolist() == [0.0, 1.0]
    assert sorted(hor["h"].unique()) == [1, 2] and len(hor) == 6
    ex2, hor2, note2 = read_step_predictions(tmp_path / "missing")
    assert ex2 is None and hor2 is None and note2 == "no steps.parquet"
