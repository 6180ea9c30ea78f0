# A light compact car on Burckhardt-shaped tyres: the paper's test (front-left wheel
# braked, rear wheels rolling freely as the velocity reference) on another vehicle.
#
# Burckhardt's curve bends over more gently than the brush model's, and its tyres are
# a little softer than the paper car's. `tirefriction accuracy` scores every method on
# it with these vehicle parameters in the estimator, as a fleet would know them.
name: compact
seed: 2003
tire_model: burckhardt
speed_mps: [15.0, 25.0]
ramp_s: [2.0, 3.0]
coast_s: 1.0
lock_torque_factor: 1.3
surfaces:
  - name: dry
    count: 18
    mu_max: [0.85, 1.15]
    stiffness: [20.0, 30.0]
  - name: soapy
    count: 10
    mu_max: [0.45, 0.75]
    stiffness: [17.5, 26.5]     # about 12% softer, as on the paper car
vehicle:
  mass_kg: 1150.0
  wheel_radius_m: 0.29
  wheel_inertia_kgm2: 0.9
  wheel_mass_kg: 16.0
  cg_to_front_m: 1.0
  cg_to_rear_m: 1.5
  cg_height_m: 0.52
  pitch_inertia_kgm2: 1600.0
  front_spring_npm: 26000.0
  rear_spring_npm: 22000.0
  front_damper_nspm: 2600.0
  rear_damper_nspm: 2300.0
  drag_coefficient_kgpm: 0.35
  rolling_resistance: 0.011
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
