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
    captured = capsys.readouterr()
    heads = next(line for line in captured.out.splitlines() if line.startswith("run ") and "tracking" in line).split()
    assert heads.index("tracking") < heads.index("online") < heads.index("prediction")
    assert "{" not in captured.err  # JSON only in the --json file; stderr has one progress line per row
    assert captured.err.strip().splitlines()[0].startswith("ducct-bench: [1/1] ducct/c3p3: rtf ")


def test_online_column_only_when_some_row_has_it():
    base = {"controller": "ducct", "scenario": "c3p3", "sim_s": 1.0, "rtf": 1.0, "ms_step": 50.0, "core_Msteps": 1.0,
            "tracking_mean_ms": 1.0}

    def stage_table(rows):
        lines = format_rows(rows).splitlines()
        i = next(i for i, line in enumerate(lines) if line.startswith("run ") and "tracking" in line)
        return lines[i].split(), lines[i + 2:i + 2 + len(rows)]

    assert "online" not in stage_table([base])[0]
    heads, body = stage_table([base, {**base, "online_mean_ms": 0.42}])
    assert "online" in heads and "0.42" in body[1] and "0.42" not in body[0]


STAGE_MEANS = {"localization": 3.0, "tracking": 1.0, "online": 0.5, "prediction": 0.5, "consistency": 0.25,
               "controller": 20.0, "physics": 4.0, "sensors": 3.0, "other": 1.0}  # sum 33.25


def _row(controller: str, **extra) -> dict:
    """A bench row as episode_row builds it, critics included (long names: the widest table)."""
    row = {"controller": controller, "scenario": "c9p9", "sim_s": 20.0, "rtf": 1.5, "ms_step": 33.5, "core_Msteps": 1.2,
           "warmup_s": 2.1, "K": 400, "T": 40}
    row.update({f"{k}_mean_ms": v for k, v in STAGE_MEANS.items()})
    row.update({f"{k}_ms": v - 0.1 for k, v in STAGE_MEANS.items()})  # medians: never summed
    critics = ("constraint", "costmap", "goal", "goal_angle", "path_align", "path_angle", "path_follow",
               "prefer_forward", "risk", "obstacles_far_away")
    row.update({f"ctrl.{k}_mean_ms": 0.5 for k in ("weights", "rollout", "tube", *critics)})
    return {**row, **extra}


def test_the_table_fits_120_columns_stages_in_pipeline_order_with_unaccounted():
    from sim.harness.bench_episodes import STAGES, WIDTH, unaccounted_ms

    wide = format_rows([_row("vanilla"), _row("ducct", scenario="a_long_user_scenario_name")])
    assert WIDTH == 120 and max(len(line) for line in wide.splitlines()) <= 120, wide  # split into blocks
    rows = [_row("vanilla"), _row("ducct")]
    text = format_rows(rows)
    assert max(len(line) for line in text.splitlines()) <= 120, text
    lines = text.splitlines()
    stage_head = next(line for line in lines if line.startswith("run ") and "localization" in line).split()
    assert stage_head[1:] == [*STAGES, "unaccounted"]  # pipeline order, online included (a row has it)
    assert STAGES.index("localization") < STAGES.index("prediction") < STAGES.index("controller") \
        < STAGES.index("physics") < STAGES.index("sensors")
    assert abs(unaccounted_ms(rows[0]) - 0.25) < 1e-12  # 33.5 - 33.25: the means add up, medians are not used
    row_line = next(line for line in lines[lines.index(next(x for x in lines if x.startswith("run ") and
                                                              "localization" in x)):] if line.startswith("vanilla/"))
    assert row_line.split()[-1] == "0.25" and row_line.split()[1] == "3.00"
    ctrl_heads = [line.split() for line in lines if line.startswith("run ") and "tube" in line][0]
    assert ctrl_heads[1:3] == ["tube", "rollout"]  # the controller's stages in its order; weights after the critics
    assert "weights" in text.split("tube", 1)[1]
    blocks = [line for line in lines if line.startswith("run ") and "weights" in line]
    assert blocks and blocks[0].split()[-1] == "controller"


def test_fixed_width_splits_wide_tables_into_blocks_repeating_the_key():
    from sim.harness.bench_episodes import fixed_width

    heads = ["run", *(f"col{i:02d}" for i in range(30))]
    text = fixed_width(heads, [["r1", *("1.00" for _ in range(30))]], width=60)
    lines = text.splitlines()
    assert max(len(line) for line in lines) <= 60
    assert sum(line.startswith("run") for line in lines) == 4  # 7 columns of 7 + the key per block: 30 -> 5, 5, ...
    assert " ".join(lines).count("col") == 30  # every column once
