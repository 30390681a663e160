# @package _global_
# Risk-model variant (issue 7, experiment=risk_models): the paper's estimator
# (clipped pedestrian densities x erf occupancy, eq:collision_est) with its square of
# side l_robot + l_person = 0.8 m.
controller:
  risk:
    model: paper
    footprint: paper
