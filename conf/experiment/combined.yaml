# @package _global_
# Lin et al. + Tada et al.: the grip force learned from demonstration (GMR) is the nominal grip, the Hebbian
# networks adapt a gain on it while the robot carries the cup and water is poured in.
#   python -m forcelfd +experiment=combined
#   python -m forcelfd +experiment=combined task.water.mass_kg=0.2 task.object.lateral_friction=0.5 seed=3
# The demonstrated carry is short; the hold extension keeps the gripper at the top of the carry until
# task.duration_s after lift-off, and the robot pours task.water.start_s after lift-off.
defaults:
  - /experiment_params/pickplace@experiment.pickplace   # pickplace's parameters (conf/experiment_params/pickplace.yaml)
  - /experiment_params/cup_water@experiment.cup_water   # cup_water's (conf/experiment_params/cup_water.yaml)
  - override /sensor: nail_gls        # the demonstrations' force source (experiment.demo_sensor)
  - override /learner: gmm_gmr6       # the demonstrations' learner: GMM/GMR with six Gaussians
  - override /robot: panda

task:
  object:
    grasp_depth_m: 0.032  # m below the rim: low on the cup, as in cup_water where the grasp is learned
  duration_s: 6.0         # s, hold at the top of the carry after lift-off (the hold extension)
  water:
    mass_kg: 0.1          # kg poured into the carried cup (half the empty cup's mass)
    start_s: 2.5          # s after lift-off
    duration_s: 1.5       # s

experiment:
  name: combined
  demo_sensor: ${sensor}  # force source of the demonstrations: the sensor group (conf/sensor/nail_gls.yaml)
  tactile:                # the robot's soft fingertip (conf/sensor/soft_fingertip.yaml lists its parameters)
    name: soft_fingertip
  vision:                 # the slip-state camera of the learning trials (conf/sensor/vision.yaml)
    name: vision
  grasp_learner:          # the Hebbian networks (conf/learner/hebbian.yaml)
    name: hebbian
  pickplace: {}           # pickplace's parameters for the demonstrations, the trajectory's execution and the
                          #   judging (composed from conf/experiment_params/pickplace.yaml; its flexiforce and
                          #   figures are not used); override any, e.g. experiment.pickplace.n_demos=5
  cup_water:              # cup_water's parameters for the learning trials and the hold metrics (composed from
    force_window_s: 1.5   #   conf/experiment_params/cup_water.yaml; its vision and figures are not used);
                          #   s, averaging window of the hold forces: the combined hold is 6 s, not 16
  clock_ramp_s: 0.5       # s, the trajectory's clock slows to the hold and speeds up after it over this long
  force_cap_fraction: 0.75 # no grip command above this share of robot.grip_force_limit_n (margin for contact transients)
  still_grasp: true       # the hand stays where it closed on the cup until the lift (not the GMR's mm wobble)
  max_force_ratio: 1.6    # success: hold forces at most this many times the analytic minimum
  max_slip_mm: 3.0        # mm, success: slip of the cup while held below this
  fixed_grip_n: 3.0       # N, grip of the fixed policy (when a baseline)
  baselines: [lfd, hebbian]  # the same episode with one parent's grip alone (fixed, lfd, hebbian); [] = none
  figures: true
  video: false            # true: figures/combined.mp4 of the combined episode (fixed camera, water level, grip
                          #   forces on each frame) + figures/combined_keyframes.png; about 2 s wall per simulated s
