# ducct-run --config-dir docs/examples/conf controller=straight
defaults:
  - vanilla          # our keys and values (the horizon, the collision distances, ...)
  - _self_
_target_: my_ext.straight.StraightToGoal
name: straight
speed: 0.7
