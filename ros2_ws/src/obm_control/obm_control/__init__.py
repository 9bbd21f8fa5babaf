"""OBM control laws (PID, H-infinity, SMC), design tools, headless runner and controller_node."""
