# @package hydra.launcher
# Hydra's Ray launcher (pip install -e '.[ray]'), as ducct-run uses it:
#   ducct-run -m experiment=baseline hydra/launcher=ray                                  # a local Ray
#   ducct-run -m experiment=baseline hydra/launcher=ray hydra.launcher.ray.init.address=HOST:PORT   # a cluster
# This file takes the place of the plugin's own config of the same name (the primary config
# directory comes first on Hydra's search path) with two changes:
_target_: hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher
ray:
  init:
    address: null          # null: start a local Ray; HOST:PORT: the GCS address of a running cluster (not the dashboard URL)
    # hydra-ray-launcher (<= 1.2.2) injects object_store_memory=78643200 unless the key is set, and Ray
    # refuses any object_store_memory when connecting to an existing cluster (hydra issue #2893): null here
    # lets Ray choose for a local head and connects to a cluster as is.
    object_store_memory: null
  remote:
    num_cpus: 1            # one job per core, each with one torch thread (torch_threads), as the joblib launcher
