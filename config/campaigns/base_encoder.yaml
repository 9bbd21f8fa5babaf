# The base encoder's own quantum (scenario key sensors.base_encoder_resolution_deg, docs/smc.md): the
# global problems read the base angle in their joint references, so its quantisation is in the tracking
# error. Joint encoders at the rig's 0.18 deg; base 0 (exact), 0.09, 0.18 deg; nominal payload; every base
# motion; PID and K2j at 100 Hz, SMC-RSSI at 1 kHz and SMC-RSSI-implicit at 100 Hz with 5x torque limits
# (the Table 6.3 study setting).
#   obm campaign base_encoder --ensemble 8 [--out DIR] [--workers N] [--json]
name: base_encoder
description: base encoder resolution x law x base motion on the global problems (joints 0.18 deg)
scenario: "{problem}_{oscillation}"
axes:
  problem: [attitude_global, position_global]
  oscillation: [single, double, bretschneider]
  controller:
    include: [PID, "K2[123]", SMC-RSSI, SMC-RSSI-implicit]
    design_Ts: 0.01
  sensors.base_encoder_resolution_deg: [0.0, 0.09, 0.18]
rules:
  - {when: {controller: ["K?1"]}, only: {oscillation: [single]}}
  - {when: {controller: ["K?2"]}, only: {oscillation: [double]}}
  - {when: {controller: ["K?3"]}, only: {oscillation: [bretschneider]}}
  - {when: {controller: "SMC-RSSI"}, set: {Ts: 0.001, torque_limit_scale: 5.0}}
  - {when: {controller: "SMC-RSSI-implicit"}, set: {torque_limit_scale: 5.0}}
