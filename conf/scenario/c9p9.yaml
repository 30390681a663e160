# c9p9: 9 crossing + 9 passing pedestrians (paper fig:scenarios, bottom).
# Corridor [0, 40] x [0, 6]; the robot drives from (2, 3) to (38, 3).
# Each pedestrian starts at `start`, then walks `waypoints` in order, cyclically
# (switching within 0.3 m); `phase_s` = seconds standing at the start before walking.
# Per seed: start += N(0, start_jitter_std^2 I), speed += N(0, speed_jitter_std^2).
# Starts are >= 1.8 m apart and >= 5 m from the robot start.
name: c9p9
start_jitter_std: 0.2   # [m]
speed_jitter_std: 0.1   # [m/s]
pedestrians:
  # --- crossing: y = 0.5 <-> 5.5 every 3.5 m from x = 7 to x = 35, at different points of
  #     their crossing (start y) so they are out of phase
  - {kind: crossing, start: [7.0, 0.5], waypoints: [[7.0, 5.5], [7.0, 0.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [10.5, 5.5], waypoints: [[10.5, 0.5], [10.5, 5.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [14.0, 2.0], waypoints: [[14.0, 5.5], [14.0, 0.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [17.5, 4.0], waypoints: [[17.5, 0.5], [17.5, 5.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [21.0, 0.5], waypoints: [[21.0, 5.5], [21.0, 0.5]], speed: 1.0, phase_s: 1.0}
  - {kind: crossing, start: [24.5, 5.5], waypoints: [[24.5, 0.5], [24.5, 5.5]], speed: 1.0, phase_s: 1.0}
  - {kind: crossing, start: [28.0, 1.0], waypoints: [[28.0, 5.5], [28.0, 0.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [31.5, 2.5], waypoints: [[31.5, 0.5], [31.5, 5.5]], speed: 1.0, phase_s: 0.0}
  - {kind: crossing, start: [35.0, 5.5], waypoints: [[35.0, 0.5], [35.0, 5.5]], speed: 1.0, phase_s: 2.0}
  # --- passing: towards the robot (-x) in lanes y = 3.0, 1.5, 4.5 (three per lane),
  #     cyclic x = 3 <-> 37
  - {kind: passing, start: [37.0, 3.0], waypoints: [[3.0, 3.0], [37.0, 3.0]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [34.0, 1.5], waypoints: [[3.0, 1.5], [37.0, 1.5]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [31.0, 4.5], waypoints: [[3.0, 4.5], [37.0, 4.5]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [28.0, 3.0], waypoints: [[3.0, 3.0], [37.0, 3.0]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [25.0, 1.5], waypoints: [[3.0, 1.5], [37.0, 1.5]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [22.0, 4.5], waypoints: [[3.0, 4.5], [37.0, 4.5]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [19.0, 3.0], waypoints: [[3.0, 3.0], [37.0, 3.0]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [16.0, 1.5], waypoints: [[3.0, 1.5], [37.0, 1.5]], speed: 1.0, phase_s: 0.0}
  - {kind: passing, start: [13.0, 4.5], waypoints: [[3.0, 4.5], [37.0, 4.5]], speed: 1.0, phase_s: 0.0}
