# Slip-state camera (Tada, Hosoda & Asada): +1 picking-up success, 0 hand stopped, -1 picking-up failure.
name: vision
frame_rate_hz: 30.0       # Hz, camera frame rate
delay_s: 0.02             # s, processing delay of a frame's state
position_noise_m: 0.00005 # m, tracking noise per frame and axis
window_s: 0.067           # s, span of frames a velocity is estimated over
hand_moving_m_s: 0.005    # m/s, below this hand speed the state is 0
follow_ratio: 0.5         # fraction of the hand's speed the cup must follow for +1
failure_frames: 2         # a failure (-1) is reported once this many consecutive frames show it
