# Nail-imaging force source (Lin et al. II-B, III-A, IV-A): a simulated 30 fps nail camera, an OpenCV
# pipeline (segment, register, normalise, HSV, fixed regions) and a GLS model per finger (eq. 1).
# Calibration station: 0-8 N normal with shears over the force cone, force sensor at 1 kHz, 3 sets
# (fit on 2, validate on 1; the paper: 0.3012 N RMS). For a fast reduced run lower image_size_px
# and calib_duration_s, e.g. sensor.image_size_px=48 sensor.calib_duration_s=8 sensor.oracle=false.
name: nail_gls

# --- camera and finger
image_size_px: 64             # px, camera image side (even: 2x2 Bayer mosaic), [32, 512]
fps: 30.0                     # Hz, camera frame rate (the paper's Point Grey Flea)
exposure_s: 0.01              # s, exposure per frame; the 1 kHz force is averaged over it
finger_width_frac: 0.40       # 1, finger width / image side
n_response_fields: 10         # 1, random colour-response fields per finger (nail blanching, skin pooling)
response_amplitude_dn: 45.0   # DN, colour change per unit field response
response_nonlinearity: 0.6    # 1, saturation of the response tanh(g z)/g, g ~ this x U(0.5, 1.5); 0 = linear
read_noise_dn: 1.5            # DN, read noise per photosite
shot_noise: 0.04              # DN^2/DN, shot-noise variance per DN of signal
jpeg_quality: 90              # 1, JPEG quality of the camera stream (0 = uncompressed), [0, 100]
flicker: 0.005                # 1, per-frame relative light fluctuation (std)
vignetting: 0.12              # 1, relative light fall-off at the image corners
tau_load_s: 0.15              # s, coloration time constant while loading (paper: typically ~0.2 s)
tau_unload_s: 0.25            # s, coloration time constant while unloading

# --- stations: light and pose (the pipeline's white balance and HSV carry the calibration across)
calib_gain: 1.0               # 1, calibration-station light gain
calib_offset_dn: 0.0          # DN, calibration-station light offset (ambient flare)
calib_colour_temp: 0.0        # 1, calibration-station colour temperature (+ warmer: R up, B down), (-0.5, 0.5)
demo_gain: 0.85               # 1, demonstration-station light gain
demo_offset_dn: 1.0           # DN, demonstration-station light offset (white balance cannot undo it)
demo_colour_temp: 0.05        # 1, demonstration-station colour temperature, (-0.5, 0.5)
calib_jitter_px: 1.0          # px, calibration pose jitter, translation (std; finger restrained)
calib_jitter_deg: 2.0         # deg, calibration pose jitter, rotation (std)
calib_jitter_scale: 0.02      # 1, calibration pose jitter, relative scale (std)
demo_jitter_px: 3.0           # px, demonstration pose jitter, translation (std)
demo_jitter_deg: 6.0          # deg, demonstration pose jitter, rotation (std)
demo_jitter_scale: 0.05       # 1, demonstration pose jitter, relative scale (std)
jitter_corr_s: 0.3            # s, correlation time of the pose jitter
demo_dropout_rate_hz: 0.2     # 1/s, occlusions of the fingertip per second at the demonstration
demo_dropout_s: 0.2           # s, duration of one occlusion

# --- calibration station (fig. 3)
calib_n_sets: 3               # 1, calibration sets per finger: fit on all but the last, validate on it
calib_duration_s: 20.0        # s, duration of one set (600 frames at 30 fps)
calib_max_normal_n: 8.0       # N, largest normal force (the paper: 0-8 N)
calib_friction: 0.4           # 1, shear limit / normal force (force cone)
calib_sweeps: 1.0             # 1, normal-force sweeps 0 -> max -> 0 per set
calib_turns: 1.5              # 1, turns of the shear direction round the cone per set
calib_step_s: 0.3             # s, staircase interval of the force controller (the paper: 0.3 s)
force_rate_hz: 1000.0         # Hz, force-sensor (Nano17) sampling rate
force_noise_n: 0.005          # N, force-sensor noise (std per sample)
control_error_n: 0.03         # N, force-controller tracking error (RMS; the paper: 0.02-0.04 N)
control_tau_s: 0.06           # s, force-controller time constant (settling < 0.25 s)

# --- pipeline
norm_size_px: 48              # px, side of the normalised fingertip image
region_grid: 12               # 1, grid x grid cells (a divisor of norm_size_px); cells inside the finger are the regions
region_fill: 0.30             # 1, fraction of the normalised image the finger's area is scaled to
white_balance: true           # white-balance every frame on the grey backdrop
min_iou: 0.90                 # 1, least mask overlap with the reference, else "bad registration"
max_saturated_frac: 0.02      # 1, largest fraction of clipped (>= 250 DN) fingertip pixels, else "saturated"
hsv_of: regions               # "regions": HSV of each region's mean colour; "pixels": mean of per-pixel HSV
finger_enters_from: none      # image border the finger reaches in from (a camera close to the nail): none | top |
                              # bottom | left | right | auto. none: the whole fingertip must be in view (a contour
                              # touching any border is "finger out of view"). A side: contours may touch that border
                              # (no other); the tip points away from it and only the distal part (1.2 finger widths
                              # from the tip) is registered, in every frame, the reference and regions cut alike.
                              # auto: per frame the one border touched (frames touching none: the calibration's side)

# --- GLS estimator
sigma: full                   # residual covariance: "full" (HSV channels of a region share pixel noise) or "diag"
shrinkage: auto               # 1, shrinkage of a full Sigma to its diagonal, [0, 1], or "auto" (Ledoit-Wolf)
lag_compensation: true        # invert the coloration lag: fit on the lagged force, add tau df/dt to estimates (false = lag_tau_s 0)
lag_tau_s: auto               # s, coloration time constant inverted: auto = fitted per finger on the calibration
                              # (fit) sets alone, minimising the lag-inverted GLS's held-out-block RMS (the final
                              # validation set is not seen); a number = a known finger's value, fixed; 0 = none.
                              # Saved with each model (a model saved without it keeps the tau it was fitted with)
lag_window_s: 0.3             # s, window of the slope estimate for lag compensation
oracle: true                  # also report an oracle GLS given the simulator's true linearised model (costs time)
