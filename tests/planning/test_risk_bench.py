"""ducct-bench runs end to end on a tiny matrix and writes one JSON record per row
(no timing assertions: wall-clock numbers only come from the benchmark itself)."""

import json

import torch

from sim.harness.bench import format_table, main


def test_bench_tiny_matrix_writes_rows(tmp_path, capsys):
    out = tmp_path / "bench.json"
    n = torch.get_num_threads()
    try:
        rc = main(["--controllers", "vanilla,ducct", "--estimators", "grid,mc", "--models", "paper,exact", "--K", "8",
                   "--peds", "3", "--cycles", "1", "--warmup", "0", "--mc-cycles", "1", "--threads", "1",
                   "--devices", "cpu", "--json", str(out)])
    finally:
        torch.set_num_threads(n)
    assert rc == 0
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert [(r["controller"], r["estimator"], r["model"]) for r in rows] == [
        ("vanilla", "-", "-"), ("ducct", "grid", "paper"), ("ducct", "mc", "paper"), ("ducct", "-", "exact")]
    for r in rows:
        assert {"controller", "estimator", "K", "T", "n_peds", "n_mc", "device", "median_ms", "p95_ms"} <= set(r)
        assert r["K"] == 8 and r["T"] == 40 and r["n_peds"] == 3 and r["median_ms"] > 0
    assert rows[2]["n_mc"] == 20000 and rows[1]["n_mc"] == 0
    # the grid and mc rows share the grid-vs-mc comparison of the mc row's cycle
    assert rows[1]["grid_mc_z_mean"] == rows[2]["grid_mc_z_mean"] and 0 <= rows[2]["grid_mc_within_3se"] <= 1
    printed = capsys.readouterr().out
    assert "grid_mc_z_mean" in printed and printed.count("ducct") >= 3
    assert format_table(rows).splitlines()[0].split()[0] == "controller"


def test_bench_bad_option_is_an_error(capsys):
    assert main(["--controllers", "nope"]) == 2
    assert "bad option value nope" in capsys.readouterr().err
