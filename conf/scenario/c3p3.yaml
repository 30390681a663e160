# c3p3: 3 crossing + 3 passing pedestrians (paper fig:scenarios, top).
# Corridor [0, 40] x [0, 6]; the robot drives from (2, 3) to (38, 3).
# Each pedestrian starts at `start`, then walks `waypoints` in order, cyclically
# (switching within 0.3 m); `phase_s` = seconds standing at the start before walking.
# Per seed: start += N(0, start_jitter_std^2 I), speed += N(0, speed_jitter_std^2).
# Write coordinates as floats (OmegaConf rejects ints inside nested float lists).
name: c3p3
start_jitter_std: 0.2   # [m]
speed_jitter_std: 0.1   # [m/s]
pedestrians:
  # --- crossing: walk across the corridor, y = 0.5 <-> 5.5, at x = 10, 20, 30
  - {kind: crossing, start: [10.0, 0.5], waypoints: [[10.0, 5.5], [10.0, 0.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [20.0, 5.5], waypoints: [[20.0, 0.5], [20.0, 5.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [30.0, 0.5], waypoints: [[30.0, 5.5], [30.0, 0.5]], speed: 1.0, phase_s: 0.0}
  # --- passing: walk along the corridor towards the robot (-x), lanes y = 3.0, 1.5, 4.5,
  #     then back (+x): cyclic between x = 3 and x = 37
  - {kind: passing, start: [36.0, 3.0], waypoints: [[3.0, 3.0], [37.0, 3.0]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [32.0, 1.5], waypoints: [[3.0, 1.5], [37.0, 1.5]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [24.0, 4.5], waypoints: [[3.0, 4.5], [37.0, 4.5]], speed: 1.0, phase_s: 0.0}
