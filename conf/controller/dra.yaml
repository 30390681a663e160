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
