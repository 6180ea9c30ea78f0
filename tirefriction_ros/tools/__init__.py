"""Offline tools behind the `tirefriction` command: simulate, evaluate, calibrate, reproduce."""
