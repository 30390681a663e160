# ducct-run --config-dir docs/examples/conf controller=vanilla_centre
defaults:
  - vanilla
  - _self_
name: vanilla_centre
critics:
  centre_line:
    _target_: my_ext.critics.CentreLine
    weight: 2.0
    centre_y: 3.0
