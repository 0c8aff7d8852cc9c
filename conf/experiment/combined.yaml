# @package _global_
# Lin et al. + Tada et al.: the grip force learned from demonstration (GMR) is the nominal grip, the Hebbian
# networks adapt a gain on it while the robot carries the cup and water is poured in.
#   python -m forcelfd +experiment=combined
#   python -m forcelfd +experiment=combined task.water.mass_kg=0.2 task.object.lateral_friction=0.5 seed=3
# The demonstrated carry is short; the hold extension keeps the gripper at the top of the carry until
# task.duration_s after lift-off, and the robot pours task.water.start_s after lift-off.
defaults:
  - override /sensor: nail_gls        # the demonstrations' force source (experiment.demo_sensor)
  - override /learner: gmm_gmr        # the demonstrations' learner
  - override /robot: panda

learner:
  n_components: 6         # Gaussians of the GMR: with six (instead of Lin et al.'s four) the trajectory follows the
                          #   demonstrated place and release closely enough to set the cup down within 1 cm

robot:
  grasp_depth_m: 0.032    # m below the rim: low on the cup, as in cup_water where the grasp is learned

task:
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
  pickplace:              # pickplace's parameters (conf/experiment/pickplace.yaml) for the demonstrations,
    n_demos: 3            #   the trajectory's execution and the judging; unset ones keep their defaults
    approach_s: 1.5       # s, robot start -> first trajectory pose, fingers open
    contact_force_n: 0.25 # N, desired grip above which the grip is force-controlled
    release_clearance_m: 0.02  # m, finger gap from the cup on release
    settle_s: 0.5         # s, after the trajectory, before judging the place
    lift_fraction: 0.5    # 'lifted' once the cup rose this share of the demonstrated lift
    place_tolerance_m: 0.02  # m, 'placed' within this distance of the demonstrated place
    demonstrator:
      margin_mean: 0.25   # grip safety margin over the empty cup's slip limit (humans: 10-40 %)
      lift_height_m: 0.10 # m
      transport_m: 0.15   # m, sideways carry
  cup_water:              # cup_water's parameters (conf/experiment/cup_water.yaml) for the learning trials
    max_trials: 8         #   and the hold metrics; unset ones keep their defaults
    start_force_n: 0.3    # N, light grip the fingers close with (also the hebbian baseline's start)
    touch_settle_s: 0.2   # s, both fingers touching this long before the networks take over
    force_window_s: 1.5   # s, averaging window of the hold forces (before the pour, end of the hold)
    slip_onset_m_s: 0.002 # m/s, slip speed that marks a slip onset
    drop_m: 0.02          # m, a slide this large relative to the hand counts as a drop
  clock_ramp_s: 0.5       # s, the trajectory's clock slows to the hold and speeds up after it over this long
  force_cap_fraction: 0.75 # no grip command above this share of robot.grip_force_limit_n (margin for contact transients)
  max_force_ratio: 1.6    # success: hold forces at most this many times the analytic minimum
  max_slip_mm: 3.0        # mm, success: slip of the cup while held below this
  fixed_grip_n: 3.0       # N, grip of the fixed policy (when a baseline)
  baselines: [lfd, hebbian]  # the same episode with one parent's grip alone (fixed, lfd, hebbian); [] = none
  figures: true
