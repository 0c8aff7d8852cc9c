# A fingertip force sensor that fails (forcelfd.disturbances.faults): dead (0 N), stuck, or NaN.
name: force_sensor_fault
start_s: 0.0              # s since reset
duration_s: null          # s; null = to the end of the run
finger: 0                 # fingertip index (0 = left on the panda)
mode: dead                # dead | stuck | nan
