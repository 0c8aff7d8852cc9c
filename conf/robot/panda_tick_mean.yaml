# The panda backend with fingertip forces averaged over each tick's physics steps (compare): a sweep that judges
# single ticks against the grip-force limit must not read one step's contact impulse as a tick's squeeze
# (robots/panda.py, "Sensing"; about 20 % more per tick than last_step).
defaults:
  - panda
  - _self_

force_reading: tick_mean
