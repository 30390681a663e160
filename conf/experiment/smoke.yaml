# @package _global_
# A short sweep that shows something: 2 controllers x 2 seeds on a 7 m route (start (2, 3),
# goal (9, 3), 30 s limit, no viewer record) through a scene of its own in which the robot
# meets two pedestrians: one walking head-on in its lane and one crossing its path. Vanilla
# and DUCCT avoid them differently, so their reports differ (TD, min distance, SF, P̂_t).
# Under a minute on 2 cores (tests/harness/test_smoke.py checks the meeting and the difference).
#   ducct-run -m experiment=smoke
world:
  goal: [9.0, 3.0]
episode:
  time_limit_s: 30.0
log:
  cycles: false
scenario:
  name: smoke
  start_jitter_std: 0.2   # [m]
  speed_jitter_std: 0.1   # [m/s]
  pedestrians:
    # towards the robot, 1 m beside its line, then back: passes it near x = 5 m
    - {kind: passing, start: [11.0, 4.0], waypoints: [[1.0, 4.0], [11.0, 4.0]], speed: 1.0, phase_s: 0.0}
    # crossing the route at x = 7.5 m, y 0.6 <-> 5.4
    - {kind: crossing, start: [7.5, 0.6], waypoints: [[7.5, 5.4], [7.5, 0.6]], speed: 0.9, phase_s: 1.0}
hydra:
  sweep:
    dir: multirun/smoke
  sweeper:
    params:
      controller: vanilla,ducct
      seed: 0,1
