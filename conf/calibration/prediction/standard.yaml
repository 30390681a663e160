# Prediction calibration: standard (paper tab:calib_setups).
# sigma_init: initial covariance of every prediction tube, sigma_init * I_4 over
#   [x, y, vx, vy] (m^2 and (m/s)^2; a list of 4 gives a diagonal, a 4x4 list a full matrix);
# kappa_pred: Sigma_{t+1} = kappa_pred (F Sigma_t F^T + Q) per 0.05 s step (DESIGN.md Sec. 4).
# With prediction.process_noise = 0.02 (conf/prediction/default.yaml) the pooled prediction
# NEES over the 2 s horizon is ~1.8 (c9p9, vanilla, seeds 0 and 1): close to consistent.
sigma_init: 0.01
kappa_pred: 1.0
