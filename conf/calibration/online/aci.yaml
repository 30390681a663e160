# Adaptive conformal inference of the prediction tube, one covariance scale s_h per horizon
# step, from what the robot observes (ducct/estimation/online_calibration.py,
# docs/online-calibration.md). Target: the (1 - alpha) chi2_2 ellipse of s_h Sigma_h + R
# contains the pedestrian's next detections with frequency 1 - alpha at every h.
mode: aci
alpha: 0.05        # target miscoverage per horizon step
step_size: 0.2     # eta: log s_h += eta (misses - alpha * scores) each step; tuned on c3p3 seed 101 (0.05 | 0.2)
scale_min: 1.0e-6     # pred=under at h = 40 reached 1.4e-4 in 30 s (kappa 1.2^40 ~ 1500); a 1e-4 floor was hit
scale_max: 1.0e4
outcome: detection # detection (z vs s_h Sigma_h + R, consistent) | track (posterior vs s_h Sigma_h + P: biased at small h)
