# The cup_water experiment's parameters (forcelfd/experiments/cup_water.py), in one place: the cup_water
# overlay takes them as its experiment node, combined and compare as experiment.cup_water.
vision:                 # the camera, a second sensor plugin (conf/sensor/vision.yaml lists its parameters)
  name: vision
max_trials: 8           # learning trials at most; stops once the strain-vision weights converge
start_force_n: 0.3      # N, light grip the fingers close with
ramp_tau_s: 1.0         # s, learning: grip force = start_force_n * exp(t / ramp_tau_s)
ramp_shape: exponential  # learning: the grip's rise before the pick-up, exponential or linear
ramp_rate_n_s: 1.5      # N/s, ramp_shape linear: grip force = start_force_n + ramp_rate_n_s * t
force_cap_n: 10.0       # N, learning: the ramp never exceeds this
lift_speed_m_s: 0.01    # m/s, learning: arm speed while lifting
ramp_after_pickup_per_s: 0.1  # 1/s, learning: after the pick-up the force rises by this fraction per second
lift_after_pickup_s: 4.0  # s, learning: the lift goes on this long after the pick-up
learn_max_s: 6.0        # s, learning: a lift ends after this long even without a pick-up
touch_settle_s: 0.2     # s, both fingers touching this long before the lift / before the network takes over
max_close_s: 3.0        # s, give up closing after this long
hold_settle_s: 4.0      # s, hold: the arm lifts once the network stops raising the grip, or after this long
hold_lift_m: 0.05       # m, hold: lift height
hold_lift_s: 1.0        # s, hold: lift duration (minimum jerk)
approach_s: 1.0         # s, descent to the grasp pose if the robot starts above it
force_window_s: 2.0     # s, averaging window of the hold forces
slip_onset_m_s: 0.002   # m/s, slip speed that marks a slip onset
slip_min_s: 0.02        # s, ... for at least this long (a one-tick contact jitter is no slip)
reaction_band_s: 0.2    # s, window before a slip onset the force rise is measured against
reaction_rise_frac: 0.02  # a rise of the true grip force by this fraction of its onset value is the reaction
exclude_saturated: true  # receptors that hit the rails in the first learning lift are never selected
node_scale: first       # the receptor nodes' baseline and maximum from the first learning lift, or each (refitted)
drop_m: 0.02            # m, a slide this large relative to the hand counts as a drop
cache_dir: null         # a folder a sweep's jobs share the learning in (e.g. ${hydra:sweep.dir}/.products for a
                        #   water sweep: the jobs that learn the same replay the first one's trials); null: each learns
figures: true           # draw figs. 7, 8, 9
video: false            # true: figures/cup_water.mp4 of the hold after learning (fixed camera, water level,
                        #   grip forces on each frame) + figures/cup_water_keyframes.png; about 2 s wall per simulated s
