"""The vx_std calibration rule (docs/nav2-mppi.md): per-value AV over successful runs, the
linear interpolation of the bracketing pair, and 'not bracketed' when none does."""

import math

import pandas as pd
import pytest

from sim.harness.calibrate import apply_rule, per_value


def _summary(rows):
    return pd.DataFrame([{"ov:controller.mppi.noise_std.0": str(v), "status": s, "av_mps": av, "td_s": 40.0}
                         for v, s, av in rows])


def test_per_value_averages_successful_runs_only():
    t = per_value(_summary([(0.2, "success", 0.5), (0.2, "success", 0.7), (0.2, "aborted", 0.1),
                            (0.4, "timeout", 0.3), (0.4, "success", 0.9), (0.4, "incomplete", 2.0)]),
                  "controller.mppi.noise_std.0")
    assert t["value"].tolist() == [0.2, 0.4] and t["n"].tolist() == [3, 2]
    assert t["av_mps"].tolist() == pytest.approx([0.6, 0.9]) and t["sr_pct"].tolist() == pytest.approx([200 / 3, 50])
    assert t["aborted"].tolist() == [1, 0] and t["timeout"].tolist() == [0, 1]


def test_rule_interpolates_the_bracketing_pair():
    # AV 0.70 at 0.3, 0.80 at 0.4: 0.76 lies 60 % of the way -> 0.36
    t = pd.DataFrame({"value": [0.2, 0.3, 0.4], "av_mps": [0.55, 0.70, 0.80]})
    assert apply_rule(t, 0.76) == (0.36, True)
    assert apply_rule(pd.DataFrame({"value": [0.2, 0.3], "av_mps": [0.50, 0.60]}), 0.76) == (0.3, False)
    assert apply_rule(pd.DataFrame({"value": [0.2, 0.3], "av_mps": [math.nan, 0.76]}), 0.76) == (0.3, False)
    with pytest.raises(ValueError, match="no successful run"):
        apply_rule(pd.DataFrame({"value": [0.2], "av_mps": [math.nan]}), 0.76)


def test_unknown_key_is_a_one_line_error():
    with pytest.raises(ValueError, match="no run sets controller.mppi.noise_std.0"):
        per_value(pd.DataFrame({"status": ["success"], "av_mps": [0.5]}), "controller.mppi.noise_std.0")
