# Pedestrian tracker (ducct/estimation/tracking.py, TrackerConfig): one filterpy KalmanFilter
# per detected id, constant-velocity state [x, y, vx, vy].
# Measurement noise R = measurement_std^2 I; null uses the detector's published std
# (Detections.std = world.detection.std = 0.05 m, the simulator's true detection noise), so
# R matches the truth exactly.
measurement_std: null
# White-noise-acceleration spectral density q [m^2/s^3] (filterpy Q_continuous_white_noise).
# Chosen for the prediction it feeds: on c9p9 vanilla recordings q = 0.2 gives the smallest
# realised prediction errors of {0.2, 0.5, 2.0} (rms per axis at 2 s: 0.32 / 0.35 / 0.43 m);
# social-force pedestrians walk nearly straight between waypoint turns.
process_noise: 0.2
init_velocity_std: 1.0       # [m/s] velocity std of a new track (starts at v = 0)
drop_timeout: 0.5            # [s] a track ends this long after its id was last detected
min_hits: 3                  # detections before a track is confirmed (and predicted)
