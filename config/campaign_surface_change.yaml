# A drive from dry road onto soapy road and back: six crescendo brakings of
# the paper's experiment (config/campaign_paper.yaml: the same car, sensors
# and ranges), two on each stretch, in this order. `tirefriction simulate
# --drive` puts them into one bag, one after another, with the true mu_max
# changing at the first braking on each new surface.
name: surface_change
seed: 2010
tire_model: brush
speed_mps: [15.0, 25.0]
ramp_s: [2.0, 3.0]
coast_s: 1.0
lock_torque_factor: 1.3
surfaces:
  - name: dry
    count: 2
    mu_max: [0.85, 1.15]
    stiffness: [27.0, 40.0]
  - name: soapy
    count: 2
    mu_max: [0.45, 0.75]
    stiffness: [24.0, 34.0]
  - name: dry
    count: 2
    mu_max: [0.85, 1.15]
    stiffness: [27.0, 40.0]
wheels:
  names: [wheel_fl, wheel_fr, wheel_rl, wheel_rr]
  braked: [wheel_fl]
  reference: [wheel_rl, wheel_rr]
sensors:
  sample_rate_hz: 100.0
  teeth: 50
  spacing_error: 0.005
  timer_resolution_s: 1.0e-6
  radius_mismatch: 0.003
  load_ripple: 0.03
  ripple_corner_hz: 8.0
  imu: true
  imu_noise_mps2: 0.05
  imu_bias_mps2: 0.02
