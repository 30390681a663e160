# Prediction calibration: standard (paper tab:calib_setups).
# sigma_init: initial covariance of every prediction tube, sigma_init * I_4 over
#   [x, y, vx, vy] (m^2 and (m/s)^2; a list of 4 gives a diagonal, a 4x4 list a full matrix);
# kappa_pred: Sigma_{t+1} = kappa_pred (F Sigma_t F^T + Q) per 0.05 s step (docs/design.md §4).
# With prediction.process_noise = 0.02 (conf/prediction/default.yaml) the prediction NEES
# pooled over the 2 s horizon is close to consistent: c9p9 vanilla 60 s, seeds 0-3:
# 1.99 / 2.12 / 1.81 / 1.61 (underconfident at the first steps, ~2-3 from h = 10 on).
sigma_init: 0.01
kappa_pred: 1.0
