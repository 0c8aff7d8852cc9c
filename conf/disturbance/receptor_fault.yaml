# Tactile receptors that fail (forcelfd.disturbances.faults): dead (0 V), stuck at their last value, or NaN.
name: receptor_fault
start_s: 0.0              # s since reset
duration_s: null          # s; null = to the end of the run
indices: [0]              # indices of the failing receptor outputs
mode: dead                # dead | stuck | nan
