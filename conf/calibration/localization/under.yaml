# Localization calibration: underconfident (paper tab:calib_setups): twice the standard
# alphas, i.e. the filter assumes twice the true odometry variance -> the covariance is too
# large and the NEES < 2: expected along-corridor part ~1.0 (half the standard's);
# c9p9 vanilla seed 0: 0.47 (standard 0.62 on the same seed).
# alpha = [a1 rot<-rot, a2 rot<-trans, a3 trans<-trans, a4 trans<-rot, a5 omni strafe<-trans]
# (LocalizationCalibration, ducct/estimation/calibration.py). The setups change only these;
# the simulator's true odometry noise (conf/world/default.yaml: odometry) never changes.
# The motion model uses alpha_i * localization.amcl.alpha_scale_i (a units mapping).
alpha: [0.4, 0.4, 0.4, 0.4, 0.4]
