"""docs/extending.md's three worked examples, run as a user runs them.

The examples (docs/examples/: the package ``my_ext`` and its config folder ``conf``) are
copied into a temporary folder outside the repository, which the episodes' PYTHONPATH
names (the test process's own PYTHONPATH, empty in CI, is kept after it, so a checkout
that is not the installed one tests itself). Each example runs twice, selected by
``_target_`` on the command line and by a yaml of the user's (``--config-dir``); every
run folder is read by ``ducct-report`` and by the viewer's loader and scene builder.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "docs" / "examples"
SHORT = ["localization=ground_truth", "episode.time_limit_s=2"]  # a few simulated seconds each

# (name, overrides): the commands docs/extending.md shows, with SHORT appended
RUNS = {
    "straight_cli": ["controller._target_=my_ext.straight.StraightToGoal", "+controller.speed=0.6"],
    "straight_yaml": ["--config-dir", "{user}/conf", "controller=straight"],
    "cv_cli": ["controller=dra", "prediction._target_=my_ext.cv_predictor.ConstantVelocityPredictor",
               "+prediction.sigma_rate=0.5"],
    "cv_yaml": ["--config-dir", "{user}/conf", "controller=dra", "prediction=cv"],
    "critic_cli": ["controller=vanilla", "+controller.critics.centre_line={_target_: my_ext.critics.CentreLine, "
                                         "weight: 2.0}"],
    "critic_yaml": ["--config-dir", "{user}/conf", "controller=vanilla_centre"],
}


def _env(user: Path) -> dict:
    inherited = os.environ.get("PYTHONPATH", "")
    return {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(user), inherited) if p)}


def _run(args: list[str], user: Path, cwd: Path, timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], cwd=cwd, env=_env(user), capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every example's run folder, from a folder outside the repository."""
    base = tmp_path_factory.mktemp("user_project")
    user = base / "user"
    shutil.copytree(EXAMPLES, user)
    out = {}
    for name, ovs in RUNS.items():
        args = [a.replace("{user}", str(user)) for a in ovs] + SHORT + [f"hydra.run.dir={base / 'runs' / name}"]
        res = _run(["-m", "sim.harness.app", *args], user, base)
        assert res.returncode == 0, f"{name}: {res.stderr[-2000:]}"
        out[name] = base / "runs" / name
    return {"base": base, "user": user, "dirs": out}


def _steps(run_dir: Path) -> pd.DataFrame:
    return pd.read_parquet(run_dir / "steps.parquet")


@pytest.mark.parametrize("name", list(RUNS))
def test_every_example_writes_a_run_the_viewer_reads(runs, name):
    from viewer.data import load_run
    from viewer.scene import ViewOptions, build_frame

    run_dir = runs["dirs"][name]
    assert json.loads((run_dir / "episode.json").read_text())["outcome"] in ("success", "timeout")
    run = load_run(run_dir)
    assert run.n_steps == 40 and run.n_cycles == 20
    frame = build_frame(run.snapshot(run.n_steps - 1), run.info, ViewOptions())
    assert frame.status["step"] == run.n_steps - 1


def test_report_reads_every_example(runs):
    res = _run(["-m", "sim.harness.report.cli", str(runs["base"] / "runs"), "--out", str(runs["base"] / "rep"),
                "--no-figures"], runs["user"], runs["base"])
    assert res.returncode == 0, res.stderr[-2000:]
    summary = pd.read_csv(runs["base"] / "rep" / "summary.csv")
    assert sorted(Path(d).name for d in summary["run_dir"]) == sorted(RUNS)
    assert set(summary["status"]) <= {"success", "timeout"}
    one = _run(["-m", "sim.harness.report.cli", str(runs["dirs"]["straight_yaml"]), "--out",
                str(runs["base"] / "rep_one")], runs["user"], runs["base"])
    assert one.returncode == 0, one.stderr[-2000:]
    assert "| outcome |" in (runs["base"] / "rep_one" / "run.md").read_text()


@pytest.mark.parametrize("name,speed", [("straight_cli", 0.6), ("straight_yaml", 0.7)])
def test_straight_controller_runs_its_law_without_rollouts(runs, name, speed):
    run_dir = runs["dirs"][name]
    cfg = (run_dir / ".hydra" / "config.yaml").read_text()
    assert "_target_: my_ext.straight.StraightToGoal" in cfg
    steps = _steps(run_dir)
    # ground truth: the belief is the start pose (2, 3, 0), facing the goal (38, 3): v = speed, w = 0
    assert steps["v_cmd"].iloc[0] == pytest.approx(speed, abs=1e-12)
    assert steps["w_cmd"].iloc[0] == pytest.approx(0.0, abs=1e-12)
    assert not [c for c in steps.columns if c.startswith("cost_")]  # no critics
    assert steps["p_hat"].isna().all()  # no risk
    rec = np.load(run_dir / "record.npz")
    assert rec["rollouts"].shape[1] == 0 and rec["critic_costs"].shape[1:] == (0, 0)
    # the plan: the command law rolled out from the belief mean; straight along y = 3 here
    assert np.allclose(rec["nominal"][0, :, 1], 3.0, atol=1e-6)


@pytest.mark.parametrize("name,rate", [("cv_cli", 0.5), ("cv_yaml", 0.3)])
def test_cv_predictor_tube_is_what_the_planner_used(runs, name, rate):
    rec = np.load(runs["dirs"][name] / "record.npz")
    has = rec["tube_ids"] >= 0  # (C, P)
    c, p = map(int, np.argwhere(has)[0])
    t = 0.05 * np.arange(1, rec["tube_cov"].shape[2] + 1)
    want = (0.1 + rate * t) ** 2  # hand-computed: (sigma0 + sigma_rate t)^2 on both axes, no correlation
    cov = rec["tube_cov"][c, p]
    assert np.allclose(cov[:, 0, 0], want, rtol=1e-6) and np.allclose(cov[:, 1, 1], want, rtol=1e-6)
    assert np.all(cov[:, 0, 1] == 0)
    mean = rec["tube_mean"][c, p]  # constant velocity: equal steps along the horizon
    assert np.allclose(np.diff(mean, n=2, axis=0), 0.0, atol=1e-4)
    assert _steps(runs["dirs"][name])["p_hat"].notna().any()  # DRA's risk critic scored with it


@pytest.mark.parametrize("name", ["critic_cli", "critic_yaml"])
def test_user_critic_is_scored_and_logged(runs, name):
    steps = _steps(runs["dirs"][name])
    cost = steps["cost_centre_line"].to_numpy()
    assert np.isfinite(cost).all() and (cost >= 0).all() and cost.max() > 0
    assert "centre_line_ms" in steps.columns


@pytest.mark.parametrize("override,needle", [
    ("controller._target_=my_ext.nowhere.Planner", "controller._target_: cannot import 'my_ext.nowhere.Planner'"),
    ("prediction._target_=my_ext.straight.StraightToGoal", "prediction._target_: my_ext.straight.StraightToGoal "
                                                             "is not a Predictor: it lacks predict, set_cov_scale"),
])
def test_bad_target_is_one_line_and_exit_2_before_anything_is_written(tmp_path, override, needle):
    user = tmp_path / "user"
    shutil.copytree(EXAMPLES, user)
    res = _run(["-m", "sim.harness.app", override, f"hydra.run.dir={tmp_path}/run"], user, tmp_path, timeout=120)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert lines[0].startswith("ducct-run: error:") and needle in lines[0]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("overrides,needle", [
    (["navigator._target_=my_ext.straight.StraightToGoal"],
     "navigator._target_: my_ext.straight.StraightToGoal is not a Navigator: it lacks tick, plan_log, summary"),
    (["+controller.critics.c={_target_: my_ext.cv_predictor.CvConfig}"],
     "controller.critics.c._target_: my_ext.cv_predictor.CvConfig is not a critic"),
    (["controller._target_=my_ext.straight.StraightToGoal", "+controller.sped=1"],
     "unknown key +controller.sped (did you mean speed?)"),  # a user's keys are checked as ours are
    (["controller._target_=my_ext.straight.StraightToGoal", "+controller.speed=-1"], "controller.speed must be > 0"),
    (["prediction._target_=my_ext.cv_predictor.ConstantVelocityPredictor", "+prediction.sigma0=abc"],
     "could not be converted to Float"),
])
def test_a_users_component_gets_our_validation(monkeypatch, overrides, needle):
    from sim.harness.app import validate_overrides

    monkeypatch.syspath_prepend(str(EXAMPLES))
    err = validate_overrides(overrides)
    assert err is not None and needle in err and "\n" not in err


def test_extending_md_shows_the_files_and_the_commands_this_test_runs():
    md = (REPO / "docs" / "extending.md").read_text()
    for f in ("my_ext/straight.py", "my_ext/cv_predictor.py", "my_ext/critics.py", "conf/controller/straight.yaml",
              "conf/prediction/cv.yaml", "conf/controller/vanilla_centre.yaml"):
        assert (EXAMPLES / f).read_text().rstrip("\n") in md, f
    for name, ovs in RUNS.items():
        assert f"hydra.run.dir=runs/{name}" in md
        for arg in ovs:
            assert arg.replace("{user}/conf", "conf") in md, (name, arg)
    assert " ".join(SHORT) in md
