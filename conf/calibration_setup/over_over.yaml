# @package _global_
# Calibration setup (localization_prediction) as one choice, so a sweep can list the
# paper's standard setup and the four ablation pairs without the full 3 x 3 product
# (experiment=online_calibration). Values live in conf/calibration/{localization,prediction}.
defaults:
  - override /calibration/localization: over
  - override /calibration/prediction: over
