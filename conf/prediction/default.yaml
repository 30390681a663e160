# Goal-directed predictor (ducct/estimation/prediction.py, PredictorConfig; paper Sec. IV-E).
T: ${controller.mppi.T}      # horizon steps (2 s; the planner's T, must be >= controller.mppi.T)
dt: ${world.dt}              # [s] the control period (written once: world.dt)
r_goal: 0.3                  # [m] waypoint switch radius (the simulated pedestrians use 0.3 m)
# CV covariance Sigma_{t+1} = kappa_pred (F Sigma_t F^T + Q), Q = white-noise acceleration of
# density q [m^2/s^3]. The tube starts at Sigma_init (calibration/prediction). q is chosen so
# that the standard setup (Sigma_init 0.01, kappa 1) matches the realised errors of the
# goal-directed mean over the horizon: on c9p9 vanilla recordings the per-axis rms error grows
# ~linearly, 0.034 m at h = 1 (the tracker's position error) to 0.32 m at h = 40 (speed and
# social-force deviations); the tube's per-axis variance 0.01 + 0.01 t^2 + q t^3 / 3 with
# q = 0.02 gives a pooled NEES of ~1.8 (h = 1..40; early steps underconfident because Sigma_init
# exceeds the tracker's error, late steps near 2). q = 0.5 would give 0.4.
process_noise: 0.02
tube_start: sigma_init       # sigma_init (docs/design.md §4) | posterior (the Kalman posterior)
max_speed: 1.5               # [m/s] cap on the observed speed (the pedestrians' known cap)
min_speed: 0.1               # [m/s] below it the heading does not inform the waypoint choice
align_weight: 2.0            # [m] weight of heading misalignment in choosing the current waypoint
confirmed_only: true         # predict confirmed tracks only
