# @package _global_
# Risk-model variant (issue 7): exact probability of the event the label C_t counts,
# centre distance < l_robot + l_person = 0.8 m.
controller:
  risk:
    model: exact
    region: disk
