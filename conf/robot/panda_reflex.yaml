# The panda backend with the hand loop a slip reflex needs (cup_water): the grip loop at the control rate, so each
# grip increment of the networks acts on its tick, and the finger actuator's lag inverted (see panda.yaml). With
# the 50 Hz loop behind a 25 ms actuator a 0.1 kg cup slid 3.1-4.6 mm at the pour's first impact.
#   python -m forcelfd +experiment=cup_water robot=panda     # the plain backend (the paper preset's loop)
defaults:
  - panda
  - _self_

hand_hz: 100.0                # Hz, the grip loop at the control rate
grip_lag_compensation: true   # the loop inverts the finger actuator's lag
