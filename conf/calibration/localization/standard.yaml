# Localization calibration: standard (paper tab:calib_setups): the filter's motion noise roughly matched to the simulator's
# true odometry noise through localization.amcl.alpha_scale (conf/localization/amcl.yaml), so the
# localization NEES is close to consistent (2-D NEES mean ~ 2; measured 1.9 pooled over 6 episodes).
# alpha = [a1 rot<-rot, a2 rot<-trans, a3 trans<-trans, a4 trans<-rot, a5 omni strafe<-trans]
# (LocalizationCalibration, ducct/estimation/calibration.py). The setups change only these;
# the simulator's true odometry noise (conf/world/default.yaml: odometry) never changes.
# The motion model uses alpha_i * localization.amcl.alpha_scale_i (a units mapping).
alpha: [0.2, 0.2, 0.2, 0.2, 0.2]
