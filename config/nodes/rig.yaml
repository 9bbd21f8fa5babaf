# Node parameters of the rig graph (standard ros__parameters layout; run_rig.py adds the scenario,
# the mode and the subscriber counts the plant waits for). Every parameter is documented in the
# node's PARAMS table (obm_plant/plant_node.py, obm_estimation/estimator_node.py,
# obm_control/controller_node.py) and through the ROS parameter descriptors.
plant_node:
  ros__parameters:
    command_timeout: 0.5        # s (wall clock), lockstep wait before a missed period
    watchdog_periods: 5         # consecutive missed periods before zero torque
    diagnostics_period: 1.0     # s of sample time
    start_timeout: 10.0         # s (wall clock) to wait for the other nodes
    settle_time: 0.5            # s (wall clock) after they are seen
estimator_node:
  ros__parameters:
    diagnostics_period: 1.0
controller_node:
  ros__parameters:
    diagnostics_period: 1.0
