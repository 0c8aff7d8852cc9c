# The cup to grasp and the water poured into it (forcelfd.task.TaskConfig).
name: cup
duration_s: 16.0          # s, length of the hold after lift-off
object:
  name: cup
  mass_kg: 0.2            # kg, empty cup
  radius_m: 0.03          # m
  height_m: 0.10          # m
  lateral_friction: 0.7   # Coulomb coefficient finger-cup
water:
  mass_kg: 0.0            # kg, 0 = no water
  start_s: 12.0           # s after the hold starts (Tada et al.: 12-14 s)
  duration_s: 2.0         # s
  impact_n: 0.3           # N, peak force of the falling water
