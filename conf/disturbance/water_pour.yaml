# Water poured into the held object (forcelfd.disturbances.pour): the scene adds it for task.water, whose keys
# these are; listed in task.disturbances it pours a second stream.
name: water_pour
mass_kg: 0.0            # kg poured; 0 = none
start_s: 12.0           # s on the clock below
duration_s: 2.0         # s
clock: liftoff          # liftoff (s after lift-off) or trial (s since the trial's start)
impact_n: 0.3           # N, peak downward push of the falling water at first impact
splash_s: 0.2           # s, decay of that impact to half its peak (the steady stream)
jitter: 0.3             # relative fluctuation of the push (seeded, per tick)
