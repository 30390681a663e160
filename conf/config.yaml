# ducct-run's top-level config. Compose groups on the command line, e.g.
#   ducct-run controller=dra scenario=c9p9 seed=3
#   ducct-run calibration/localization=over calibration/prediction=under
defaults:
  - base_config                       # the typed schema (sim/harness/schema.py)
  - controller: ducct
  - localization: amcl
  - calibration/localization: standard
  - calibration/prediction: standard
  - calibration/online: none         # none | aci | aci_cdt (issue 14, docs/online-calibration.md)
  - scenario: c3p3
  - world: default
  - tracking: default
  - prediction: default
  - evaluation: default               # the collision label and arrival check, the same for every controller
  - _self_
  - experiment: null                  # presets: experiment=smoke | baseline | ablation | risk_models
  - override hydra/launcher: joblib

seed: 0
device: cpu          # cpu | cuda | cuda:N
torch_threads: 1     # bitwise-identical reruns hold for the same thread count
keep_freed_memory: true  # glibc keeps freed heap blocks for reuse instead of page-faulting them back (sim/harness/process.py)
memory_budget_gib: 4.0  # a run whose estimated buffers (K x T, particles, logs) exceed it is refused

hydra:
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [experiment, hydra.sweep.dir, hydra.launcher.n_jobs]
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${hydra.runtime.choices.controller}_${hydra.runtime.choices.scenario}_s${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${ducct_dirname:${hydra.job.override_dirname}}
