# c6p6: 6 crossing + 6 passing pedestrians (paper fig:scenarios, middle).
# Corridor [0, 40] x [0, 6]; the robot drives from (2, 3) to (38, 3).
# Each pedestrian starts at `start`, then walks `waypoints` in order, cyclically
# (switching within 0.3 m); `phase_s` = seconds standing at the start before walking.
# Per seed: start += N(0, start_jitter_std^2 I), speed += N(0, speed_jitter_std^2).
# Starts are >= 1.4 m apart and >= 6 m from the robot start.
name: c6p6
start_jitter_std: 0.2   # [m]
speed_jitter_std: 0.1   # [m/s]
pedestrians:
  # --- crossing: y = 0.5 <-> 5.5 at x = 8, 13, ..., 33; alternating sides, two start
  #     mid-crossing so the crossings are out of phase
  - {kind: crossing, start: [8.0, 0.5], waypoints: [[8.0, 5.5], [8.0, 0.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [13.0, 5.5], waypoints: [[13.0, 0.5], [13.0, 5.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [18.0, 2.0], waypoints: [[18.0, 5.5], [18.0, 0.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [23.0, 4.0], waypoints: [[23.0, 0.5], [23.0, 5.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [28.0, 0.5], waypoints: [[28.0, 5.5], [28.0, 0.5]], speed: 1.0, phase_s: 1.5}
  - {kind: crossing, start: [33.0, 5.5], waypoints: [[33.0, 0.5], [33.0, 5.5]], speed: 1.0, phase_s: 1.5}
  # --- passing: towards the robot (-x) in lanes y = 3.0, 1.5, 4.5, cyclic x = 3 <-> 37
  - {kind: passing, start: [36.0, 3.0], waypoints: [[3.0, 3.0], [37.0, 3.0]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [32.0, 1.5], waypoints: [[3.0, 1.5], [37.0, 1.5]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [28.0, 4.5], waypoints: [[3.0, 4.5], [37.0, 4.5]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [24.0, 3.0], waypoints: [[3.0, 3.0], [37.0, 3.0]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [20.0, 1.5], waypoints: [[3.0, 1.5], [37.0, 1.5]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [16.0, 4.5], waypoints: [[3.0, 4.5], [37.0, 4.5]], speed: 1.0, phase_s: 0.0}
