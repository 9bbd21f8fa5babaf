# Encoder-resolution study (monograph §5.2.7): nominal payload (5 mm), double-frequency base, the
# three problems, every 100 Hz controller designed for that oscillation, resolutions 0 (ideal) .. 0.72 deg.
#   scripts/campaign.py resolution [--out DIR] [--workers N] [--dask local|ADDRESS] [--resume] [--json]
name: resolution
description: encoder resolution x problem x controller at 5 mm, double oscillation
scenario: "{problem}_{oscillation}"
axes:
  problem: [attitude_local, attitude_global, position_global]
  oscillation: [double]
  controller:
    include: [PID, "K[12][123]", "K[12]b[123]red"]
    design_Ts: 0.01
  payload_width_mm: [5]
  encoder_resolution_deg: [0.0, 0.045, 0.09, 0.18, 0.36, 0.72]
rules:
  - {when: {controller: ["K?1", "K?b1red"]}, only: {oscillation: [single]}}
  - {when: {controller: ["K?2", "K?b2red"]}, only: {oscillation: [double]}}
  - {when: {controller: ["K?3", "K?b3red"]}, only: {oscillation: [bretschneider]}}
