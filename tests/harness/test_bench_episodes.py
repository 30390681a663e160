"""ducct-bench --episodes: the online-calibration stage (no timing assertions: wall-clock
numbers only come from the benchmark itself)."""

import json

import torch

from sim.harness.bench import main
from sim.harness.bench_episodes import format_rows


def test_episode_bench_reports_the_online_stage(tmp_path, capsys):
    out = tmp_path / "ep.json"
    n = torch.get_num_threads()
    try:  # 5 control steps of a small DUCCT with tube ACI + CDT
        rc = main(["--episodes", "--controllers", "ducct", "--scenarios", "c3p3", "--sim-s", "0.25",
                   "--override", "calibration/online=aci_cdt", "--override", "controller.mppi.K=16",
                   "--json", str(out)])
    finally:
        torch.set_num_threads(n)
    assert rc == 0
    (row,) = [json.loads(line) for line in out.read_text().splitlines()]
    assert row["online_ms"] >= 0 and row["K"] == 16
    assert row["sim_s"] == 0.25 and row["warmup_s"] > 0  # the timed episode is whole; an eager warm-up ran first
    assert {"physics_ms", "tracking_ms", "prediction_ms", "controller_ms", "other_ms"} <= set(row)
    heads = capsys.readouterr().out.splitlines()[1].split()
    assert heads.index("tracking") < heads.index("online") < heads.index("prediction")


def test_online_column_only_when_some_row_has_it():
    base = {"controller": "ducct", "scenario": "c3p3", "sim_s": 1.0, "rtf": 1.0, "ms_step": 50.0, "core_Msteps": 1.0}
    assert "online" not in format_rows([base]).splitlines()[0].split()
    text = format_rows([base, {**base, "online_ms": 0.42}]).splitlines()
    assert "online" in text[0].split() and "0.42" in text[3]
