# Estimator parameters with the measurement refinements off, as the paper measured: the
# raw ABS speeds (no tone-ring correction, core/tonering.py), the slip unmatched to mu's
# filter (observer.matched_slip), and the curvature below mu_cut kept only where the
# labelled calibration finds it helps (classifier.trust_curvature); with the class
# statistics that `tirefriction calibrate` finds on the paper vehicle's seed-1 campaign so
# measured. `evaluate` takes about 0.4 times as long as with the shipped parameters, and
# `shape` makes three to four times their errors at mu_cut 0.4 (README). Used alone, the
# other parameters keep their defaults:
# `tirefriction accuracy --params config/uncorrected_params.yaml`.
slip_estimator_node:
  ros__parameters:
    observer.tone_ring_correction: false
    observer.matched_slip: false
mu_max_classifier_node:
  ros__parameters:
    observer.tone_ring_correction: false
    observer.matched_slip: false
    classifier.k_mean: [20.7, 30.4]
    classifier.k_std: [2.5, 3.8]
    classifier.k_threshold: [22.8]
    classifier.shape_mean: [3.0200, 0.02868, 3.4358, 0.01085]
    classifier.shape_cov: [0.01195, 0.0, 0.0003646]
    classifier.shape_noise_cov: [0.001695, 0.0, 0.0001968]
    classifier.trust_curvature: false
    traction.k_mean: [27.8, 42.0]
    traction.k_std: [6.3, 27.0]
    traction.k_threshold: [28.5]
    traction.k_noise_std: 15.9
