# Localization calibration: overconfident (paper tab:calib_setups): alphas 200x smaller than
# the standard, i.e. the filter assumes almost noise-free odometry -> the particle cloud
# collapses, the covariance is far too small and the NEES >> 2 (c9p9 vanilla seed 0: 225).
# alpha = [a1 rot<-rot, a2 rot<-trans, a3 trans<-trans, a4 trans<-rot, a5 omni strafe<-trans]
# (LocalizationCalibration, ducct/estimation/calibration.py). The setups change only these;
# the simulator's true odometry noise (conf/world/default.yaml: odometry) never changes.
# The motion model uses alpha_i * localization.amcl.alpha_scale_i (a units mapping).
alpha: [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3]
