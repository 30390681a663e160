# @package _global_
# A tiny sweep for tests: 2 controllers x 2 seeds in c3p3 on a short route (goal at
# x = 7 m, reached in about 4 s), 8 s limit, no viewer record.
#   ducct-run -m experiment=smoke
world:
  goal: [7.0, 3.0]
episode:
  time_limit_s: 8.0
log:
  cycles: false
hydra:
  sweep:
    dir: multirun/smoke
  sweeper:
    params:
      controller: vanilla,ducct
      scenario: c3p3
      seed: 0,1
