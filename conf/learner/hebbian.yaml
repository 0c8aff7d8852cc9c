# Hebbian sensor and motor networks (Tada, Hosoda & Asada, eqs. 1-7).
name: hebbian
alpha: 0.01               # learning rate of the PVDF-vision weights w^p (eq. 4)
beta: 0.002               # learning rate of the strain-vision weights w^s (eq. 5)
gamma: 0.01               # learning rate of the motor weight w^v (eq. 7)
selection: designer       # designer (paper's rule) | auto (by correlation with vision)
receptors: both           # both | strain (strain gauges only) | pvdf (PVDF films only)
strain_threshold_v: 0.8   # V, designer: keep strain gauges whose maximum output exceeds this (paper: 1.5 V)
n_strain: 4               # auto: strain gauges kept
n_pvdf: 1                 # PVDF films kept (paper: 1)
grip_step_n: 0.005        # N, grip-force increase per tick when S^m > 0: this plus ...
grip_step_frac: 0.09      # ... this fraction of the current grip force
grip_down_ratio: 0.06     # decrease per tick when S^m < 0, as a fraction of the increase (slow release)
grip_rule: relative       # relative: the steps above | sign: the paper's rule, +-sign_step_n per tick by sign(S^m)
sign_step_n: 0.035        # N, grip_rule sign: step per tick (0.3 N -> 3.68 N, a 0.3 kg cup at friction 0.4, in 1 s at 100 Hz)
converge_tol: 0.05        # converged when a trial changes w^s by less than this fraction of its norm
hold_pickup: unseen       # after learning (v = 0) the pick-up instant is unseen: s^a = 0 | learned: keep the learned s^a
