# identify: the excitation of `obm identify` (issue 20 item 4, docs/lab.md "Identification").
# Base at rest (oscillation: none) so the base terms H of [2.1] vanish and the rig records everything the
# identification model needs (encoders and commanded torques). The joints track a multisine about
# q = (30, 60) deg with PID (closed loop keeps the arm at the operating point; the open-loop arm
# falls under gravity). 12 log-spaced tones 0.3-5 Hz, 0.3 deg each, random phases; PID acting on the
# quantised encoders adds broadband torque up to 50 Hz, which excites the link-2 mode (~29 Hz), weakly.
# The torque commands stay inside the peak limits of Table 3.2 (saturation would hide the dynamics).
name: identify
description: "identification excitation: multisine joint references, PID, base at rest"
problem: attitude_local
duration: 30.0
Ts: 0.01
payload_width_mm: 5
oscillation:
  model: none
controller:
  name: PID
  # softer than the book's [5.1] gains: with them link 2 limit-cycles on the lab rig (docs/lab.md) and
  # saturates 10-15 % of the time, and a saturated or folded-back amplifier hides the dynamics
  gains: {FP: [1.5, 0.2], FD: [0.03, 0.005], FI: [1.5, 0.1]}
reference:
  kind: multisine
  offset_deg: [30.0, 60.0]
  amplitude_deg: [0.3, 0.3]
  f_min_hz: 0.3
  f_max_hz: 5.0
  n_tones: 12
  seed: 3
  ramp_s: 1.0
rig:
  profile: lab
