"""Calibration setups of paper tab:calib_setups: the config groups hold the table's values;
bad values are one-line ValueErrors (and a non-zero CLI exit)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from ducct.estimation.calibration import LocalizationCalibration, PredictionCalibration
from ducct.estimation.localization import AmclConfig
from sim.harness.app import CONF_DIR, validate_overrides
from sim.harness.schema import register_configs, to_config

register_configs()

TABLE = {  # setup: (alpha_1..5, Sigma_init, kappa_pred)
    "standard": (0.2, 0.01, 1.0),
    "under": (0.4, 0.05, 1.2),
    "over": (1e-3, 1e-4, 1.0),
}


@pytest.mark.parametrize("setup", sorted(TABLE))
def test_config_groups_hold_the_table_values(setup):
    alpha, sigma, kappa = TABLE[setup]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = to_config(compose(config_name="config", overrides=[
            f"calibration/localization={setup}", f"calibration/prediction={setup}"]))
    assert cfg.calibration.localization.alpha == [alpha] * 5
    np.testing.assert_array_equal(cfg.calibration.prediction.sigma_init_matrix(), sigma * np.eye(4))
    assert cfg.calibration.prediction.kappa_pred == kappa
    # the setups change only the calibration; AMCL's own settings are the same for all
    assert cfg.localization.kind == "amcl" and cfg.localization.amcl == AmclConfig()


def _one_line_error(fn, *needles):
    with pytest.raises(ValueError) as exc:
        fn()
    msg = str(exc.value)
    assert "\n" not in msg
    for n in needles:
        assert n in msg, msg


def test_bad_alpha_is_a_one_line_error():
    _one_line_error(lambda: LocalizationCalibration([0.2, -0.1, 0.2, 0.2, 0.2]), "alpha[1]", "alpha2", ">= 0")
    _one_line_error(lambda: LocalizationCalibration([0.2] * 4), "list of 5")
    _one_line_error(lambda: LocalizationCalibration([0.2, "x", 0.2, 0.2, 0.2]), "alpha[1]", "not a number")
    _one_line_error(lambda: LocalizationCalibration([float("nan")] * 5), "alpha[0]")
    _one_line_error(lambda: AmclConfig(alpha_scale=[0.05, 0.0, 0.025, 0.005, 1e-3]), "alpha_scale")


@pytest.mark.parametrize("kappa", [0.0, -1.0, float("inf")])
def test_bad_kappa_is_a_one_line_error(kappa):
    _one_line_error(lambda: PredictionCalibration(kappa_pred=kappa), "kappa_pred", "> 0")


@pytest.mark.parametrize("sigma", [
    0.0,                                   # singular
    -0.01,                                 # negative definite
    [0.01, 0.01, -0.01, 0.01],             # one negative variance on the diagonal
    [[0.01, 0.02, 0, 0], [0.02, 0.01, 0, 0], [0, 0, 0.01, 0], [0, 0, 0, 0.01]],  # symmetric, eigenvalue -0.01
])
def test_non_pd_sigma_init_is_a_one_line_error(sigma):
    _one_line_error(lambda: PredictionCalibration(sigma_init=sigma), "sigma_init", "positive definite")


def test_sigma_init_shapes():
    assert np.array_equal(PredictionCalibration(sigma_init=[1, 2, 3, 4]).sigma_init_matrix(), np.diag([1, 2, 3, 4.0]))
    _one_line_error(lambda: PredictionCalibration(sigma_init=[0.01, 0.01]), "shape")
    _one_line_error(lambda: PredictionCalibration(sigma_init=[[0.01, 0.001, 0, 0], [0, 0.01, 0, 0],
                                                              [0, 0, 0.01, 0], [0, 0, 0, 0.01]]), "symmetric")


@pytest.mark.parametrize("override,needle", [
    ("calibration.prediction.kappa_pred=0", "kappa_pred"),
    ("calibration.prediction.sigma_init=-0.01", "sigma_init"),
    ("calibration.localization.alpha=[0.2,0.2,-1,0.2,0.2]", "alpha[2]"),
    ("calibration/localization=nope", "unknown calibration/localization 'nope'"),
])
def test_override_validation_names_the_problem(override, needle):
    err = validate_overrides([override])
    assert err is not None and needle in err and "\n" not in err


def test_cli_bad_kappa_exits_nonzero_with_one_line(tmp_path):
    exe = Path(sys.executable).with_name("ducct-run")
    res = subprocess.run([str(exe), "calibration.prediction.kappa_pred=-1", f"hydra.run.dir={tmp_path}/run"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode != 0
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("ducct-run: error:") and "kappa_pred" in lines[0], res.stderr
    assert not (tmp_path / "run").exists()
