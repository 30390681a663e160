"""streaks.csv: hand-counted streaks of all-rejected and failed cycles."""

import numpy as np
import pandas as pd
import pytest

from sim.harness.report.streaks import runs_of, streak_stats


def test_runs_of_counts_consecutive_true():
    assert runs_of(np.array([1, 1, 0, 1, 0, 0, 1, 1, 1], bool)).tolist() == [2, 1, 3]
    assert runs_of(np.zeros(4, bool)).tolist() == []
    assert runs_of(np.ones(3, bool)).tolist() == [3]


def test_streak_stats_by_hand():
    dt = 0.05
    n = 60
    ar = np.zeros(n, bool)
    ar[5:30] = True  # 25 cycles = 1.25 s
    ar[40:45] = True  # 0.25 s
    fl = np.zeros(n, bool)
    fl[50:57] = True  # 7 failed cycles, first at i = 50
    steps = pd.DataFrame({"t": dt * np.arange(n), "x": np.linspace(0, 3, n), "y": np.full(n, 0.25),
                          "v": np.where(ar, -0.2, 0.6), "min_dist": np.where(ar, 1.5, 3.0),
                          "all_rejected": ar, "failed": fl})
    s = streak_stats(steps, dt, lookback_s=0.5)  # 10 cycles before i = 50: 40..49 -> 5 all-rejected
    assert s["n_all_rejected"] == 30
    assert s["longest_all_rejected_s"] == pytest.approx(1.25)
    assert s["n_all_rejected_streaks_ge_1s"] == 1
    assert s["all_rejected_min_dist_median"] == 1.5 and s["all_rejected_v_mean"] == pytest.approx(-0.2)
    assert s["n_failed"] == 7 and s["longest_failed_s"] == pytest.approx(0.35)
    assert s["y_at_first_failed"] == 0.25 and s["all_rejected_before_first_failed"] == 5
    assert s["x_end"] == pytest.approx(3.0)


def test_no_streaks():
    steps = pd.DataFrame({"t": [0.0, 0.05], "x": [0.0, 0.1], "y": [3.0, 3.0], "v": [1.0, 1.0],
                          "min_dist": [5.0, 5.0], "all_rejected": [False, False], "failed": [False, False]})
    s = streak_stats(steps, 0.05)
    assert s["n_all_rejected"] == 0 and s["longest_all_rejected_s"] == 0.0 and np.isnan(s["all_rejected_v_mean"])
    assert np.isnan(s["y_at_first_failed"])


def test_reversing_by_hand():
    """30 reversing steps (v = -0.2 < -0.05) = 1.5 s; 10 of them with a rejected rollout, so
    the soft costs chose 20 of 30; the nearest pedestrian then: 1.8 m on 20 steps, 0.9 on 10."""
    dt, n = 0.05, 60
    rev = np.zeros(n, bool)
    rev[10:40] = True
    n_rej = np.zeros(n, int)
    n_rej[30:40] = 4
    steps = pd.DataFrame({"t": dt * np.arange(n), "x": np.zeros(n), "y": np.full(n, 3.0),
                          "v": np.where(rev, -0.2, -0.04), "min_dist": np.where(n_rej > 0, 0.9, 1.8),
                          "all_rejected": np.zeros(n, bool), "failed": np.zeros(n, bool), "n_rejected": n_rej})
    s = streak_stats(steps, dt)
    assert s["reverse_s"] == pytest.approx(1.5)
    assert s["reverse_no_rejection_share"] == pytest.approx(20 / 30)
    assert s["reverse_min_dist_median"] == pytest.approx(1.8)
    s = streak_stats(steps.drop(columns="n_rejected").assign(v=0.5), dt)
    assert s["reverse_s"] == 0.0 and np.isnan(s["reverse_no_rejection_share"]) and np.isnan(s["reverse_min_dist_median"])
