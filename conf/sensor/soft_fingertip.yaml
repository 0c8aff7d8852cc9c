# Soft fingertip (Tada, Hosoda & Asada, section II): 24 randomly placed strain gauges and PVDF films in two
# silicone layers per fingertip. Output: raw voltages, 24 per instrumented fingertip.
name: soft_fingertip
placement_seed: 0               # seed of the receptor placement, gains, offsets and the object's texture
n_fingertips: 1                 # instrumented fingertips (paper: 1, for lack of A/D channels)
radius_m: 0.0125                # m, fingertip radius (paper: 25 mm diameter)
length_m: 0.055                 # m, fingertip length (paper: 55 mm)
rod_radius_m: 0.004             # m, radius of the central rod (the bone)
layer_boundary_m: 0.009         # m, radius of the inner/outer layer boundary
contact_radius_m: 0.004         # m, radius of the contact patch on the soft skin
outer_hardness_ratio: 2.0       # Young's modulus outer / inner (outer harder)
strain_gain_v_per_n: 8.0        # V/N, nominal strain-gauge sensitivity
pvdf_gain_v_s_per_n: 0.04       # V*s/N, nominal PVDF sensitivity to the load rate
stick_slip_gain_v_per_n: 4.0    # V/N, PVDF stick-slip response per N of tangential force at full slip
slip_ref_m_s: 0.005             # m/s, slip speed at which stick-slip is half its full strength
texture_gain: 0.05              # relative strain of the object's texture under shallow gauges
gain_spread: 0.5                # log-normal sigma of the random receptor gains
offset_v: 0.05                  # V, standard deviation of the amplifier offsets
tau_surface_s: 0.002            # s, rubber low-pass time constant at the surface
tau_deep_s: 0.015               # s, rubber low-pass time constant at the rod
rail_v: 10.0                    # V, the amplifier clips at +/- rail_v
adc_bits: 12                    # ADC resolution over +/- rail_v
noise_v: 0.005                  # V, white noise standard deviation at the ADC
pvdf_threshold: 0.4             # PVDF node threshold on the normalised magnitude, in (0, 1)
kernel: auto                    # a read tick's model: numba (compiled; pip install ".[fast]"), numpy, or auto
