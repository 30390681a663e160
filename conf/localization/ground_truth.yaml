# The true pose with a zero covariance (no localization uncertainty).
kind: ground_truth
_target_: sim.harness.stack.GroundTruthLocalizer
