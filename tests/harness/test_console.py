"""ducct-run's console (issue 31 §4): the single run's table has units and keeps the run
folder on one line; a sweep job is one line; -v is ours (Hydra never sees it)."""

from __future__ import annotations

import os
from pathlib import Path

from sim.harness import app

SUMMARY = {"outcome": "success", "td_s": 42.125, "av_mps": 0.8, "cr_pct": 0.0, "sf": 12.5, "apr": 0.0017,
           "brier": 0.00031, "log_loss": 0.0123, "nees_loc_mean": 1.93, "nees_pred_mean": float("nan"),
           "cycle_ms_median": 9.25}


def test_the_single_run_table_has_units_and_the_folder_on_one_line():
    folder = Path("/very/long/" + "nested_" * 30 + "run")  # longer than any terminal
    lines = app.summary_lines(SUMMARY, folder)
    assert lines[0] == f"run: {folder}"  # printed as is: never wrapped or cut by a table renderer
    rows = {line.rsplit(None, 1)[0].strip(): line.rsplit(None, 1)[1] for line in lines[1:]}
    assert rows["TD [s]"] == "42.12" and rows["AV [m/s]"] == "0.80" and rows["CR [%]"] == "0.00"
    assert rows["APR [%]"] == "0.0017"  # a percentage, never rounded to 0.00
    assert rows["BS [1]"] == "0.00031" and rows["LL [nats]"] == "0.0123"
    assert rows["NEES pred, mean [1]"] == "—" and rows["cycle, median [ms]"] == "9.25"
    assert rows["outcome"] == "success"
    assert len({len(line) for line in lines[1:]}) == 1  # one column of right-aligned values


def test_a_sweep_job_is_one_line_with_units():
    line = app.job_line(SUMMARY, "success", ["controller=ducct", "seed=1"], Path("multirun/smoke/3"))
    assert line == "success  controller=ducct seed=1  TD 42.12 s  CR 0.00 %  APR 0.0017 %  -> multirun/smoke/3"
    assert "\n" not in app.job_line(None, "skip (complete)", [], Path("x"))


def test_progress_counts_this_sweep_and_gives_no_eta_before_a_job_ran(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("DUCCT_SWEEP_TOTAL", "3")
    monkeypatch.setenv("DUCCT_SWEEP_START", "1000.0")
    monkeypatch.setattr(app.time, "time", lambda: 1000.0 + 120.0)  # 2 min after the start
    app.report_sweep_progress(tmp_path, "skipped", "skip (complete)  seed=0")
    app.report_sweep_progress(tmp_path, "success", "success  seed=1")
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "[1/3] skip (complete)  seed=0  (2.0 min)"  # nothing ran yet: no ETA
    assert out[1] == "[2/3] success  seed=1  (2.0 min, ETA 2.0 min)"  # 1 run in 2 min, 1 left


def test_verbose_flag_is_taken_off_before_hydra(monkeypatch):
    seen = {}
    monkeypatch.setattr(app, "_task", lambda: seen.update(argv=list(app.sys.argv)))
    monkeypatch.setattr(app, "validate_overrides", lambda ovs, dirs=(): None)
    monkeypatch.setattr(app, "sweep_size", lambda ovs: 4)
    monkeypatch.delenv("DUCCT_VERBOSE", raising=False)  # main sets these three; monkeypatch undoes them
    monkeypatch.setenv("DUCCT_SWEEP_TOTAL", "")
    monkeypatch.setenv("DUCCT_SWEEP_START", "")
    monkeypatch.setattr(app.sys, "argv", ["ducct-run", "-m", "-v", "experiment=smoke"])
    app.main()
    assert seen["argv"] == ["ducct-run", "-m", "experiment=smoke"] and os.environ["DUCCT_VERBOSE"] == "1"
    assert app.verbose()
