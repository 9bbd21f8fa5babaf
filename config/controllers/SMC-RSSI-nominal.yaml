# SMC-RSSI parameter set 'nominal' [Table 6.2] (OBM_SPEC §9). Law: obm_control/laws/smc.py, docs/smc.md.
# Per joint: a(e) = a_min + (a_max - a_min)/cosh(e/sigma_a), b(e) likewise [6.5]-[6.16]; k the switching
# gain of [6.17] [rad/s^2]. sigma_a is null where the gain is constant (a_min = a_max).
format: obm-smc-parameters
version: 1
set: nominal
source: "Toda (2016), Table 6.2, nominal"
joints:
  - {a_min: 25.0, a_max: 25.0, sigma_a: null, b_min: 1.0, b_max: 4000.0, sigma_b: 0.3, k: 6.0}
  - {a_min: 30.0, a_max: 30.0, sigma_a: null, b_min: 1.0, b_max: 1500.0, sigma_b: 0.7, k: 4.0}
