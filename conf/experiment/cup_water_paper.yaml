# @package _global_
# cup_water as Tada, Hosoda & Asada wrote it: the networks' grip steps by the sign of S^m, the paper's 1.5 V
# receptor threshold, the hold keeps the learned S^a (conf/learner/hebbian_paper.yaml), the arm lifts while the
# networks act, and the hand loop of the paper's era (50 Hz, no lag inversion).
#   python -m forcelfd +experiment=cup_water_paper
#   python bench/ablation.py          # each of these departures alone, against the project's defaults
defaults:
  - cup_water                         # cup_water's settings (same folder)
  - override /learner: hebbian_paper
  - override /robot: panda            # the hand loop of the paper's era: 50 Hz, no lag inversion (the project:
                                      # panda_reflex, 100 Hz with it)
  - _self_

experiment:
  name: cup_water
  hold_settle_s: 0.0            # s, the arm lifts as soon as the fingers settle, while the networks act
                                #   (the project: waits for S^m <= 0, at most 4 s)
