# Ordinary braking: every wheel brakes with the brake distribution of the vehicle
# (vehicle.brake_front_share, the front axle's share), so no wheel rolls freely.
# A GNSS/radar ground speed comes on /vehicle/reference_speed at 20 Hz with 0.03 m/s
# noise, and the ESC's brake torque per wheel on /vehicle/brake_torque. The vehicle,
# surfaces and sensors are those of the paper campaign (campaign_paper.yaml).
#
# Evaluate with wheels.braked listing every wheel, an empty wheels.reference and
# observer.use_reference_speed: true (config/all_wheel_params.yaml).
name: all_wheel
seed: 2003
tire_model: brush
speed_mps: [15.0, 25.0]
ramp_s: [2.0, 3.0]
coast_s: 1.0
lock_torque_factor: 1.6         # load transfer: the front wheels need more torque to lock
surfaces:
  - name: dry
    count: 18
    mu_max: [0.85, 1.15]
    stiffness: [27.0, 40.0]
  - name: soapy
    count: 10
    mu_max: [0.45, 0.75]
    stiffness: [24.0, 34.0]
  - name: split                 # left wheels dry, right wheels soapy
    count: 0
    mu_max: [0.85, 1.15]
    stiffness: [27.0, 40.0]
    right: soapy
vehicle:
  brake_front_share: 0.7
wheels:
  names: [wheel_fl, wheel_fr, wheel_rl, wheel_rr]
  braked: [wheel_fl, wheel_fr, wheel_rl, wheel_rr]
  reference: []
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
  reference_rate_hz: 20.0
  reference_noise_mps: 0.03
  reference_latency_s: 0.0
  brake_torque: true
  brake_torque_error: 0.03
