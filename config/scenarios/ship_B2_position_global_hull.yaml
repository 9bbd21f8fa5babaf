# ship_B2_position_global_hull: ship_B2_position_global with the gravity-aided estimator told the ship's hull
# (its roll frequency, damping and cubic stiffness: ship data, [7.29]) and not the sea: the wave's encounter
# frequency is one of five roll-moment bands (a ratio-1.5 grid, 1.3-6.6 rad/s) weighed by likelihood [GA-SHIP].
# payload-centre position control: (0.10,0.20) -> (0.0826,0.1988) m at 4 s -> (0.06,0.13) m at 6 s on a ship at sea;
# base: ship roll B2 (OBM_SPEC §4, [7.28]-[7.29]) for 160 s, base angle from the rate gyro through the estimator.
name: ship_B2_position_global_hull
problem: position_global              # attitude_local | attitude_global | position_global
duration: 160.0           # s (the 160 s sea of OBM_SPEC §4: encounter frequency ×1 → ×2 → ×1)
Ts: 0.01                  # s, control and measurement sampling period
payload_width_mm: 5       # 0..10 (5 nominal)
oscillation:
  model: ship_roll         # chapter-7 ship roll [7.28]-[7.29] (OBM_SPEC §4)
  case: B2                # ship A/B/C (c = 0, 200, -30) and wave model 1/2
  seed: 0                 # phases of the Bretschneider wave force
  onset: 10.0             # s, base at rest before
sensors:
  encoder_resolution_deg: 0.18
  gyro: {sigma_deg_s: 8.0, bias_deg_s: 0.0, drift_deg_s_sqrt_s: 0.0, seed: 1}
controller:
  name: PID               # PID | K11 .. K23 (H-infinity designs in config/controllers/)
base_source: estimator    # encoder | estimator (rate gyro + obm_estimation): at sea there is no base encoder
estimator:                # docs/estimation.md, "A ship model"
  method: gravity_aided
  base_model: roll        # the hull [7.29] driven by a band-limited roll moment
  omega_0: 2.236          # rad/s, the hull's roll frequency (sqrt(k), k = 5 1/s^2)
  zeta_0: 0.1118          # its damping ratio (d / (2 omega_0), d = 0.5 1/s)
  cubic: 200              # 1/(rad^2 s^2), the hull's cubic stiffness (ship B)
  omega_f: [1.3, 1.95, 2.9, 4.4, 6.6]   # rad/s, the roll moment's bands, one EKF each
  zeta_f: 0.1             # each band's damping ratio
  sigma_f: 0.2            # rad/s^2, the roll moment's stationary sigma at the start
  sigma_f_track_s: 20     # s: then from the gyro's variance (the sea's intensity unknown)
  bank_sigma_jerk: 0      # no white-jerk member (its weight stays ~0 at sea; it costs a member)
integrator:
  substeps: 2             # RK4 steps per control period (docs/integrator.md)
torque_limit_scale: 1.0   # multiplies the motor torque limits of Table 3.2
rmse_window: [40.0, 160.0]   # s: extra metric over the frequency changes (the last 4 s of a varying sea is no fair measure)
