# The cup to grasp and the water poured into it (forcelfd.task.TaskConfig).
name: cup
duration_s: 16.0          # s, length of the hold after lift-off
object:
  name: cup
  shape: cylinder         # cylinder | box
  mass_kg: 0.2            # kg, empty cup
  radius_m: 0.03          # m, the cup's radius: half the grip width
  depth_m: null           # m, box only (a cylinder's depth is its diameter)
  height_m: 0.10          # m
  lateral_friction: 0.7   # Coulomb coefficient finger-cup
  grasp_depth_m: 0.025     # m below the object's top where the fingertips close
  crush_force_n: null     # N per finger; null = the cup is never crushed
  crush_window_s: 0.1     # s, a grip above crush_force_n this long crushes the object
  xy_m: [0.5, 0.0]        # m, where the cup stands on the table (the robot's table coordinates)
  yaw_rad: 0.0            # rad, its rotation about the vertical (the grasp turns with it)
place:                    # where the cup must be set down
  xy_m: null              # m, [x, y]; null = the cup's position + the demonstrated carry
                          #   (experiment.demonstrator.transport_m along the cup's yaw)
  yaw_rad: null           # rad; null = the cup's yaw
water:
  mass_kg: 0.0            # kg, 0 = no water
  start_s: 12.0           # s on the clock below (Tada et al.: 12-14 s)
  duration_s: 2.0         # s
  clock: liftoff          # the pour's clock: liftoff (s after lift-off) or trial (s since the hold trial's start,
                          #   the time axis of Tada et al.'s fig. 9)
  impact_n: 0.3           # N, peak force of the falling water
  splash_s: 0.2           # s, decay of the first impact to the steady stream (half the peak)
  jitter: 0.3             # relative fluctuation of the impact force (seeded, per tick)
disturbances: []          # more disturbances (conf/disturbance/), e.g. [{name: tug, force_n: [0, 0, -1]}]
