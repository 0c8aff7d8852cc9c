# MuJoCo Franka Panda + two-finger hand and the task's object on a table (robots/mujoco_panda.py): the same URDF,
# frames, control and contract as robot=panda (PyBullet). Needs the extra: pip install ".[mujoco]".
# One step() is one arm tick (1/arm_hz); MuJoCo runs physics_hz/arm_hz steps inside it, in one mj_step call.
name: mujoco_panda
# --- rates (Lin et al. III-C: hand loop 50 Hz, arm loop 100 Hz)
physics_hz: 500.0             # Hz: MuJoCo's 2 ms step, 5 per tick
arm_hz: 100.0                 # Hz, arm control / step() rate
hand_hz: 50.0                 # Hz, grip force loop rate; arm_hz / hand_hz must be a whole number
# --- hand: grip force loop and finger actuators (as robot=panda)
grip_force_limit_n: 20.0      # N per finger, never exceeded (clamped and reported)
actuator_lag_s: 0.025         # s, first-order time constant of the finger actuators
force_noise_n: 0.1            # N, fingertip force sensor noise (std per axis)
force_kp: 0.1                 # N/N, proportional gain on the force error (against the loop's reference model)
force_ki: 2.0                 # 1/s, integral gain on the force error
grip_lag_compensation: false  # the grip loop inverts the actuator lag
closing_speed_m_s: 0.05       # m/s, finger closing speed in free space (velocity-limited drive)
finger_clearance_m: 0.008     # m, gap between each open fingertip and the object at start="around"
# --- arm: hybrid motion/force control
ik_iterations: 1              # damped-least-squares IK iterations per tick (warm-started at the last targets)
ik_damping: 0.01              # damping of the damped-least-squares IK
max_joint_speed_rad_s: 2.0    # rad/s, arm joint speed limit
arm_force_gain: 0.001         # m/(N*s), admittance along force-controlled translations
arm_torque_gain: 0.01         # rad/(N*m*s), admittance along force-controlled rotations
# --- scene (table top z = 0, robot base at the origin)
table_friction: 0.5           # Coulomb coefficient object-table
object_xy_jitter_m: 0.0       # m, seeded uniform jitter of the object position around task.object.xy_m
approach_height_m: 0.1        # m, pre-grasp height above the grasp pose
start: above                  # reset pose: "above" (hand open above the object) or "around" (fingers open around it)
liftoff_height_m: 0.002       # m, object rise that the observation reports as lifted (object_lifted)
# --- contacts: MuJoCo's defaults (pyramidal cones, no noslip) let a firmly held cup creep 1-6 mm/s
cone: elliptic                # elliptic | pyramidal friction cones
impratio: 10.0                # frictional-to-normal impedance ratio: stiffer friction (elliptic cones)
noslip_iterations: 5          # noslip solver passes after the main solver: a held cup creeps ~0.01 mm/s
