# Estimator parameters with the tone-ring correction on (core/tonering.py): each ring's
# tooth-spacing errors learnt online and cancelled. tirefriction_params.yaml leaves it off
# for its CPU (README). Used alone, the other parameters keep their defaults:
# `tirefriction accuracy --params config/tone_ring_params.yaml`.
slip_estimator_node:
  ros__parameters:
    observer.tone_ring_correction: true
mu_max_classifier_node:
  ros__parameters:
    observer.tone_ring_correction: true
