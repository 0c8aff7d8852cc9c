# The nail-imaging force source as Lin et al. describe it (conf/sensor/nail_gls.yaml lists every parameter):
#   python -m forcelfd +experiment=pickplace sensor=nail_gls_paper      # or +experiment=pickplace_paper
defaults:
  - nail_gls
  - _self_

calib_friction: 0.0       # the calibration applies "a designed normal force trajectory in the range of 0 to 8 N"
                          #   (the project: shear up to 0.4x the normal force, round the force cone)
region_grid: 48           # h is "the color reading of all the pixels in the fingernail and surrounding skin":
                          #   one region per pixel of the 48 px normalised image (the project: 12 x 12 cells)
sigma: diag               # a residual weight per pixel, "the weights of all pixels contributing to the estimation"
                          #   (the project: a full Sigma with Ledoit-Wolf shrinkage over the cells' HSV channels)
lag_compensation: false   # the paper notes the ~0.2 s coloration lag and does not invert it (the project: inverted)
