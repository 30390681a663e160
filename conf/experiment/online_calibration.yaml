# @package _global_
# Issue 14: online calibration study. DUCCT x risk model {the paper's estimator, exact +
# disk} x online {none, aci, aci_cdt} x calibration setup {standard and the four ablation
# pairs localization_prediction} x c3p3, c9p9 x seeds 0..9 (600 runs; GPU / cluster scale).
#   ducct-run -m experiment=online_calibration
#   ducct-report multirun/online_calibration
# Step sizes (conf/calibration/online/*.yaml) were tuned on seeds >= 100 only; report
# seeds 0..99. docs/online-calibration.md has the question, the method and the tiny CPU check.
log:
  cycles: false
hydra:
  sweep:
    dir: multirun/online_calibration
  sweeper:
    params:
      controller: ducct
      +risk_variant: paper_square,exact_disk
      calibration/online: none,aci,aci_cdt
      +calibration_setup: standard_standard,over_over,over_under,under_over,under_under
      scenario: c3p3,c9p9
      seed: range(0,10)
