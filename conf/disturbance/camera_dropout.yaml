# Dropped camera frames (forcelfd.disturbances.faults): a lost tick shows the last state that came through.
name: camera_dropout
start_s: 0.0              # s since reset
duration_s: null          # s; null = to the end of the run
drop_fraction: 0.3        # fraction of ticks whose camera state is lost (seeded)
