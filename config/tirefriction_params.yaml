# Default parameters of the estimator nodes (ROS 2 parameter-file format).
# Every value is described, with its unit and range, in docs/PARAMETERS.md.
# Load with `ros2 run tirefriction_ros <node> --ros-args --params-file <this file>`,
# or `tirefriction evaluate --params <this file>` offline.
wheel_speed_node:
  ros__parameters:
    wheels.names: [wheel_fl, wheel_fr, wheel_rl, wheel_rr]
    wheels.braked: [wheel_fl]
    wheels.reference: [wheel_rl, wheel_rr]
    ingestion.source: velocity
    ingestion.max_speed_radps: 400.0
    ingestion.nominal_rate_hz: 100.0
    ingestion.max_gap_s: 0.1
slip_estimator_node:
  ros__parameters:
    vehicle.mass_kg: 1500.0
    vehicle.wheel_radius_m: 0.31
    vehicle.wheel_inertia_kgm2: 1.2
    vehicle.wheel_mass_kg: 20.0
    vehicle.cg_to_front_m: 1.15
    vehicle.cg_to_rear_m: 1.55
    vehicle.cg_height_m: 0.55
    vehicle.pitch_inertia_kgm2: 2400.0
    vehicle.front_spring_npm: 32000.0
    vehicle.rear_spring_npm: 30000.0
    vehicle.front_damper_nspm: 3200.0
    vehicle.rear_damper_nspm: 3000.0
    vehicle.drag_coefficient_kgpm: 0.4
    vehicle.rolling_resistance: 0.012
    vehicle.brake_front_share: 0.7
    vehicle.driven_axle: none
    wheels.names: [wheel_fl, wheel_fr, wheel_rl, wheel_rr]
    wheels.braked: [wheel_fl]
    wheels.reference: [wheel_rl, wheel_rr]
    observer.derivative_window: 41
    observer.derivative_polyorder: 2
    observer.matched_slip: true
    observer.use_imu: false
    observer.use_reference_speed: false
    observer.reference_noise_mps: 0.03
    observer.reference_latency_s: 0.0
    observer.reference_timeout_s: 0.5
    observer.imu_noise_mps2: 0.05
    observer.max_speed_std_mps: 0.15
    observer.min_speed_mps: 2.0
    observer.max_gap_s: 0.1
    observer.max_wheel_accel_radps2: 2000.0
    observer.tone_ring_correction: true
    observer.tone_ring_state_file: ''
    observer.tone_ring_teeth: 50
mu_max_classifier_node:
  ros__parameters:
    vehicle.mass_kg: 1500.0
    vehicle.wheel_radius_m: 0.31
    vehicle.wheel_inertia_kgm2: 1.2
    vehicle.wheel_mass_kg: 20.0
    vehicle.cg_to_front_m: 1.15
    vehicle.cg_to_rear_m: 1.55
    vehicle.cg_height_m: 0.55
    vehicle.pitch_inertia_kgm2: 2400.0
    vehicle.front_spring_npm: 32000.0
    vehicle.rear_spring_npm: 30000.0
    vehicle.front_damper_nspm: 3200.0
    vehicle.rear_damper_nspm: 3000.0
    vehicle.drag_coefficient_kgpm: 0.4
    vehicle.rolling_resistance: 0.012
    vehicle.brake_front_share: 0.7
    vehicle.driven_axle: none
    wheels.names: [wheel_fl, wheel_fr, wheel_rl, wheel_rr]
    wheels.braked: [wheel_fl]
    wheels.reference: [wheel_rl, wheel_rr]
    observer.derivative_window: 41
    observer.derivative_polyorder: 2
    observer.matched_slip: true
    observer.use_imu: false
    observer.use_reference_speed: false
    observer.reference_noise_mps: 0.03
    observer.reference_latency_s: 0.0
    observer.reference_timeout_s: 0.5
    observer.imu_noise_mps2: 0.05
    observer.max_speed_std_mps: 0.15
    observer.min_speed_mps: 2.0
    observer.max_gap_s: 0.1
    observer.max_wheel_accel_radps2: 2000.0
    observer.tone_ring_correction: true
    observer.tone_ring_state_file: ''
    observer.tone_ring_teeth: 50
    events.mu_start: 0.1
    events.mu_end: 0.03
    events.release_hold_s: 0.2
    events.pre_roll_s: 0.3
    events.slip_lock: 0.15
    events.max_gap_s: 0.1
    events.min_duration_s: 0.2
    events.min_demand: 0.15
    regression.forgetting: 1.0
    regression.initial_covariance: 1000000.0
    regression.min_points: 10
    classifier.mu_cut: 0.4
    classifier.surfaces: [lubricated, dry]
    classifier.mu_max: [0.6, 1.0]
    classifier.k_mean: [21.1, 30.1]
    classifier.k_std: [2.2, 3.5]
    classifier.k_threshold: [23.0]
    classifier.method: shape
    classifier.k_noise_std: 0.0
    classifier.change_hazard: 0.05
    classifier.min_probability: 0.6
    classifier.pool_track: true
    classifier.shape_mean: [3.0480, 0.03682, 3.4100, 0.01468]
    classifier.shape_cov: [0.009614, -9.143e-07, 3.290e-05]
    classifier.shape_noise_cov: [0.0006172, 0.0, 5.262e-06]
    classifier.shape_shrinkage: 0.0
    classifier.trust_curvature: true
    classifier.prior: [0.5, 0.5]
    classifier.shape_sharpness: 1.0
    classifier.unlabelled_gap_std: 0.1
    classifier.max_undecided: 0.06
    baseline.learn: false
    baseline.state_file: ''
    baseline.min_brakings: 20
    baseline.window: 200
    traction.mu_cut: 0.15
    traction.k_mean: [27.4, 34.7]
    traction.k_std: [2.3, 4.7]
    traction.k_threshold: [30.8]
    traction.k_noise_std: 1.1
