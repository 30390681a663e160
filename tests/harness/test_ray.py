"""Hydra's Ray launcher against a Ray head this test starts on 127.0.0.1 itself.

Needs the optional extra (``pip install -e '.[ray]'``); marked slow (a Ray head takes
~20 s to start on a 2-core machine): ``pytest -m ray``. Checks: the smoke sweep runs
through the cluster by address (no object_store_memory injected, hydra #2893), every
run is complete, its steps.parquet equals the joblib launcher's apart from the timing
columns, and a second invocation resumes (skips every complete run).
"""

import json
import os
import secrets
import socket
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

pytest.importorskip("ray")
pytest.importorskip("hydra_plugins.hydra_ray_launcher")

pytestmark = [pytest.mark.slow, pytest.mark.ray]

BIN = Path(sys.executable).parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def ray_head(tmp_path):
    """A local Ray head on 127.0.0.1 with a fresh auth token; stopped afterwards."""
    token = tmp_path / "ray_token"
    token.write_text(secrets.token_hex(32))
    # RAY_DEDUP_LOGS=0: Ray would fold the workers' identical "skip (complete)" lines into one
    env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(token), "RAY_USAGE_STATS_ENABLED": "0", "RAY_DEDUP_LOGS": "0"}
    port = _free_port()
    start = subprocess.run([str(BIN / "ray"), "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1",
                            "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats"],
                           env=env, capture_output=True, text=True, timeout=180)
    assert start.returncode == 0, start.stderr[-2000:]
    try:
        yield f"127.0.0.1:{port}", env
    finally:
        subprocess.run([str(BIN / "ray"), "stop", "--force"], env=env, capture_output=True, timeout=120)


def _sweep(args, env, timeout=900):
    res = subprocess.run([str(BIN / "ducct-run"), "-m", "experiment=smoke", *args], env=env, capture_output=True,
                         text=True, timeout=timeout)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    return res.stdout + res.stderr


def test_smoke_sweep_on_a_ray_cluster_equals_joblib_and_resumes(ray_head, tmp_path):
    address, env = ray_head
    _sweep([f"hydra.sweep.dir={tmp_path / 'joblib'}", "hydra.launcher.n_jobs=2"], env)
    ray_args = [f"hydra.sweep.dir={tmp_path / 'ray'}", "hydra/launcher=ray", f"hydra.launcher.ray.init.address={address}"]
    out = _sweep(ray_args, env)
    assert "Connecting to existing Ray cluster" in out
    runs = sorted((tmp_path / "ray").glob("controller=*"))
    assert len(runs) == 4
    for run in runs:
        assert json.loads((run / "episode.json").read_text())["outcome"] == "success"
        a = pd.read_parquet(run / "steps.parquet")
        b = pd.read_parquet(tmp_path / "joblib" / run.name / "steps.parquet")
        cols = [c for c in a.columns if not c.endswith("_ms")]
        pd.testing.assert_frame_equal(a[cols], b[cols])
    # resume: every run is skipped as complete, and its files are left as they were
    written = {f: f.stat().st_mtime_ns for run in runs for f in (run / "episode.json", run / "steps.parquet")}
    assert _sweep(ray_args, env).count("skip (complete)") == 4
    assert {f: f.stat().st_mtime_ns for f in written} == written
