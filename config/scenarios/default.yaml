# The embedded default scenario (used when no scenario is given): attitude_global_double.
# attitude_global_double: attitude control in global coordinates: rg1 0->30 deg, rg2 0->90 deg at 10 s;
# base: 5 deg at pi and 5 deg at 2*pi rad/s (OBM_SPEC §4, §6). Nominal study of the monograph.
name: attitude_global_double
problem: attitude_global              # attitude_local | attitude_global | position_global
duration: 20.0            # s
Ts: 0.01                  # s, control and measurement sampling period
payload_width_mm: 5       # 0..10 (5 nominal)
oscillation:
  model: double          # none | single | double | bretschneider | ship_roll
  seed: 0                 # phases of the Bretschneider components
  onset: 4.0             # s, base at rest before
sensors:
  encoder_resolution_deg: 0.18
  gyro: {sigma_deg_s: 8.0, bias_deg_s: 0.0, drift_deg_s_sqrt_s: 0.0, seed: 1}
controller:
  name: PID               # PID | K11 .. K23 (H-infinity designs in config/controllers/)
base_source: encoder      # encoder | estimator (rate gyro + obm_estimation)
# estimator: {t_fft: 11.2, dt_fft: 22.4, n_modes: 5, n_hinf: 10, comp_fade_s: 3.0}   # docs/estimation.md
# estimator: {method: resonant}   # method: proposed (default, §10, keys above) | resonant (adaptive
#                                 # multi-resonator Kalman bank; keys omega_lo, omega_hi, n_res, zeta, t_psd,
#                                 # t_avg, t_update, t_lik, bias_bw_ratio, t_first: docs/estimation.md)
integrator:
  substeps: 2             # RK4 steps per control period (docs/integrator.md)
torque_limit_scale: 1.0   # multiplies the motor torque limits of Table 3.2
# rmse_window: [40.0, 160.0]   # s, optional: extra metric rmse_window {t0, t1, samples, rmse, base_rmse_deg}
#                              # over t0 <= t <= t1 clipped to the run (default none; rmse stays the last 4 s)
