# The `lab` rig profile (issue 20): the hardware effects a small direct-drive DC-servo arm has, on top
# of the ideal rig of config/rig.yaml. Units in the key names; [joint 1, joint 2] pairs.
# Every value states its provenance in `provenance:` beside it:
#   "Table 3.1" / "Table 3.2"  the monograph's rig tables (OBM_SPEC §1.1)
#   "datasheet"               a datasheet-class typical value for this class of motor/encoder/amplifier
#   "calibration"             chosen by `obm calibrate` inside its stated box (docs/lab.md)
obm_rig_profile: lab
substeps: 10                 # RK4 sub-steps per Ts in the lab profile (h = 1 ms at Ts = 10 ms): friction/compliance
effects:
  friction:                  # LuGre stick-slip (obm_plant.effects.friction)
    enabled: true
    coulomb_Nm: [0.8218e-3, 0.1644e-3]     # 0.4109 x the datasheet-class [2.0e-3, 0.4e-3] (calibrated scale)
    breakaway_Nm: [1.2327e-3, 0.2465e-3]   # 0.4109 x [3.0e-3, 0.6e-3]
    stribeck_rad_s: [0.05, 0.05]
    bristle_stiffness_Nm_rad: [30.0, 6.0]
    bristle_damping_Nms_rad: [0.08, 0.015]
    viscous_Nms_rad: [0.0, 0.0]   # extra to D1, D2 of Table 3.1 (already in [2.1])
    provenance:
      coulomb_Nm: calibration        # scale of the datasheet-class brush + bearing friction (box 0.25-4x)
      breakaway_Nm: calibration      # 1.5x Coulomb (datasheet-class ratio), same scale
      stribeck_rad_s: datasheet
      bristle_stiffness_Nm_rad: datasheet   # presliding ~1e-4 rad (well below one encoder count)
      bristle_damping_Nms_rad: datasheet    # ~ critical damping of the bristle mode
      viscous_Nms_rad: Table 3.1            # the viscous part is D1, D2
  motor:                     # current loop + amplifier (obm_plant.effects.motor)
    enabled: true
    bandwidth_hz: [200.0, 200.0]
    torque_constant_ratio: [1.0, 1.0]
    i2t: true
    continuous_Nm: [0.113, 0.017]
    peak_Nm: [0.2625, 0.0269]
    t_peak_s: 2.0
    provenance:
      bandwidth_hz: datasheet        # PWM servo amplifiers: current-loop bandwidth 0.5-2 kHz; 200 Hz conservative
      torque_constant_ratio: datasheet   # k_t tolerance of DC motors +-5 % (1 = nominal)
      continuous_Nm: Table 3.2
      peak_Nm: Table 3.2
      t_peak_s: datasheet            # amplifiers allow the peak current for ~1-3 s
  delay:                     # computation / IO delay (obm_plant.effects.delay)
    enabled: true
    fraction: 0.2            # of Ts (calibrated 0.207; applied at the sub-step grid: 2 of 10 sub-steps = 2 ms)
    provenance:
      fraction: calibration
  encoder_noise:             # edge flicker (obm_plant.effects.encoder_noise)
    enabled: true
    sigma_quanta: 0.08199
    provenance:
      sigma_quanta: calibration
  compliance:                # link-2 two-mass joint (obm_plant.effects.compliance)
    enabled: true
    stiffness_Nm_rad: 0.7031
    damping_Nms_rad: 2.573e-4
    motor_inertia_kgm2: 2.554e-5
    encoder: link            # the encoder sees link 2 (a motor-side encoder puts the spring's static
                             # deflection tau/k into the RMSE of both laws: docs/lab.md)
    provenance:
      stiffness_Nm_rad: calibration
      damping_Nms_rad: calibration
      motor_inertia_kgm2: calibration
      encoder: calibration
