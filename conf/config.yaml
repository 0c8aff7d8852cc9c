# forcelfd: the primary config. Choose what to run with +experiment=NAME
# (conf/experiment/NAME.yaml); override anything with key=value.
defaults:
  - sensor: nail_gls
  - learner: gmm_gmr
  - robot: panda
  - task: cup
  - _self_

seed: 0  # seeds every random source of the run
resume: true  # a sweep rerun into the same folder skips each job that completed with the same config

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
    subdir: ${hydra.job.num}
  job:
    name: forcelfd
    chdir: false
