# @package _global_
# Lin et al. end to end: calibrate the nail camera, three demonstrations, GMM/GMR, the Panda picks and
# places the cup.    python -m forcelfd +experiment=pickplace
defaults:
  - /experiment_params/pickplace@experiment   # the parameters (conf/experiment_params/pickplace.yaml)
  - override /sensor: nail_gls
  - override /learner: gmm_gmr
  - override /robot: panda

experiment:
  name: pickplace

task:
  water:
    mass_kg: 0.0              # no water in pick-and-place
