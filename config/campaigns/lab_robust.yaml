# The robustness study (chapter 5) in both rig profiles: payload widths 0..10 mm x 3 base oscillations
# x 3 problems x every 100 Hz controller present x rig profile (ideal, lab: config/rigs/lab.yaml,
# docs/lab.md). Which controllers survive the hardware effects: docs/results/lab_robust.md.
#   obm campaign lab_robust --ensemble 8 --workers 2
name: lab_robust
description: rig profile x payload width x oscillation x problem x controller (100 Hz laws), 0.18 deg encoders
scenario: "{problem}_{oscillation}"
axes:
  rig_profile: [ideal, lab]
  problem: [attitude_local, attitude_global, position_global]
  oscillation: [single, double, bretschneider]
  controller:
    include: [PID, "K[12][123]", "K[12]b[123]red", SMC-RSSI-implicit]
    design_Ts: 0.01
  payload_width_mm: {start: 0, stop: 10, step: 1}
  encoder_resolution_deg: [0.18]
rules:
  - {when: {controller: ["K?1", "K?b1red"]}, only: {oscillation: [single]}}
  - {when: {controller: ["K?2", "K?b2red"]}, only: {oscillation: [double]}}
  - {when: {controller: ["K?3", "K?b3red"]}, only: {oscillation: [bretschneider]}}
