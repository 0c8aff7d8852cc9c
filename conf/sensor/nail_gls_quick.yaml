# nail_gls (conf/sensor/nail_gls.yaml) on its reduced run: smaller images, shorter calibration sets, no
# oracle GLS; the compare sweep's demonstrations (about 3x faster to calibrate, a few 0.01 N less accurate).
defaults:
  - nail_gls
  - _self_

image_size_px: 48     # px
calib_duration_s: 8.0 # s per calibration set
oracle: false         # no oracle GLS fitted on the true colour response
