# The Hebbian networks as Tada, Hosoda & Asada wrote them (conf/learner/hebbian.yaml lists every parameter):
#   python -m forcelfd +experiment=cup_water learner=hebbian_paper      # or +experiment=cup_water_paper
defaults:
  - hebbian
  - _self_

grip_rule: sign           # the grip rises or falls "discretely by a sign of the controller output"
sign_step_n: 0.035        # N per tick (the paper gives none: 0.3 N to a 0.3 kg cup's 3.68 N at friction 0.4 in 1 s)
strain_threshold_v: 1.5   # V, the paper's 1.5 V; the project's amplifier chain (+-10 V, 12 bits) is taken at the
                          #   paper's volt scale (learners/hebbian.py, "Receptors": the mapping)
hold_pickup: learned      # the hold keeps S^a of the last pick-up learned (the paper changes nothing in eq. 5)
