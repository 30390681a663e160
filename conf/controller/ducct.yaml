# DUCCT-MPPI (the paper): DRA's machinery plus the one-tube UT of the localization
# belief; the robot occupancy is the closed-form erf of eq:occ_closed_form.
defaults:
  - vanilla
  - _self_
name: ducct
use_risk: true
robot_uncertainty: tube
critics:
  costmap: {include_pedestrians: false}
risk:
  kernel: erf
  weight: 100.0   # lambda_risk (not given in the paper); re-tuned on seeds 100-104, c3p3+c9p9: 30/100/300 -> 100 (docs/results/tune-lambda-s100-104), same for dra and ducct
