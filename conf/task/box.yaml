# A light, fragile box gripped on two flat faces (forcelfd.task.TaskConfig); python -m forcelfd ... task=box
# Its crush limit is below a fixed 3 N grip and well above the learned minimum m g / (2 mu) = 0.65 N per finger.
name: box
duration_s: 16.0          # s, length of the hold after lift-off
object:
  name: box
  shape: box              # cylinder | box: the fingers close on the two faces normal to the box's y axis
  mass_kg: 0.08           # kg, empty box
  radius_m: 0.03          # m, half-width across the grip (the faces the fingers press are 0.06 m apart)
  depth_m: 0.06           # m, size along the box's x axis (perpendicular to the grip); null = 2 * radius_m
  height_m: 0.08          # m
  lateral_friction: 0.6   # Coulomb coefficient finger-box
  grasp_depth_m: 0.025     # m below the object's top where the fingertips close
  crush_force_n: 2.5      # N per finger; null = never crushed
  crush_window_s: 0.1     # s, a grip above crush_force_n this long crushes the box
  xy_m: [0.5, 0.0]        # m, where the box stands on the table (the robot's table coordinates)
  yaw_rad: 0.0            # rad, its rotation about the vertical (the grasp turns with it)
place:                    # where the box must be set down
  xy_m: null              # m, [x, y]; null = the box's position + the demonstrated carry
                          #   (experiment.demonstrator.transport_m along its yaw)
  yaw_rad: null           # rad; null = the box's yaw
water:
  mass_kg: 0.0            # kg, 0 = no water
  start_s: 12.0           # s on the clock below
  duration_s: 2.0         # s
  clock: liftoff          # liftoff (s after lift-off) or trial (s since the hold trial's start)
  impact_n: 0.3           # N, peak force of the falling water
  splash_s: 0.2           # s, decay of the first impact to the steady stream (half the peak)
  jitter: 0.3             # relative fluctuation of the impact force (seeded, per tick)
disturbances: []          # more disturbances (conf/disturbance/), e.g. [{name: tug, force_n: [0, 0, -1]}]
