# ducct-run --config-dir docs/examples/conf prediction=cv   (with a risk-aware controller: ducct, dra)
defaults:
  - default          # our keys: the horizon T and dt follow the controller and the world
  - _self_
_target_: my_ext.cv_predictor.ConstantVelocityPredictor
sigma0: 0.1
sigma_rate: 0.3
