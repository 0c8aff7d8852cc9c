# A sinusoidal force on the held object (forcelfd.disturbances.push).
name: shake
amplitude_n: 1.0          # N
axis: [0.0, 1.0, 0.0]     # direction in the world frame (normalised)
frequency_hz: 5.0         # Hz
start_s: 1.0              # s after lift-off
duration_s: 1.0           # s
