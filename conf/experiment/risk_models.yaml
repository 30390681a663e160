# @package _global_
# Issue 7: risk-model fidelity study. DUCCT x risk variant (conf/risk_variant: the
# paper's estimator with the paper / circumscribed square, the exact probability for
# the paper square / circumscribed square / the label's 0.8-m disk) x prediction
# calibration standard | over | under x c3p3, c9p9 x seeds 0..9 (300 runs).
#   ducct-run -m experiment=risk_models
#   ducct-report multirun/risk_models          # comparison.md, reliability per variant
# A reduced study (what docs/risk-models.md shows) overrides the sweep on the command line:
#   ducct-run -m experiment=risk_models scenario=c9p9 seed=0,1 episode.time_limit_s=40 \
#     +risk_variant=paper_square,exact_square,exact_disk hydra.launcher.n_jobs=1
# Per-horizon calibration comes from steps.parquet's p_hat_h{h} / c_t_h{h}.
log:
  cycles: false
hydra:
  sweep:
    dir: multirun/risk_models
  sweeper:
    params:
      controller: ducct
      +risk_variant: paper_square,paper_circumscribed,exact_square,exact_circumscribed,exact_disk
      calibration/prediction: standard,over,under
      scenario: c3p3,c9p9
      seed: range(0,10)
