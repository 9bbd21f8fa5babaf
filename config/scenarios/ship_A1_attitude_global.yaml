# ship_A1_attitude_global: attitude control in global coordinates: rg1 0->30 deg, rg2 0->90 deg at 10 s on a ship at sea;
# base: ship roll A1 (OBM_SPEC §4, [7.28]-[7.29]) for 160 s, base angle from the rate gyro through the estimator (issue 15).
name: ship_A1_attitude_global
problem: attitude_global              # attitude_local | attitude_global | position_global
duration: 160.0           # s (the 160 s sea of OBM_SPEC §4: encounter frequency ×1 → ×2 → ×1)
Ts: 0.01                  # s, control and measurement sampling period
payload_width_mm: 5       # 0..10 (5 nominal)
oscillation:
  model: ship_roll         # chapter-7 ship roll [7.28]-[7.29] (OBM_SPEC §4)
  case: A1                # ship A/B/C (c = 0, 200, -30) and wave model 1/2
  seed: 0                 # phases of the Bretschneider wave force
  onset: 4.0             # s, base at rest before
sensors:
  encoder_resolution_deg: 0.18
  gyro: {sigma_deg_s: 8.0, bias_deg_s: 0.0, drift_deg_s_sqrt_s: 0.0, seed: 1}
controller:
  name: PID               # PID | K11 .. K23 (H-infinity designs in config/controllers/)
base_source: estimator    # encoder | estimator (rate gyro + obm_estimation): at sea there is no base encoder
estimator: {method: resonant}   # proposed | resonant (docs/estimation.md); with proposed add comp_fade_s: 3.0
integrator:
  substeps: 2             # RK4 steps per control period (docs/integrator.md)
torque_limit_scale: 1.0   # multiplies the motor torque limits of Table 3.2
rmse_window: [40.0, 160.0]   # s: extra metric over the frequency changes (the last 4 s of a varying sea is no fair measure)
