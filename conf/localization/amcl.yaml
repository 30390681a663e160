# AMCL-like particle filter (ducct/estimation/localization.py, AmclConfig). Nav2 AMCL names.
kind: amcl
_target_: ducct.estimation.localization.AmclLocalizer   # the class built (ducct/interfaces.py Localizer)
amcl:
  n_particles: 1000            # fixed count (no KLD): the along-corridor spread reaches decimetres
  model_type: differential     # Nav2 "nav2_amcl::DifferentialMotionModel" (omni uses alpha5)
  update_min_d: 0.25           # [m] filter update when odometry moved this far in x or y (Nav2)
  update_min_a: 0.2            # [rad] ... or turned this far (Nav2)
  resample_interval: 1         # resample after every update (Nav2)
  resample_method: systematic  # filterpy.monte_carlo.systematic_resample
  z_hit: 0.5                   # likelihood field (Nav2 defaults; paper Sec. III-A)
  z_rand: 0.5
  sigma_hit: 0.2               # [m]
  max_beams: 60                # of the lidar's 360
  beam_combination: cube_sum   # Nav2: p = 1 + sum pz^3 (product = a proper likelihood)
  laser_likelihood_max_dist: 2.0   # [m]
  laser_min_range: -1.0        # <= 0: the scan's range_min / range_max
  laser_max_range: -1.0
  field_resolution: 0.025      # [m] distance-grid cell
  # Initial particle cloud N(true start pose, diag(initial_cov)) [m^2, m^2, rad^2]. The robot
  # starts at a known pose (odom == map at t = 0), so the cloud is small: Nav2's default
  # 0.25 m^2 would dwarf the whole run's along-corridor drift (~0.1 m^2 over 36 m) and make
  # every setup look underconfident.
  initial_cov: [0.0025, 0.0025, 0.0009]
  force_first_update: true
  # Units mapping: the motion model uses alpha_i * alpha_scale_i, where alpha is the
  # calibration setup's (conf/calibration/localization: 0.2 / 0.4 / 1e-3). Nav2's alphas are
  # variance coefficients per filter update (var trans = a3 trans^2 + ..., Probabilistic
  # Robotics table 5.6); the simulator's true odometry noise (conf/world/default.yaml,
  # sim/world/sensors.py) is white per 20 Hz step in the measured twist:
  #   sigma_v = 0.25|v| + 0.002 [m/s],  sigma_w = 0.05|v| + 0.2|w| + 0.002 [rad/s].
  # Over one update (distance t at speed v, t / (v dt) steps) the true variances are
  #   trans:           0.25^2 v dt t          (a3 t^2 in the filter)
  #   heading<-trans:  0.05^2 v dt t          (2 a2 t^2: rot1 and rot2 each get a2 t^2)
  #   heading<-turn:   0.2^2 |w| dt |dth|     (a1 dth^2 for an in-place turn)
  # At the operating point v = 0.9 m/s, t = 0.28 m (update_min_d crossed in 0.045 m steps),
  # |w| = 1 rad/s, dth = update_min_a:
  #   a3_eff = 0.0625*0.9*0.05/0.28 = 0.010  -> 0.05  per unit alpha (analytic match)
  #   a2_eff = 0.0025*0.9*0.05/(2*0.28) = 2.0e-4 -> 1e-3
  #   a1_eff = 0.04*1*0.05/0.2 = 0.01        -> 0.05
  #   a4: the true trans<-rot coefficient is 0 (a_vw = 0): small, 0.005; a5 (omni only): 1e-3.
  # The a3 factor is then halved (0.05 -> 0.025), chosen empirically: with the analytic match
  # the along-corridor part of the 2-D NEES is ~0.85-1 but the cross-corridor part only
  # 0.15-0.4 (Nav2's likelihood field, sigma_hit 0.2 m and the cube sum, is much weaker than
  # the 0.01 m lidar, so the cross-corridor spread ~5 cm exceeds the ~2-3 cm error), giving a
  # 2-D NEES of ~1.2. With 0.025 the along-corridor part is ~1.8 in expectation (true drift
  # variance sum_k (0.25|v_k| + 0.002)^2 dt^2 over published cov_xx: 1.9 on straight `empty`
  # runs, 1.65-1.94 on c9p9 vanilla runs, seeds 0-3) and the 2-D NEES ~2. A single episode's
  # NEES mean still scatters (0.3..5): its along-corridor error is one random-walk path.
  alpha_scale: [0.05, 1.0e-3, 0.025, 0.005, 1.0e-3]
