# @package _global_
# The one calibrated unknown of issue 29 §3: Nav2's vx_std (controller.mppi.noise_std[0]),
# Vanilla in c3p3, standard calibration, on the unreported seeds 100-119. The rule (written
# before any run) is in docs/nav2-mppi.md; apply it with
#   ducct-run -m experiment=calibrate [hydra.launcher.n_jobs=2]
#   python -m sim.harness.calibrate multirun/calibrate
# Re-running the same command resumes: finished runs are skipped.
log:
  cycles: false
hydra:
  sweep:
    dir: multirun/calibrate
  sweeper:
    params:
      controller: vanilla
      scenario: c3p3
      controller.mppi.noise_std.0: 0.2,0.3,0.4,0.5,0.6
      seed: range(100,120)
