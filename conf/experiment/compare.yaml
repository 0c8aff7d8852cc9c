# @package _global_
# The grip policies side by side over conditions and seeds, one job per (policy, condition, seed), run as a
# Hydra multirun on the joblib launcher (both cores). At the end summary.csv, summary.json and compare.png
# land in the sweep folder and the table is printed.
#   python -m forcelfd +experiment=compare
#   python -m forcelfd +experiment=compare seed=0,1,2,3 experiment.condition=nominal,dry   # another grid
#   python -m forcelfd +experiment=compare experiment.condition=random seed='range(100)'     # random conditions
#   python -m forcelfd +experiment=compare hydra/launcher=slurm hydra.launcher.partition=cpu  # on a cluster
#   python -m forcelfd +experiment=compare robot=panda_tick_mean,mujoco_panda       # both engines (bench/engines.py)
# Every policy runs the combined experiment's episode: its parameters (conf/experiment/combined.yaml) apply.
defaults:
  - combined                          # the combined experiment's settings (same folder)
  - override /sensor: nail_gls_quick  # a cheaper demonstration than combined's (conf/sensor/nail_gls_quick.yaml)
  - override /robot: panda_tick_mean  # the sweep judges single ticks against the grip-force limit: the fingertip
                                      # reading is the tick's mean (conf/robot/panda_tick_mean.yaml)
  - override /hydra/launcher: joblib2  # joblib, two workers (conf/hydra/launcher/joblib2.yaml)

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/compare/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweeper:
    params:                           # the default grid: 4 policies x 5 conditions x 2 seeds = 40 jobs
      experiment.policy: fixed,lfd,hebbian,combined
      experiment.condition: nominal,dry,more_water,early_pour,heavy_slippery
      seed: 0,1
  callbacks:
    compare_summary:
      _target_: forcelfd.experiments.compare.SummaryCallback

experiment:
  name: compare
  policy: combined        # fixed | lfd | hebbian | combined (swept)
  condition: nominal      # a name below, or random: drawn from experiment.random with the seed (swept)
  conditions:             # task overrides per condition, on top of the task (conf/task/cup.yaml + combined's)
    nominal: {}           # 0.2 kg cup, friction 0.7, 0.1 kg of water 2.5 s after lift-off for 1.5 s
    dry:                  # no water: the demonstrated profile alone is enough
      water: {mass_kg: 0.0}
    more_water:           # as much water as the cup weighs
      water: {mass_kg: 0.2}
    early_pour:           # the pour starts as the lift ends, and is quick
      water: {start_s: 1.0, duration_s: 1.0}
    heavy_slippery:       # a heavier, more slippery cup
      object: {mass_kg: 0.3, lateral_friction: 0.5}
    tug:                  # someone pulls the carried cup down by 1 N for a second (conf/disturbance/tug.yaml)
      disturbances: [{name: tug, force_n: [0.0, 0.0, -1.0], start_s: 1.0, duration_s: 1.0, rise_s: 0.1}]
    numb_receptors:       # a third of the fingertip's receptors go dead once the cup is held
      disturbances: [{name: receptor_fault, indices: [0, 3, 6, 9, 12, 15, 18, 21],
                      mode: dead, start_s: 3.0}]
  random:                 # ranges of the random condition [low, high]
    mass_kg: [0.1, 0.4]           # kg, empty cup
    lateral_friction: [0.4, 1.0]  # finger-cup friction
    water_mass_kg: [0.0, 0.3]     # kg
    water_start_s: [1.0, 3.0]     # s after lift-off
    water_duration_s: [1.0, 2.0]  # s
  cache_dir: ${hydra:sweep.dir}/.products  # demonstration and learning products shared by the sweep's jobs
  baselines: []           # one policy per job
  figures: false
