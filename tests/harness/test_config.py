"""Every config group composes into the typed schema; bad input is a one-line error."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir

from sim.harness.app import CONF_DIR, _group_dirs, validate_overrides
from sim.harness.schema import Config, register_configs, to_config

register_configs()

GROUP_OPTIONS = [(g, o) for g, opts in sorted(_group_dirs().items()) if g != "experiment" for o in opts]
# groups that conf/config.yaml's defaults list names are overridden (g=o), the others appended (+g=o)
IN_DEFAULTS = {next(iter(d)).removeprefix("override ") for d in
               yaml.safe_load((CONF_DIR / "config.yaml").read_text())["defaults"] if isinstance(d, dict)}


def _compose(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return to_config(compose(config_name="config", overrides=overrides))


def test_required_groups_exist():
    groups = _group_dirs()
    assert {"vanilla", "dra", "ducct"} <= set(groups["controller"])
    assert {"empty", "c3p3", "c6p6", "c9p9"} <= set(groups["scenario"])
    for g in ("calibration/localization", "calibration/prediction"):
        assert {"standard", "under", "over"} <= set(groups[g])
    assert {"ground_truth", "amcl"} <= set(groups["localization"])


@pytest.mark.parametrize("group,option", GROUP_OPTIONS)
def test_every_group_option_composes(group, option):
    cfg = _compose([f"{'' if group in IN_DEFAULTS else '+'}{group}={option}"])
    assert isinstance(cfg, Config)


def test_controller_options_differ_as_documented():
    van, dra, ducct = (_compose([f"controller={c}"]).controller for c in ("vanilla", "dra", "ducct"))
    assert not van.use_risk and dra.use_risk and ducct.use_risk
    assert dra.robot_uncertainty == "none" and ducct.robot_uncertainty == "tube"
    assert dra.risk.kernel == "disk" and ducct.risk.kernel == "erf"
    assert van.critics["costmap"]["include_pedestrians"] and not ducct.critics["costmap"]["include_pedestrians"]


@pytest.mark.parametrize("overrides,needle", [
    (["controller=nope"], "unknown controller 'nope'"),
    (["seed=abc"], "seed"),
    (["controller.mppi.K=-4"], "controller.mppi.K"),
    (["scenario=c3p3,zzz"], "unknown scenario 'zzz'"),
    (["+controller.critics.goal.wieght=50"], "controller.critics.goal.wieght: unknown key (valid: weight, "
                                              "threshold_to_consider); did you mean 'weight'"),
    (["controller.critics.path_align.trajectory_point_step=abc"], "trajectory_point_step must be int"),
    (["+controller.critics.risk={weight: 3}"], "controller.critics.risk: the risk critic is configured by"),
    (["+controller.critics.nope={weight: 3}"], "unknown critic 'nope'"),
])
def test_validation_names_the_problem(overrides, needle):
    err = validate_overrides(overrides)
    assert err is not None and needle in err and "\n" not in err


def test_valid_sweep_passes_validation():
    assert validate_overrides(["seed=0,1,2", "controller=vanilla,dra"]) is None


@pytest.mark.parametrize("arg", ["controller=nope", "seed=abc", "controller.mppi.K=-1"])
def test_cli_bad_input_exits_nonzero_with_one_line(arg, tmp_path):
    exe = Path(sys.executable).with_name("ducct-run")
    res = subprocess.run([str(exe), arg, f"hydra.run.dir={tmp_path}/run"], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("ducct-run: error:")
    assert not (tmp_path / "run").exists()
