# Prediction calibration: underconfident (paper tab:calib_setups).
# Sigma_init 5x the standard and kappa_pred = 1.2 per step: the tube covariance grows by
# 1.2^h on top of the CV growth (x 1.5e3 at h = 40), so the NEES mean is << 2 (c9p9 vanilla seed 0: 0.024).
sigma_init: 0.05
kappa_pred: 1.2
