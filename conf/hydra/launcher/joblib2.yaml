# @package hydra.launcher
# Hydra's joblib launcher with two worker processes: both cores of a small machine (the compare sweep's
# default). Another launcher on the command line replaces it, e.g. hydra/launcher=slurm.
defaults:
  - joblib                    # hydra-joblib-launcher's schema
  - _self_

n_jobs: 2                     # worker processes
