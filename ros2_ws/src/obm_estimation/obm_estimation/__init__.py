"""Base-oscillation estimator: FFT harmonic model, Kalman/H-infinity filter bank, estimator_node."""
