# Prediction calibration: overconfident (paper tab:calib_setups).
# Sigma_init 100x smaller than the standard: the tube starts almost certain and grows only by
# the CV process noise, so the NEES mean is >> 2 (c9p9 vanilla seed 0: 14.3).
sigma_init: 1.0e-4
kappa_pred: 1.0
