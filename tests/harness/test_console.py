"""ducct-run's console (issue 31 §4): the single run's table has units and keeps the run
folder on one line; a sweep job is one line; -v is ours (Hydra never sees it); a resumed
sweep skips a finished job without importing torch or the components."""

from __future__ import annotations

import json
import os
import subprocess
import sys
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
    monkeypatch.setenv("DUCCT_VERBOSE", "")  # main sets these three; monkeypatch undoes them (delenv of an unset one would not)
    monkeypatch.setenv("DUCCT_SWEEP_TOTAL", "")
    monkeypatch.setenv("DUCCT_SWEEP_START", "")
    monkeypatch.setattr(app.sys, "argv", ["ducct-run", "-m", "-v", "experiment=smoke"])
    app.main()
    assert seen["argv"] == ["ducct-run", "-m", "experiment=smoke"] and os.environ["DUCCT_VERBOSE"] == "1"
    assert app.verbose()


LIGHT_WORKER = """
import pickle, sys
from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
state, cfg, task_cfg, run = pickle.load(open(sys.argv[1], "rb"))  # what a launcher's worker unpickles
Singleton.set_state(state)
HydraConfig.instance().set_config(cfg)
from sim.harness import app
ok = app._task.__wrapped__(task_cfg)  # the job, as Hydra's run_job calls it
heavy = sorted(m for m in sys.modules if m == "torch" or m.startswith(("ducct", "sim.harness.schema")))
print("ok" if ok else "not skipped", "heavy:", ",".join(heavy) or "none")
"""


def test_a_resumed_job_is_skipped_without_importing_torch_or_the_components(tmp_path):
    """Issue 31 §4: a finished job of a resumed sweep is recognised (its episode.json and
    config hash) in a worker that never imports torch or the ducct components; they load
    only for a job that runs. The job's config and Hydra's state travel pickled, as the
    joblib and submitit launchers send them."""
    import cloudpickle
    from hydra import compose, initialize_config_dir
    from hydra.core.singleton import Singleton
    from omegaconf import open_dict

    from sim.harness.runfolder import EPISODE

    app.register_configs()
    run = tmp_path / "controller=vanilla,seed=0"
    run.mkdir()
    with initialize_config_dir(config_dir=str(app.CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["controller=vanilla", "localization=ground_truth"],
                      return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(run)
    task_cfg = cfg.copy()
    with open_dict(task_cfg):
        del task_cfg["hydra"]
    summary = {"outcome": "success", "success": True, "config_hash": app.config_hash(task_cfg)}
    (run / EPISODE).write_text(json.dumps(summary))
    job = tmp_path / "job.pkl"
    job.write_bytes(cloudpickle.dumps((Singleton.get_state(), cfg, task_cfg, run)))
    res = subprocess.run([sys.executable, "-c", LIGHT_WORKER, str(job)], capture_output=True, text=True,
                         timeout=300, env={**os.environ, "DUCCT_SWEEP_TOTAL": ""})
    assert res.returncode == 0, res.stderr[-3000:]
    assert f"skip (complete): {run}" in res.stdout  # the stored hash is the job's: the same targets stripped
    assert res.stdout.strip().endswith("ok heavy: none"), res.stdout
