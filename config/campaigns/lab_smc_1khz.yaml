# The explicit sliding-mode laws at the book's Ts = 1 ms in both rig profiles (the 100 Hz laws are in
# lab_robust.yaml): payload widths 0..10 mm x 3 base oscillations x 3 problems. The lab rig file
# states its loop delay as a fraction of Ts (0.2), so at 1 kHz it is 0.2 ms. docs/lab.md.
#   obm campaign lab_smc_1khz --ensemble 8 --workers 2
name: lab_smc_1khz
description: rig profile x payload width x oscillation x problem x encoder, SMC-RSSI at Ts = 1 ms
scenario: "{problem}_{oscillation}"
axes:
  rig_profile: [ideal, lab]
  problem: [attitude_local, attitude_global, position_global]
  oscillation: [single, double, bretschneider]
  controller: [SMC-RSSI, SMC-RSSI-robust]   # the nominal and the robust parameter set (Tables 6.1, 6.2)
  payload_width_mm: {start: 0, stop: 10, step: 1}
  encoder_resolution_deg: [0.18, 0.0018]   # the rig's encoder, and chapter 6's fine one
rules:
  - {when: {controller: "*"}, set: {Ts: 0.001}}
