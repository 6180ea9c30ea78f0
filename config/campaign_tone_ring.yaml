# The paper's experiment (config/campaign_paper.yaml) on tone rings with twice
# the tooth-spacing error: 1% of the pitch, as on a worn or cheap ring. The speed
# noise it makes is periodic in wheel angle, which observer.tone_ring_correction
# learns and cancels.
name: tone_ring
seed: 2020
tire_model: brush
speed_mps: [15.0, 25.0]
ramp_s: [2.0, 3.0]
coast_s: 1.0
lock_torque_factor: 1.3
surfaces:
  - name: dry
    count: 18
    mu_max: [0.85, 1.15]        # Fig. 10 range
    stiffness: [27.0, 40.0]     # tyre temperature and pressure vary from run to run
  - name: soapy
    count: 10
    mu_max: [0.45, 0.75]        # Fig. 10 range
    stiffness: [24.0, 34.0]     # about 12% softer: the inter-layer effect of Sec. 3.2
wheels:
  names: [wheel_fl, wheel_fr, wheel_rl, wheel_rr]
  braked: [wheel_fl]
  reference: [wheel_rl, wheel_rr]
sensors:
  sample_rate_hz: 100.0
  teeth: 50
  spacing_error: 0.01           # a worn or cheap ring: 1% of the pitch
  timer_resolution_s: 1.0e-6
  radius_mismatch: 0.003
  load_ripple: 0.03
  ripple_corner_hz: 8.0
  imu: true
  imu_noise_mps2: 0.05
  imu_bias_mps2: 0.02
