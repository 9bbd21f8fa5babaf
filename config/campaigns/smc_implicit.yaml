# The discrete-time sliding-mode laws (SMC-RSSI-implicit, docs/smc.md) at the rig's Ts = 10 ms over the
# robustness grid (widths 0..10 mm x 3 oscillations x 3 problems), 0.18 deg encoders; K22 as the reference.
#   obm campaign smc_implicit [--out DIR] [--workers N] [--ensemble N] [--json]
name: smc_implicit
description: discrete-time sliding-mode laws at Ts = 10 ms over payload width x oscillation x problem
scenario: "{problem}_{oscillation}"
axes:
  problem: [attitude_local, attitude_global, position_global]
  oscillation: [single, double, bretschneider]
  controller: [K22, SMC-RSSI-implicit, SMC-RSSI-implicit-robust, SMC-RSSI-implicit-example]
  payload_width_mm: {start: 0, stop: 10, step: 1}
