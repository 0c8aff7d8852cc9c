# FlexiForce thin-film sensors on the object (Lin et al. IV-A, fig. 8): 1-D normal force only (shear
# outputs are 0 with infinite variance), repeatability 75-91 % worst at low force (Park 1999),
# hysteresis, creep, noise. calibrate() fits a line to known loads per finger's sensor.
name: flexiforce
rate_hz: 100.0                # Hz, sampling rate of the sensor's DAQ
full_scale_n: 20.0            # N, full scale; readings clip there (marked "saturated")
repeatability_low: 0.75       # 1, repeatability (1 - CV across loadings) at low_force_n
repeatability_high: 0.91      # 1, repeatability at high_force_n
low_force_n: 1.0              # N, force where repeatability_low holds
high_force_n: 8.0             # N, force where repeatability_high holds
hysteresis: 0.03              # 1, largest loading/unloading difference / full scale (mid-range)
hysteresis_rate_n_s: 1.0      # N/s, force rate at which the hysteresis is fully on
creep_per_decade: 0.03        # 1, relative growth of the reading per decade of time under load
noise_n: 0.08                 # N, white noise of the reading (std)
threshold_n: 0.15             # N, activation threshold: lower forces read 0
adc_bits: 10                  # 1, ADC resolution over full scale
sensitivity_spread: 0.2       # 1, sensor-to-sensor sensitivity spread (std), removed by calibrate()
calib_loads_n: [0.5, 1.0, 2.0, 4.0, 6.0, 8.0]   # N, known loads applied by calibrate()
calib_repeats: 5              # 1, loadings per calibration load
