"""Sweeps through Hydra's launchers, resume, the report on a real sweep, and reproducing a
run from its folder alone."""

import re
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd

EXE = Path(sys.executable).with_name("ducct-run")
REPORT = Path(sys.executable).with_name("ducct-report")


def _run(args, timeout=600):
    res = subprocess.run([str(EXE), *args], capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    return res


def _episodes(sweep: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in sweep.glob("*/episode.json")}


def test_smoke_sweep_joblib_two_workers_resume_and_report(tmp_path):
    sweep = tmp_path / "smoke"
    args = ["-m", "experiment=smoke", f"hydra.sweep.dir={sweep}", "hydra.launcher.n_jobs=2"]
    res = _run(args)
    eps = _episodes(sweep)
    # 2 controllers x 2 seeds, one folder each, named by their overrides
    assert len(eps) == 4, sorted(eps)
    assert all(e["outcome"] == "success" and 40 < e["n_steps"] < 600 for e in eps.values()), {k: (e["outcome"], e["n_steps"]) for k, e in eps.items()}
    assert {(e["seed"]) for e in eps.values()} == {0, 1}
    assert any(name.startswith("controller=ducct") for name in eps)
    lines = [line for line in res.stdout.splitlines() if re.match(r"\[\d+/\d+\] ", line)]  # one line per finished job (Hydra's own log lines start with "[" too)
    assert len(lines) == 4 and lines[-1].startswith("[4/4] success "), res.stdout
    assert all(" TD " in line and " s  CR " in line for line in lines), lines
    assert all((" %  APR " in line) == ("controller=ducct" in line) for line in lines), lines  # APR only with a risk
    assert "TD [s]" not in res.stdout  # the per-job table only with -v

    # resume: a second identical command skips every finished run and rewrites nothing
    mtimes = {p: p.stat().st_mtime_ns for p in sweep.glob("*/steps.parquet")}
    res = _run(args)
    assert (res.stdout + res.stderr).count("skip (complete)") == 4
    assert "[4/4] skip (complete)" in res.stdout and "ETA" not in res.stdout  # counts this sweep only; none ran
    assert mtimes == {p: p.stat().st_mtime_ns for p in sweep.glob("*/steps.parquet")}

    # an interrupted run (no episode.json) is rerun, the others still skipped
    victim = next(sweep.glob("controller=vanilla*seed=1*"))
    (victim / "episode.json").unlink()
    res = _run(args)
    assert (res.stdout + res.stderr).count("skip (complete)") == 3
    assert (victim / "episode.json").exists()

    # the report on the real sweep
    rep = subprocess.run([str(REPORT), str(sweep)], capture_output=True, text=True, timeout=300)
    assert rep.returncode == 0, rep.stderr[-2000:]
    out = sweep / "report"
    # every file a baseline-style sweep can give (no ablation or risk-model variants here)
    for name in ("summary.csv", "report.md", "baseline.md", "baseline.tex", "baseline.csv",
                 "baseline_boxplots.png", "nees_verification.png", "nees_summary.csv", "nees_horizon.csv",
                 "reliability.png", "calibration.csv", "reliability_bins.csv"):
        assert (out / name).exists(), name
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 4 and set(summary["controller"]) == {"vanilla", "ducct"}
    assert "4 found, 4 used" in rep.stdout


def test_smoke_sweep_through_submitit_local(tmp_path):
    sweep = tmp_path / "submitit"
    _run(["-m", "experiment=smoke", "hydra/launcher=submitit_local", f"hydra.sweep.dir={sweep}",
          "controller=vanilla", "seed=0", "episode.time_limit_s=1", "hydra.launcher.timeout_min=10"])
    eps = _episodes(sweep)
    assert len(eps) == 1 and next(iter(eps.values()))["n_steps"] == 20
    assert list(sweep.glob(".submitit/*"))  # it really went through submitit


def test_a_run_is_reproduced_from_its_folder_alone(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    _run(["controller=ducct", "scenario=c3p3", "seed=7", "episode.time_limit_s=1.5", f"hydra.run.dir={a}"])
    # the command documented in the README: only the folder's saved config
    _run(["--config-path", str(a / ".hydra"), "--config-name", "config", f"hydra.run.dir={b}"])
    sa, sb = (pd.read_parquet(d / "steps.parquet") for d in (a, b))
    cols = [c for c in sa.columns if not c.endswith("_ms")]
    assert len(sa) == 30
    pd.testing.assert_frame_equal(sa[cols], sb[cols])
