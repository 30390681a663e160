"""Bad input: a folder that is not a run, a truncated log -> one line naming what is missing, exit 2."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from viewer.data import RunFolderError, load_run

ROOT = Path(__file__).resolve().parents[2]


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _rewrite_record(run: Path, edit) -> None:
    """Load run/record.npz, let ``edit`` change the dict of arrays, save it back."""
    with np.load(run / "record.npz") as z:
        arrays = {k: z[k] for k in z.files}
    edit(arrays)
    np.savez_compressed(run / "record.npz", **arrays)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "viewer.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)


def test_cli_rejects_a_folder_that_is_not_a_run(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    res = _cli(str(tmp_path))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "not a run folder" in lines[0] and "episode.json" in lines[0]


def test_cli_rejects_a_missing_folder(tmp_path):
    res = _cli(str(tmp_path / "nope"))
    assert res.returncode == 2 and "no such folder" in res.stderr and len(res.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("name", ["episode.json", "record.npz", "steps.parquet"])
def test_missing_file_is_named(synth_run_dir, tmp_path, name):
    run = _copy(synth_run_dir, tmp_path / "run")
    (run / name).unlink()
    with pytest.raises(RunFolderError, match=f"missing {name}"):
        load_run(run)


def test_truncated_record_npz(synth_run_dir, tmp_path):
    run = _copy(synth_run_dir, tmp_path / "run")
    data = (run / "record.npz").read_bytes()
    (run / "record.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(RunFolderError, match="record.npz: unreadable or truncated"):
        load_run(run)
    res = _cli(str(run))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "record.npz" in res.stderr


def test_truncated_parquet(synth_run_dir, tmp_path):
    run = _copy(synth_run_dir, tmp_path / "run")
    data = (run / "steps.parquet").read_bytes()
    (run / "steps.parquet").write_bytes(data[:100])
    with pytest.raises(RunFolderError, match="steps.parquet: unreadable or truncated"):
        load_run(run)


def test_record_shorter_than_steps_is_a_truncated_log(synth_run_dir, tmp_path):
    run = _copy(synth_run_dir, tmp_path / "run")

    def cut(arrays):
        for k in ("step_t", "robot_pose", "est_pose", "est_cov", "ped_pos"):
            arrays[k] = arrays[k][:50]

    _rewrite_record(run, cut)
    with pytest.raises(RunFolderError, match=r"truncated log \(50 steps in record.npz, 80 in steps.parquet\)"):
        load_run(run)


def test_missing_array_is_named(synth_run_dir, tmp_path):
    run = _copy(synth_run_dir, tmp_path / "run")
    _rewrite_record(run, lambda arrays: [arrays.pop(k) for k in ("tube_cov", "weights")])
    with pytest.raises(RunFolderError, match="missing arrays weights, tube_cov"):
        load_run(run)


def test_wrong_shape_is_named(synth_run_dir, tmp_path):
    run = _copy(synth_run_dir, tmp_path / "run")
    _rewrite_record(run, lambda arrays: arrays.update(tube_mean=arrays["tube_mean"][:, :, :5]))
    with pytest.raises(RunFolderError, match="array tube_mean has shape"):
        load_run(run)


def test_error_message_is_one_line(tmp_path):
    (tmp_path / "steps.parquet").write_text("garbage")
    with pytest.raises(RunFolderError) as info:
        load_run(tmp_path)
    assert "\n" not in str(info.value) and "missing episode.json, record.npz" in str(info.value)


def test_cli_unknown_layer(synth_run_dir):
    res = _cli(str(synth_run_dir), "--hide", "bogus", "--export", "/dev/null")
    assert res.returncode == 2 and "unknown layer 'bogus'" in res.stderr


def test_a_sweep_folder_points_to_its_runs(synth_run_dir, tmp_path):
    _copy(synth_run_dir, tmp_path / "sweep" / "seed=0")
    with pytest.raises(RunFolderError, match=r"not a run folder .*holds 1 run folders, e.g. .*seed=0"):
        load_run(tmp_path / "sweep")


def test_a_failed_run_says_so(tmp_path):
    import json

    (tmp_path / "episode.json").write_text(json.dumps({"outcome": "failed", "success": False,
                                                       "error": "RuntimeError: CUDA error\nsecond line"}))
    (tmp_path / "error.txt").write_text("Traceback ...")
    with pytest.raises(RunFolderError) as info:
        load_run(tmp_path)
    msg = str(info.value)
    assert "the run failed" in msg and "RuntimeError: CUDA error" in msg and "\n" not in msg


def test_a_record_copied_from_another_run_is_refused(synth_run_dir, tmp_path):
    """Each file carries the episode's run id; a record.npz from another run is a one-line error."""
    from viewer_synth import write_synthetic_run

    run = _copy(synth_run_dir, tmp_path / "run")
    other = write_synthetic_run(tmp_path / "other", n_steps=80, n_peds=5, K=48, R=12, T=20, run_id="another-run")
    shutil.copy(other / "record.npz", run / "record.npz")  # same shapes: only the id tells them apart
    with pytest.raises(RunFolderError, match=r"record.npz: belongs to another run \(run id another-run, "
                                             r"episode.json has synthetic-run-0\)"):
        load_run(run)
    res = _cli(str(run))
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "belongs to another run" in res.stderr


def test_runs_from_before_run_ids_still_load(tmp_path):
    from viewer_synth import write_synthetic_run

    assert load_run(write_synthetic_run(tmp_path / "old", n_steps=20, n_peds=2, K=8, R=4, T=10, run_id=None)).n_steps == 20


@pytest.mark.parametrize("port", ["0", "70000", "-1"])
def test_a_port_outside_the_range_is_one_line(synth_run_dir, port):
    res = _cli(str(synth_run_dir), "--port", port)
    assert res.returncode == 2 and res.stderr.strip() == f"ducct-view: error: --port {port} is outside 1-65535"


def test_live_port_outside_the_range_is_refused_before_the_run(tmp_path):
    res = subprocess.run([sys.executable, "-m", "sim.harness.app", "viewer.live=true", "viewer.port=70000",
                          f"hydra.run.dir={tmp_path / 'run'}"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr.strip() == "ducct-run: error: viewer.port must be in 1-65535, got 70000"
    assert not (tmp_path / "run" / "episode.json").exists()


def test_servers_bind_this_machine_only_by_default():
    import inspect

    from viewer.app import ReplayApp
    from viewer.cli import parse_args
    from viewer.live import LiveViewer

    from sim.harness.schema import ViewerConfig

    assert parse_args(["x"]).host == "127.0.0.1" and ViewerConfig().host == "127.0.0.1"
    for cls in (ReplayApp, LiveViewer):
        assert inspect.signature(cls).parameters["host"].default == "127.0.0.1"
