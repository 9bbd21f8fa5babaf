# SMC-RSSI parameter set 'example' [Table 6.1] (OBM_SPEC §9): both gains vary with the error (rotating
# sliding surface and variable-gain integral). See SMC-RSSI-nominal.yaml for the keys.
format: obm-smc-parameters
version: 1
set: example
source: "Toda (2016), Table 6.1"
joints:
  - {a_min: 5.0, a_max: 40.0, sigma_a: 0.7, b_min: 80.0, b_max: 350.0, sigma_b: 0.7, k: 6.0}
  - {a_min: 5.0, a_max: 80.0, sigma_a: 0.7, b_min: 100.0, b_max: 700.0, sigma_b: 0.7, k: 4.0}
