# Localization calibration: underconfident (paper tab:calib_setups): twice the standard alphas, i.e. the filter assumes
# twice the true odometry variance -> covariance too large, NEES mean < 2 (measured ~1.1).
# alpha = [a1 rot<-rot, a2 rot<-trans, a3 trans<-trans, a4 trans<-rot, a5 omni strafe<-trans]
# (LocalizationCalibration, ducct/estimation/calibration.py). The setups change only these;
# the simulator's true odometry noise (conf/world/default.yaml: odometry) never changes.
# The motion model uses alpha_i * localization.amcl.alpha_scale_i (a units mapping).
alpha: [0.4, 0.4, 0.4, 0.4, 0.4]
