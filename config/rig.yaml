# OBM rig parameters (OBM_SPEC.md §1.1, Table 3.1 / 3.2 / 3.4). SI units unless the key says otherwise.
nominal:            # payload width 5 mm
  J1: 7.373e-4      # kg m^2
  J2: 1.228e-4      # kg m^2
  m1: 2.180e-1      # kg
  m2: 6.030e-2      # kg
  a1: 5.739e-2      # m
  a2: 1.947e-2      # m
  l1: 8.000e-2      # m
  l2: 6.000e-2      # m
  D1: 3.183e-4      # N m s
  D2: 6.074e-5      # N m s
  Lx: 1.000e-1      # m
  Ly: 6.000e-2      # m
  g: 9.800          # m/s^2
nominal_payload_width_mm: 5
actuators:
  tau_max: [0.2625, 0.0269]   # N m, peak motor torques [Table 3.2]
sensors:
  encoder_resolution_deg: 0.18
sampling:
  Ts: 0.01          # s
payload:
  # rho = (r1^2 + r2^2)/2 of the ring payload (spec §3 Note)
  rho: 1.274e-4     # m^2
  # Link-2 mass per payload width 0..10 mm [Table 3.4]
  width_mm: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  m2: [4.981e-2, 5.187e-2, 5.392e-2, 5.602e-2, 5.809e-2, 6.030e-2, 6.236e-2, 6.441e-2, 6.651e-2, 6.858e-2, 7.079e-2]
