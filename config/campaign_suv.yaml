# A heavy SUV on stiff Magic-Formula tyres: the paper's test (front-left wheel braked,
# rear wheels rolling freely as the velocity reference) on another vehicle.
#
# Its tyres are about 2.3 times stiffer than the paper car's, so the dry-road slope
# lies near 70 instead of 32: the default thresholds, calibrated on the paper car,
# call every braking dry. `tirefriction accuracy` scores every method on it with
# these vehicle parameters in the estimator, as a fleet would know them.
name: suv
seed: 2003
tire_model: magic_formula
speed_mps: [15.0, 25.0]
ramp_s: [2.0, 3.0]
coast_s: 1.0
lock_torque_factor: 1.3
surfaces:
  - name: dry
    count: 18
    mu_max: [0.85, 1.15]
    stiffness: [60.0, 90.0]
  - name: soapy
    count: 10
    mu_max: [0.45, 0.75]
    stiffness: [53.0, 79.0]     # about 12% softer, as on the paper car
vehicle:
  mass_kg: 2300.0
  wheel_radius_m: 0.37
  wheel_inertia_kgm2: 2.1
  wheel_mass_kg: 32.0
  cg_to_front_m: 1.35
  cg_to_rear_m: 1.55
  cg_height_m: 0.72
  pitch_inertia_kgm2: 4600.0
  front_spring_npm: 48000.0
  rear_spring_npm: 46000.0
  front_damper_nspm: 4600.0
  rear_damper_nspm: 4400.0
  drag_coefficient_kgpm: 0.55
  rolling_resistance: 0.013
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
