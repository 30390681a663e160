# @package _global_
# The paper's confidence ablation: DUCCT x 3 scenarios x C_pred in {over, under}
# x C_loc in {over, under} x seeds 0..99.
#   ducct-run -m experiment=ablation [seed='range(0,10)']
log:
  cycles: false
hydra:
  sweep:
    dir: multirun/ablation
  sweeper:
    params:
      controller: ducct
      scenario: c3p3,c6p6,c9p9
      calibration/prediction: over,under
      calibration/localization: over,under
      seed: range(0,100)
