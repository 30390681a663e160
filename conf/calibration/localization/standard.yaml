# Localization calibration: standard (paper tab:calib_setups): the filter's motion noise
# matched to the simulator's true odometry noise through localization.amcl.alpha_scale
# (conf/localization/amcl.yaml: the derivation), so the 2-D position NEES is close to
# consistent. Expected along-corridor part (true odometry drift variance / published cov_xx)
# 1.7-1.9 plus a cross-corridor part 0.2-0.4: ~2. Realised episode means scatter widely
# because the along-corridor error is one random-walk path per episode: c9p9 vanilla 60 s,
# seeds 0-3: 0.62 / 3.48 / 0.56 / 0.63; straight `empty` runs, seeds 0-3: 0.9 / 4.7 / 0.3 / 0.7.
# alpha = [a1 rot<-rot, a2 rot<-trans, a3 trans<-trans, a4 trans<-rot, a5 omni strafe<-trans]
# (LocalizationCalibration, ducct/estimation/calibration.py). The setups change only these;
# the simulator's true odometry noise (conf/world/default.yaml: odometry) never changes.
# The motion model uses alpha_i * localization.amcl.alpha_scale_i (a units mapping).
alpha: [0.2, 0.2, 0.2, 0.2, 0.2]
