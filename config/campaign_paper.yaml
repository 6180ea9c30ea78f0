# The paper's experiment (Mueller, Uchanski, Hedrick 2003, Sec. 2.1 and 4):
# 28 straight-line crescendo brakings, 18 on dry and 10 on wet and soapy road.
# Only the left-front wheel brakes; the car is in neutral and the rear wheels
# roll freely as the velocity reference. Brake pressure ramps over 2 to 3 s
# until the wheel locks. Wheel speeds come from 50-tooth ABS sensors.
#
# How the noise was set is documented in docs/CALIBRATION.md.
name: paper
seed: 2003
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
  spacing_error: 0.005          # tooth-edge error, fraction of the 7.2 degree pitch
  timer_resolution_s: 1.0e-6
  radius_mismatch: 0.003
  load_ripple: 0.03
  ripple_corner_hz: 8.0
  imu: true
  imu_noise_mps2: 0.05
  imu_bias_mps2: 0.02
