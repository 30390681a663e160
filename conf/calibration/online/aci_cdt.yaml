# ACI of the tube (as aci.yaml) plus conformal-decision-theory control of the rejection
# threshold 1 - sigma from observed near-collisions (a detected pedestrian within
# l_robot + l_person of the estimated robot position): long-run rate <= epsilon
# (ducct/planning/risk/cdt.py for the guarantee and its assumption).
defaults:
  - aci
  - _self_
mode: aci_cdt
epsilon: 0.01          # target rate of near-collision steps
cdt_step_size: 0.2     # eta: log(1 - sigma) += eta (epsilon - event) each step
threshold_min: 1.0e-9
threshold_max: 0.5
