# The pickplace experiment's parameters (forcelfd/experiments/pickplace.py), in one place: the pickplace
# overlay takes them as its experiment node, combined and compare as experiment.pickplace.
n_demos: 3                  # demonstrated trials (the paper: 3)
n_cameras: 2                # cameras tracking the fingertips (the paper: 2 on circular rails)
camera_position_sd_m: 0.001 # m, fingertip tracking noise per camera
camera_angle_sd_rad: 0.01   # rad, orientation tracking noise per camera
flexiforce:                 # thin-film sensors on the cup, read alongside (fig. 7-8); {} = none
  name: flexiforce
approach_s: 1.5             # s, robot start -> first trajectory pose, fingers open
contact_force_n: 0.25       # N, desired grip above which the grip is force-controlled
release_clearance_m: 0.02  # m, finger gap from the cup on release
tare_s: 0.3                 # s, fingers free at the start of each recording: that estimate is the zero
settle_s: 0.5               # s, after the trajectory, before judging the place
frame_yaw_rad: 0.0          # rad, the demonstrator's table turned about the vertical through the robot's base
demo_object_xy_m: [0.5, 0.0]  # m, where the demonstrations' cup stands (the robot's table coordinates); the
                            #   target is demonstrator.transport_m further along +x
demo_spread_m: 0.0          # m, each demonstration's cup and target drawn (seeded) within this radius of those
                            #   (0 = the paper's single pose); the robot's cup and target are task.object, task.place
lift_fraction: 0.5          # 'lifted' once the cup rose this share of the demonstrated lift
place_tolerance_m: 0.02     # m, 'placed' within this distance of the target (task.place)
landing_m: 0.005            # m, path heights within this band over the grasp height bend smoothly onto it (0: clamp)
lift_force_tolerance: 0.1   # force-gated lift (Lin et al.): the arm holds after the grasp until the measured
                            #   grip is within this fraction of the learned force; 1 = no gate
force_gate_s: 2.0           # s, the run ends, unsuccessful, if the grip has not got there in this long
demonstrations: null        # a LeRobot dataset folder of recorded demonstrations (skips calibration and the
                            #   simulated demonstrator; python -m forcelfd.dataset); null: simulate them
demo_pose_feature: action.fingertip_pose   # its fingertip poses: 6 (x, y, z, roll, pitch, yaw) or 7 (x, y, z,
                                           #   qx, qy, qz, qw) values per finger
demo_force_feature: action.fingertip_force # its fingertip forces: 3 (normal, shear x, shear y N) or 1 per finger
demo_frame_features: null   # {object: feature, place: feature} the task frames come from (first / last frame);
                            #   null: the episodes' metadata (what forcelfd exports)
figures: true
video: false                # true: figures/pickplace.mp4 of the robot's execution (fixed camera, grip forces on
                            #   each frame) + figures/pickplace_keyframes.png; about 2 s wall per simulated s
demonstrator:               # the simulated human (forcelfd/experiments/demonstrator.py)
  margin_mean: 0.25         # grip safety margin over the slip limit (humans: 10-40 %)
  lift_height_m: 0.10       # m
  transport_m: 0.15         # m, sideways carry (+x) of the demonstrations, and of the task when task.place.xy_m is null
