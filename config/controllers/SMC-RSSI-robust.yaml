# SMC-RSSI parameter set 'robust' [Table 6.2] (OBM_SPEC §9): the nominal surface with larger switching
# gains k (robust against the payload variation). See SMC-RSSI-nominal.yaml for the keys.
format: obm-smc-parameters
version: 1
set: robust
source: "Toda (2016), Table 6.2, robust"
joints:
  - {a_min: 25.0, a_max: 25.0, sigma_a: null, b_min: 1.0, b_max: 4000.0, sigma_b: 0.3, k: 12.0}
  - {a_min: 30.0, a_max: 30.0, sigma_a: null, b_min: 1.0, b_max: 1500.0, sigma_b: 0.7, k: 45.0}
