# @package _global_
# Tada, Hosoda & Asada end to end: learn the minimum grip force from vision and touch, then hold the cup
# while water is poured in (the paper pours at 12-14 s).
#   python -m forcelfd +experiment=cup_water
#   python -m forcelfd +experiment=cup_water task.water.mass_kg=0.2 task.object.lateral_friction=0.4
defaults:
  - /experiment_params/cup_water@experiment   # the parameters (conf/experiment_params/cup_water.yaml)
  - override /sensor: soft_fingertip
  - override /learner: hebbian
  - override /robot: panda_reflex   # the grip loop at the control rate, its lag compensated (conf/robot/panda_reflex.yaml)

task:
  object:
    grasp_depth_m: 0.032  # m below the rim: low on the cup, room for the fingers to slide up while learning
  water:
    mass_kg: 0.1          # kg poured into the held cup
    start_s: 12.0         # s after lift-off (the paper: 12-14 s)
    duration_s: 2.0       # s

experiment:
  name: cup_water
