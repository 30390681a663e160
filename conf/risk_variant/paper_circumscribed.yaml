# @package _global_
# Risk-model variant (issue 7): the paper's estimator with the square circumscribing
# the 0.8-m collision disk (side 1.6 m).
controller:
  risk:
    model: paper
    footprint: circumscribed
