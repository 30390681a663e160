# @package _global_
# The paper's baseline comparison (tab:experiment_metrics): 3 controllers x 3 scenarios
# x seeds 0..99, standard calibration. Fewer seeds: add seed='range(0,10)'.
#   ducct-run -m experiment=baseline [seed='range(0,10)'] [hydra/launcher=submitit_slurm]
# Re-running the same command resumes: finished runs are skipped.
log:
  cycles: false
hydra:
  sweep:
    dir: multirun/baseline
  sweeper:
    params:
      controller: vanilla,dra,ducct
      scenario: c3p3,c6p6,c9p9
      seed: range(0,100)
