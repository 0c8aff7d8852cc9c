name: loadcell
noise_n: 0.05   # N
rate_hz: 100.0  # Hz
