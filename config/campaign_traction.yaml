# Ordinary acceleration of a front-wheel-drive car: no braking at all. The engine
# torque on the front axle ramps over 0.5 to 1 s to a friction demand of 0.1 to 0.3
# (what ordinary driving asks), holds and comes off again. The rear wheels roll freely
# and are the reference of the front wheels' slip (driven against non-driven wheels).
# The vehicle, surfaces and sensors are those of the paper campaign (campaign_paper.yaml).
#
# Evaluate with vehicle.driven_axle: front and observer.use_imu: true on the slip
# estimator and the classifier node (`tirefriction accuracy --scenario traction_fwd`
# scores it beside the brakings).
name: traction
seed: 2003
tire_model: brush
manoeuvre: traction
demand: [0.1, 0.3]
speed_mps: [15.0, 25.0]
ramp_s: [0.5, 1.0]
coast_s: 1.0
surfaces:
  - name: dry
    count: 18
    mu_max: [0.85, 1.15]
    stiffness: [27.0, 40.0]
  - name: soapy
    count: 10
    mu_max: [0.45, 0.75]
    stiffness: [24.0, 34.0]
vehicle:
  driven_axle: front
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
