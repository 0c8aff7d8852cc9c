# PyBullet Franka Panda + two-finger hand and the task's object on a table (robots/panda.py); the scene's
# loads (water, pushes: forcelfd.scene) act on the object.
# One step() is one arm tick (1/arm_hz); physics runs physics_hz/arm_hz substeps inside it.
name: panda
gui: false                    # open the PyBullet GUI instead of running headless (DIRECT)
gui_speed: 1.0                # with gui: simulated s per wall s (1 = real time, 0 = unpaced)
# --- rates (Lin et al. III-C: hand loop 50 Hz, arm loop 100 Hz)
physics_hz: 300.0             # Hz, >= 240; a multiple of arm_hz moves the arm smoothest (300 = 3 substeps)
arm_hz: 100.0                 # Hz, arm control / step() rate
hand_hz: 50.0                 # Hz, grip force loop rate; arm_hz / hand_hz must be a whole number
solver_iterations: 10         # Bullet constraint solver iterations per physics step
# --- hand: grip force loop and finger actuators
grip_force_limit_n: 20.0      # N per finger, never exceeded (clamped and reported); URDF effort 20 N
actuator_lag_s: 0.025         # s, first-order time constant of the finger actuators
force_noise_n: 0.1            # N, fingertip force sensor noise (std per axis)
sensor_1khz: false            # also sample fingertip forces at 1 kHz (needs physics_hz a multiple of 1000)
force_reading: last_step      # fingertip forces each tick: last_step (one engine call per tick) or tick_mean (mean over its steps)
force_kp: 0.1                 # N/N, proportional gain on the force error (against the loop's reference model)
force_ki: 2.0                 # 1/s, integral gain on the force error
grip_lag_compensation: false  # the grip loop inverts the actuator lag (force lag: half a loop period, not actuator_lag_s more)
closing_speed_m_s: 0.05       # m/s, finger closing speed in free space (velocity-limited drive)
finger_clearance_m: 0.008     # m, gap between each open fingertip and the cup at start="around"
# --- arm: hybrid motion/force control
arm_position_gain: 0.02       # Bullet position-servo gain per physics step (motion comes from velocity feed-forward)
ik_iterations: 5              # inverse-kinematics iterations per tick (warm-started at the current state)
ik_damping: null             # per-joint damping of the damped-least-squares IK; null: PyBullet's own
                             # (ik_iterations=1 ik_damping=0.06: the same error per tick at 40 % of the cost)
ik_settle_rad: 2.0e-05        # rad: an unchanged target is re-solved until a solve moves no joint more and the
                             # hand comes no closer (1 um); then the servos hold without IK (0: solve every tick)
max_joint_speed_rad_s: 2.0    # rad/s, arm joint speed limit
arm_force_gain: 0.001         # m/(N*s), admittance along force-controlled translations
arm_torque_gain: 0.01         # rad/(N*m*s), admittance along force-controlled rotations
gravity_compensation: true    # feed the arm's gravity torques forward (removes the servo's sag)
# --- scene (table top z = 0, robot base at the origin)
table_friction: 0.5           # Coulomb coefficient cup-table
cup_xy_m: null                # removed: the cup's position is the task's, task.object.xy_m (set, it stops the run)
cup_xy_jitter_m: 0.0          # m, seeded uniform jitter of the cup position around task.object.xy_m
approach_height_m: 0.1        # m, pre-grasp height above the grasp pose
start: above                  # reset pose: "above" (hand open above the cup) or "around" (fingers open around it)
liftoff_height_m: 0.002       # m, cup rise that the observation reports as lifted (object_lifted)
# --- removed: the water pour is the scene's (task.water); set, they stop the run naming the new key
water_splash_s: null          # now task.water.splash_s
water_jitter: null            # now task.water.jitter
grasp_depth_m: null           # now task.object.grasp_depth_m
