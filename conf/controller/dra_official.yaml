# DRA-MPPI with the semantics of its official code (github KhMustafa/dra-mppi, issue 11):
# the bare pedestrian density in 1 - prod(1 - N) (dynamic_obstacles.py does not clip it),
# the integral radius r = 0.825 m of run_sim_jackal.yaml (l_robot + l_person here; the
# collision label keeps 0.8 m), and the hard constraint as the running cost of
# jackal_objective.py, 20000 * 1[P > 0.05] + 100 * P per step, instead of a rejection.
# The official code squares its covariance input elementwise (it is handed standard
# deviations); the tubes here are covariances, so nothing is squared.
defaults:
  - dra
  - _self_
name: dra_official
risk:
  clip_density: false
  l_robot: 0.3
  l_person: 0.525          # r = 0.825 m
  constraint: cost
  constraint_cost: 20000.0
  sigma: 0.95              # threshold 1 - sigma = 0.05 (hard_cp_constraint)
  weight: 100.0
