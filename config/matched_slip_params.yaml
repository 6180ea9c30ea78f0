# Estimator parameters with both measurement refinements on: the tone-ring correction
# (core/tonering.py) and each point's slip averaged with the weights the differentiator gives
# the deceleration (observer.matched_slip, core/acceleration.py matched_taps), so that slip
# and mu pass through one filter. With them the curvature below mu_cut is informative, so
# the labelled calibration keeps it (classifier.trust_curvature), where its test on a few
# dozen brakings would drop it from some. tirefriction_params.yaml leaves all three off
# (README). Used alone, the other parameters keep their defaults:
# `tirefriction accuracy --params config/matched_slip_params.yaml`.
slip_estimator_node:
  ros__parameters:
    observer.tone_ring_correction: true
    observer.matched_slip: true
mu_max_classifier_node:
  ros__parameters:
    observer.tone_ring_correction: true
    observer.matched_slip: true
    classifier.trust_curvature: true
