# The embedded default scenario (used when no scenario is given): attitude_global_double.
# attitude_global_double: attitude control in global coordinates: rg1 0->30 deg, rg2 0->90 deg at 10 s;
# base: 5 deg at pi and 5 deg at 2*pi rad/s (OBM_SPEC §4, §6). Nominal study of the monograph.
#
# This file documents EVERY scenario key (schema: ros2_ws/src/obm_plant/obm_plant/schema.py; a test
# checks that the two agree). Lines starting with '#~' are optional keys shown with their default or
# an example value; remove the '#~' to use one. Unknown keys are errors.
name: attitude_global_double          # default: the file name
#~ description: ""                    # free text
problem: attitude_global              # attitude_local | attitude_global | position_global
duration: 20.0            # s, > 0
Ts: 0.01                  # s, control and measurement sampling period, 0.001 (1 kHz) .. 1
payload_width_mm: 5       # 0..10 (5 nominal)
oscillation:
  model: double           # none | single | double | bretschneider | ship_roll
  seed: 0                 # phases of the Bretschneider components (bretschneider, ship_roll), 0..2^32-1
  onset: 4.0              # s, base at rest before (default 4 s for attitude, 10 s for position_global)
  #~ case: A1             # ship_roll only: A1 A2 B1 B2 C1 C2 (ship model A/B/C, wave model 1/2) [7.28]-[7.29]
  #~ freq_profile: [[0, 1], [40, 1], [60, 2], [100, 2], [120, 1], [160, 1]]   # ship_roll only: [t s, multiplier > 0]
  #~ grid_dt: 0.005       # ship_roll only: s, RK4/interpolation grid step, (0, 0.1]
sensors:
  encoder_resolution_deg: 0.18        # 0..90
  #~ base_encoder_resolution_deg: 0.09   # 0..90: the base encoder's own quantum (absent: encoder_resolution_deg)
  gyro:                               # rate gyro used by base_source: estimator
    sigma_deg_s: 8.0                  # white-noise standard deviation, deg/s, >= 0
    bias_deg_s: 0.0                   # constant bias, deg/s
    drift_deg_s_sqrt_s: 0.0           # random-walk drift, deg/s/sqrt(s), >= 0
    seed: 1
controller:               # the law and its own options (a key of another law is an error)
  name: PID               # PID | K11 .. K23 (H-infinity designs in config/controllers/) | K1b1 .. K2b3, K1b1red ..
                          #   K2b3red (mu-synthesis) | SMC-RSSI, SMC-RSSI-robust, SMC-RSSI-example, SMC-I (sliding mode),
                          #   SMC-RSSI-implicit[-robust|-example] (discrete-time sliding mode)
  #~ gains: {FP: [2.3, 0.32], FD: [0.05, 0.01], FI: [2.9, 0.19]}   # PID only: [joint 1, joint 2] [5.1]
  #~ design: controllers/K22_alt.json   # H-infinity only: another design file (absolute, or under config/)
  #~ boundary_layer: 0.0  # sliding-mode laws only: boundary-layer width, >= 0 (0 = sign function)
  #~ parameters: nominal  # sliding-mode laws only: parameter set (nominal | robust | example) or a YAML file
base_source: encoder      # encoder | estimator (rate gyro + obm_estimation)
#~ base_filter: {model: resonator}   # the controller's filter of the base encoder reading: one tracked
#~                                   # sinusoid, a consistency guard (docs/smc.md); absent: the reading
#~ estimator:             # obm_estimation (docs/estimation.md, Table 7.3); used with base_source: estimator
#~   method: proposed     # proposed (§10, the keys below) | resonant (adaptive multi-resonator Kalman bank;
#~                        #   its keys: omega_lo, omega_hi, n_res, zeta, t_psd, t_avg, t_update, t_lik,
#~                        #   bias_bw_ratio, t_first: docs/estimation.md) | gravity_aided (gyro + joint encoders +
#~                        #   commanded torque through the arm's dynamics; its keys sigma_tau1 .. sigma_qb0);
#~                        #   a key of another method is an error
#~   t_fft: 11.2          # s, FFT window T_FFT, > 0, at least 2 n_modes + 1 samples of Ts
#~   dt_fft: 22.4         # s, model rebuild period, > 0
#~   n_modes: 5           # dominant modes n, >= 1
#~   n_hinf: 10           # H-infinity filters N, 1..61
#~   detect_pfa: 0.05     # false-detection probability of the FFT threshold, (0, 1)
#~   comp_fade_s: 0.0     # s, fade-in of the drift compensation, >= 0 (3 s advisable in closed loop)
#~   omega_lo: 1.0        # resonant only: rad/s, lowest resonator frequency, > 0, below 0.45 pi/Ts
#~   omega_hi: 15.0       # resonant only: rad/s, highest resonator frequency, > omega_lo
#~   n_res: 16            # resonant only: resonators on the log grid, 2..64
#~   zeta: 0.0            # resonant only: damping ratio, 0 = grid rule, else 0 < zeta < 1
#~   t_psd: [6.4, 12.8]   # resonant only: s, spectrum windows of the filters (a number or 1..4 numbers)
#~   t_avg: [1.0, 4.0]    # resonant only: s, spectrum forgetting times (a number or 1..4 numbers)
#~   t_update: 1.0        # resonant only: s, refit period of the noise levels
#~   t_lik: 5.0           # resonant only: s, window of the predictive likelihood weights
#~   bias_bw_ratio: 0.05  # resonant only: gyro-bias bandwidth relative to omega_lo
#~   t_first: 3.0         # resonant only: s, first refit after start
#~   sigma_tau1: 2.0e-6   # gravity_aided only: N m sqrt(s), joint-1 torque the model does not know (white), > 0
#~   sigma_tau2: 2.0e-7   # gravity_aided only: N m sqrt(s), the same for joint 2, > 0
#~   base_model: band     # gravity_aided only: band (band-limited base acceleration) | jerk | roll
#~   omega_c: 3.0         # gravity_aided band model: rad/s, corner of the base acceleration's band, > 0
#~   zeta_c: 0.15         # gravity_aided band model: damping ratio, > 0
#~   omega_track_s: 5.0   # gravity_aided band model: s, omega_c tracked online from the filter's own qb, dqb
#~                        #   (this time constant; 0 = omega_c fixed), >= 0
#~   sigma_ddqb: 0.7      # gravity_aided band model: rad/s^2, stationary sigma of the base acceleration, > 0
#~   sigma_jerk: 1.0      # gravity_aided jerk model: rad/s^3 sqrt(s), white jerk, > 0
#~   omega_0: 2.236       # gravity_aided roll model: rad/s, the hull's roll frequency, > 0
#~   zeta_0: 0.11         # gravity_aided roll model: the hull's roll damping ratio, > 0
#~   omega_f: 3.0         # gravity_aided roll model: rad/s, the roll moment's band (tracked: its start), > 0
#~   zeta_f: 0.7          # gravity_aided roll model: the roll moment's damping ratio, > 0
#~   sigma_f: 1.0         # gravity_aided roll model: rad/s^2, stationary sigma of the roll moment, > 0
#~   sigma_f_track_s: 0.0  # gravity_aided roll model: s, sigma_f from the gyro's variance (this window; 0 = fixed)
#~   cubic: 0.0           # gravity_aided roll model: 1/(rad^2 s^2), the hull's cubic stiffness (ship B 200, C -30)
#~   bank_sigma_jerk: 100.0  # gravity_aided only: rad/s^3 sqrt(s), a second EKF with a white-jerk base model,
#~                        #   combined by likelihood (0 = one EKF)
#~   payload: estimate    # gravity_aided only: estimate (payload mass a state) | consider (carried as uncertainty) | fixed
#~   sigma_m2: 6.0e-3     # gravity_aided only: kg, prior sigma of the payload mass, > 0
#~   sigma_m2_rate: 1.0e-6  # gravity_aided only: kg/sqrt(s), payload-mass random walk, > 0
#~   m2_bias: 0.0         # gravity_aided only: kg, the model's payload-mass error (studies), |.| <= 1
#~   gyro_sigma: 0.0      # gravity_aided only: rad/s per sample, 0 = the scenario's sensors.gyro.sigma_deg_s
#~   noise_inflation: 2.0  # gravity_aided only: the filter's measurement sigmas x this (quantisation is not white), > 0
#~   sigma_qb0: 0.2       # gravity_aided only: rad, prior sigma of the initial base angle, > 0
#~   friction: none       # gravity_aided only: none | coulomb (joint Coulomb friction levels as states)
#~   sigma_friction0: 2.0e-3      # gravity_aided coulomb: N m, prior sigma of the friction levels, > 0
#~   sigma_friction_rate: 1.0e-5  # gravity_aided coulomb: N m/sqrt(s), their random walk, > 0
#~   friction_v: 0.01     # gravity_aided coulomb: rad/s, smoothing velocity of the sign, > 0
#~   guard_nis: 10.0      # gravity_aided only: consistency guard, trip at this × the consistent mean NIS (0 = off)
#~   guard_window_s: 0.2  # gravity_aided only: s, time constant of the guard's NIS mean, > 0
#~   guard_recover_s: 1.0 # gravity_aided only: s, low NIS needed to return to the arm (doubles per trip), > 0
#~   output_tau_s: 0.0    # gravity_aided only: s, first-order low pass of the delivered base angle, >= 0 (0 = off;
#~                        #   0.02 helps position_global at sea, costs attitude_global: docs/estimation.md)
integrator:
  substeps: 2             # RK4 steps per control period (docs/integrator.md), 1..10000
#~ perturbation:          # one run's physical perturbations (ensembles draw them: --ensemble N, obm_control.ensemble)
#~   encoder_offset_rad: [0.0, 0.0]   # rad, zero offsets of the joint encoders q1, q2 (added before quantisation), |.| <= 0.1
#~   base_encoder_offset_rad: 0.0     # rad, zero offset of the base encoder, |.| <= 0.1
#~   q0_rad: [0.0, 0.0]               # rad, initial joint angles q1(0), q2(0), |.| <= 0.1
torque_limit_scale: 1.0   # multiplies the motor torque limits of Table 3.2, > 0
#~ rmse_window: [40.0, 160.0]  # s, optional extra metric rmse_window {t0, t1, samples, rmse, base_rmse_deg} over
#~                             # t0 <= t <= t1 clipped to the run, 0 <= t0 < t1 (default none; rmse stays the last 4 s)
#~ reference:              # identification excitation (docs/lab.md); absent: the problem's filtered steps (§6)
#~   kind: multisine        # joint goals o (1 - e^(-t/0.8 s)) + (1 - e^(-t/ramp_s)) sum_i a sin(2 pi f_i t + phi_i)
#~   offset_deg: [30.0, 60.0]   # o, [joint 1, joint 2] (attitude problems only)
#~   amplitude_deg: [1.0, 1.0]  # a per tone, 0..45
#~   f_min_hz: 0.2          # lowest tone, > 0
#~   f_max_hz: 5.0          # highest tone, >= f_min_hz, below 1/(2 Ts)
#~   n_tones: 8             # log-spaced tones, 1..64
#~   seed: 0                # random phases phi, 0..2^32-1
#~   ramp_s: 1.0            # s, fade-in of the tones, > 0
#~ rig:                    # rig profile (issue 20, docs/lab.md); absent: today's ideal rig
#~   profile: ideal        # ideal | lab (the hardware effects of the rig file; --rig-profile on obm simulate)
#~   file: rigs/lab.yaml   # lab only: the rig file (absolute, under config/, or a name under config/rigs/)
#~   effects:              # lab only: per effect true | false, or a mapping of values overriding the rig file
#~     friction: true      #   LuGre stick-slip: coulomb_Nm, breakaway_Nm, stribeck_rad_s, bristle_stiffness_Nm_rad,
#~                         #   bristle_damping_Nms_rad, viscous_Nms_rad ([joint 1, joint 2])
#~     motor: true         #   amplifier: bandwidth_hz, torque_constant_ratio, i2t, continuous_Nm, peak_Nm, t_peak_s
#~     delay: true         #   loop delay: fraction (of Ts, 0..1; applied on the sub-step grid)
#~     encoder_noise: true #   edge flicker: sigma_quanta, seed (default: from the gyro seed)
#~     compliance: true    #   link-2 two-mass joint: stiffness_Nm_rad, damping_Nms_rad, motor_inertia_kgm2, encoder
