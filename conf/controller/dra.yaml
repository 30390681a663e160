# DRA-MPPI (Trevisan et al. 2025): Vanilla's critics with a walls-only costmap, plus the
# Monte Carlo joint collision risk with a deterministic robot position (disk kernel).
defaults:
  - vanilla
  - _self_
name: dra
use_risk: true
robot_uncertainty: none
critics:
  costmap: {include_pedestrians: false}
risk:
  kernel: disk
  normalisation: self   # DRA's: pi r^2 x mean of P_joint over the samples inside the disk
  weight: 100.0   # lambda_risk (not given in the paper); re-tuned on seeds 100-104, c3p3+c9p9: 30/100/300 -> 100 (docs/results/tune-lambda-s100-104), same for dra and ducct
