"""OBM rig plant model: parameters, dynamics, base oscillation, sensors, integrator and plant_node."""
