# A steady pull on the held object (forcelfd.disturbances.push): task.disturbances=[{name: tug, ...}].
name: tug
force_n: [0.0, 0.0, -1.0]   # N, the pull [x, y, z] in the world frame, at the object's centre
start_s: 1.0                # s after lift-off
duration_s: 1.0             # s
rise_s: 0.1                 # s, rise and fall (minimum jerk)
