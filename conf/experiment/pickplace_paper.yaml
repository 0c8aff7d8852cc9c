# @package _global_
# pickplace as Lin et al. wrote it: the four stages of the demonstration (grasp, lift, place back, release: no
# sideways carry), K = 4 Gaussians, no tare of the nail-camera estimate, no landing band (the project's additions
# off), and their nail-imaging force source (conf/sensor/nail_gls_paper.yaml: a normal-force calibration, all
# pixels, a diagonal Sigma, the coloration lag not inverted).
#   python -m forcelfd +experiment=pickplace_paper
#   python bench/ablation.py          # each of these departures alone, against the project's defaults
defaults:
  - pickplace                   # pickplace's settings (same folder)
  - override /sensor: nail_gls_paper
  - _self_

learner:
  n_components: 4               # K (Lin et al.: 4); the default is 4 too, pinned here

experiment:
  name: pickplace
  tare_s: 0.0                   # s, no zeroing of the estimate on the fingers-free start (the project: 0.3 s)
  landing_m: 0.0                # m, the learned heights clamped at the grasp height (the project: a 5 mm smooth band)
  demonstrator:
    transport_m: 0.0            # m, the cup is placed back where it stood (the project: a 0.15 m carry)
