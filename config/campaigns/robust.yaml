# The monograph's robustness study (chapter 5): payload widths 0..10 mm x 3 base oscillations x 3
# problems x every 100 Hz controller present, 0.18 deg encoders, 20 s runs at Ts = 0.01 s.
#   scripts/campaign.py robust [--out DIR] [--workers N] [--dask local|ADDRESS] [--resume] [--json]
# Kij is designed for oscillation j (1 single, 2 double, 3 Bretschneider) and flies only there; the
# D-K designs K1bjred / K2bjred are picked up once their design files exist (297 runs today, 495 then).
name: robust
description: payload width x oscillation x problem x controller (100 Hz laws), 0.18 deg encoders
scenario: "{problem}_{oscillation}"        # config/scenarios/<problem>_<oscillation>.yaml
axes:
  problem: [attitude_local, attitude_global, position_global]
  oscillation: [single, double, bretschneider]
  controller:
    include: [PID, "K[12][123]", "K[12]b[123]red"]
    design_Ts: 0.01                         # only designs for the 100 Hz loop
  payload_width_mm: {start: 0, stop: 10, step: 1}
  encoder_resolution_deg: [0.18]
rules:
  - {when: {controller: ["K?1", "K?b1red"]}, only: {oscillation: [single]}}
  - {when: {controller: ["K?2", "K?b2red"]}, only: {oscillation: [double]}}
  - {when: {controller: ["K?3", "K?b3red"]}, only: {oscillation: [bretschneider]}}
