# @package _global_
# Dry run: build every configured plugin and the task from config, run nothing.
#   python -m forcelfd +experiment=check sensor=soft_fingertip
experiment:
  name: check
  kinds: [sensor, learner, robot]
