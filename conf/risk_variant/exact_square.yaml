# @package _global_
# Risk-model variant (issue 7): exact per-pedestrian probability under both
# uncertainties that the centre difference lies in the paper's 0.8-m square.
controller:
  risk:
    model: exact
    region: square
    footprint: paper
