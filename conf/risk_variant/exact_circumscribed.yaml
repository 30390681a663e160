# @package _global_
# Risk-model variant (issue 7): exact probability for the circumscribed 1.6-m square.
controller:
  risk:
    model: exact
    region: square
    footprint: circumscribed
