"""Issue 13 §2: a resume reuses a run only when its stored config hash is the job's."""

import json
import subprocess
import sys
from pathlib import Path

from sim.harness.app import completed_summary

EXE = Path(sys.executable).with_name("ducct-run")
COMMON = ["controller=vanilla", "scenario=c3p3", "seed=0", "controller.mppi.K=32", "episode.time_limit_s=0.3"]


def test_completed_summary_needs_the_same_hash(tmp_path):
    (tmp_path / "episode.json").write_text(json.dumps({"outcome": "timeout", "success": False, "config_hash": "a"}))
    assert completed_summary(tmp_path, "a") is not None
    assert completed_summary(tmp_path, "b") is None
    assert completed_summary(tmp_path, None) is None
    (tmp_path / "episode.json").write_text(json.dumps({"outcome": "timeout", "success": False}))  # no hash: rerun
    assert completed_summary(tmp_path, "a") is None
    # an aborted run (Nav2's FollowPath abort) is finished too; a crashed one is not
    (tmp_path / "episode.json").write_text(json.dumps({"outcome": "aborted", "success": False, "config_hash": "a"}))
    assert completed_summary(tmp_path, "a") is not None
    (tmp_path / "episode.json").write_text(json.dumps({"outcome": "failed", "success": False, "config_hash": "a"}))
    assert completed_summary(tmp_path, "a") is None


def _sweep(preset, sweep_dir):
    res = subprocess.run([str(EXE), "-m", f"experiment={preset}", *COMMON, f"hydra.sweep.dir={sweep_dir}"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout


def test_smoke_then_baseline_into_one_folder_reruns(tmp_path):
    """The issue's case: a smoke sweep into D, then a baseline sweep into D must not skip
    (same job folder, other setup: the smoke goal is x = 7 m, the baseline's 38 m)."""
    out = _sweep("smoke", tmp_path)
    assert "skip (complete)" not in out
    (run,) = [p.parent for p in tmp_path.glob("*/episode.json")]
    smoke_hash = json.loads((run / "episode.json").read_text())["config_hash"]
    out = _sweep("baseline", tmp_path)
    assert "skip (complete)" not in out and "rerun" in out
    summary = json.loads((run / "episode.json").read_text())
    assert summary["config_hash"] != smoke_hash
    out = _sweep("baseline", tmp_path)  # the same command again: now it is complete
    assert "skip (complete)" in out
