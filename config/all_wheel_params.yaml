# Estimator parameters for every wheel braking (config/campaign_all_wheel.yaml):
# the ground speed from the state estimator (reference speed, IMU, wheels).
slip_estimator_node:
  ros__parameters:
    wheels.braked: [wheel_fl, wheel_fr, wheel_rl, wheel_rr]
    wheels.reference: []
    observer.use_reference_speed: true
mu_max_classifier_node:
  ros__parameters:
    wheels.braked: [wheel_fl, wheel_fr, wheel_rl, wheel_rr]
    wheels.reference: []
wheel_speed_node:
  ros__parameters:
    wheels.braked: [wheel_fl, wheel_fr, wheel_rl, wheel_rr]
    wheels.reference: []
