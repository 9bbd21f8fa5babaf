# Sliding-mode laws of chapter 6 at 1 kHz over the robustness grid (widths 0..10 mm x 3 oscillations
# x 3 problems). Cells of a law that is not registered yet are skipped with a message; PID at 1 kHz
# runs as the reference.
#   scripts/campaign.py smc [--out DIR] [--workers N] [--dask local|ADDRESS] [--resume] [--json]
name: smc
description: sliding-mode laws at Ts = 1 ms over payload width x oscillation x problem
scenario: "{problem}_{oscillation}"
axes:
  problem: [attitude_local, attitude_global, position_global]
  oscillation: [single, double, bretschneider]
  controller: [PID, SMC-RSSI, SMC-RSSI-robust, SMC-RSSI-example, SMC-I]
  payload_width_mm: {start: 0, stop: 10, step: 1}
rules:
  - {when: {controller: "*"}, set: {Ts: 0.001}}
