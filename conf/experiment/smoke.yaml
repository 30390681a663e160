# @package _global_
# A tiny sweep for tests: 2 controllers x 2 seeds in c3p3, 8 s episodes, no viewer record.
#   ducct-run -m experiment=smoke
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
