"""Issue 13 §4-§5: every bad value is a one-line error before anything runs."""

import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from sim.harness.app import CONF_DIR, validate_overrides
from sim.harness.schema import register_configs, to_config
from sim.harness.validate import memory_estimate
from reliability_cases import BAD_OVERRIDES

register_configs()


def _compose(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return to_config(compose(config_name="config", overrides=overrides))


@pytest.mark.parametrize("overrides,needle", BAD_OVERRIDES, ids=[" ".join(o) for o, _ in BAD_OVERRIDES])
def test_bad_value_is_one_line_error(overrides, needle):
    err = validate_overrides([o for o in overrides if o != "-m"])
    assert err is not None, f"{overrides} was accepted"
    assert needle in err and "\n" not in err and len(err) < 300


@pytest.mark.parametrize("overrides", [
    [], ["controller=vanilla,dra,ducct"], ["world.dt=0.1"], ["controller.mppi.T=20"],
    ["-m", "hydra.launcher.n_jobs=2"], ["-m", "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10"],
    ["seed=4294967295"], ["world.goal=[7.0,3.0]"],
])
def test_good_values_pass(overrides):
    assert validate_overrides([o for o in overrides if o != "-m"]) is None


def test_dt_and_T_are_written_once():
    cfg = _compose(["world.dt=0.1", "controller.mppi.T=20"])
    assert cfg.controller.mppi.dt == cfg.prediction.dt == 0.1
    assert cfg.prediction.T == 20


def test_memory_estimate_scales_with_K_and_particles():
    base = _compose([])
    est = memory_estimate(base)
    assert sum(est.values()) < 2**30  # the paper's setup is far below the 4 GiB budget
    big = _compose(["controller.mppi.K=4000"])
    assert memory_estimate(big)["mppi"] == pytest.approx(10 * est["mppi"])
    # mppi: 4 bytes x K (T+1) x 16 x pedestrians (c3p3: 6)
    assert est["mppi"] == pytest.approx(4 * 400 * 41 * 16 * 6)


def test_memory_budget_is_configurable():
    assert validate_overrides(["controller.mppi.K=4000", "memory_budget_gib=1e-3"]) is not None
    assert validate_overrides(["controller.mppi.K=4000"]) is None


@pytest.mark.parametrize("arg", ["world.dt=-0.05", "+seeed=3", "hydra.launcher.n_jobs=abc"])
def test_cli_refuses_before_running(arg, tmp_path):
    exe = Path(sys.executable).with_name("ducct-run")
    flags = ["-m"] if arg.startswith("hydra.launcher") else []
    res = subprocess.run([str(exe), *flags, arg, f"hydra.run.dir={tmp_path}/run", f"hydra.sweep.dir={tmp_path}/sw"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("ducct-run: error:"), res.stderr
    assert not (tmp_path / "run").exists() and not (tmp_path / "sw").exists()
