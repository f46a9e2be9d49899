# stewart-emulator cueing tune (stewart_emulator 0.1.0, JSBSim 1.3.3, 2026-12-23) from mpi_table1
# on the JSBSim flights c1723:12:20, rudder_kick:0.5:12, T37:5:40 (SCRIPT:START_S:DURATION_S,
# each held 5 s first), the chain simulated at 100 Hz (config/scenarios/default.yaml: model,
# host, IMU; no sensor noise); cost: the mean over the flights of the mean over the six cue
# channels of (rms error / perception threshold)^2, thresholds 0.17/0.17/0.28 m/s^2 and
# 3.0/3.6/2.6 deg/s; inside Table 1 with a margin of 0.1 over each flight (no clipped or beyond-
# Table-1 tick, pose within 0.9 of range, speed, acceleration); Nelder-Mead, 400 evaluations;
# train cost 13.168 -> 7.079; held out: c1722:5:60, Concorde_rotate_test:0:40,
# 737_cruise_steady_turn:6:10, cost 2.352 -> 2.255, inside Table 1
name: mpi_jsbsim_flights
description: classical washout tuned on JSBSim flights for the emulated MPI platform's Table 1 (from
  mpi_table1)
source: 'stewart-emulator cueing tune (stewart_emulator 0.1.0, JSBSim 1.3.3, 2026-12-23) from mpi_table1
  on the JSBSim flights c1723:12:20, rudder_kick:0.5:12, T37:5:40 (SCRIPT:START_S:DURATION_S, each
  held 5 s first), the chain simulated at 100 Hz (config/scenarios/default.yaml: model, host, IMU;
  no sensor noise); cost: the mean over the flights of the mean over the six cue channels of (rms
  error / perception threshold)^2, thresholds 0.17/0.17/0.28 m/s^2 and 3.0/3.6/2.6 deg/s; inside
  Table 1 with a margin of 0.1 over each flight (no clipped or beyond-Table-1 tick, pose within 0.9
  of range, speed, acceleration); Nelder-Mead, 400 evaluations; train cost 13.168 -> 7.079; held
  out: c1722:5:60, Concorde_rotate_test:0:40, 737_cruise_steady_turn:6:10, cost 2.352 -> 2.255, inside
  Table 1'
gravity_compensation: true
envelope_margin: 0.95
translation:
  surge:
    gain: 0.4140747417217535
    order: 3
    omega_hp_rad_s: 1.7862588078975041
    zeta_hp: 1.0
    omega_b_rad_s: 0.4
  sway:
    gain: 0.39292138320882825
    order: 3
    omega_hp_rad_s: 1.865779834229037
    zeta_hp: 1.0
    omega_b_rad_s: 0.4
  heave:
    gain: 0.5511569233555734
    order: 3
    omega_hp_rad_s: 2.671674595474498
    zeta_hp: 1.0
    omega_b_rad_s: 0.4
tilt:
  surge:
    gain: 0.65601174116937
    order: 2
    omega_lp_rad_s: 1.8849143258701453
    zeta_lp: 1.0
    rate_limit_deg_s: 3.0
    max_tilt_deg: 20.0
  sway:
    gain: 0.65601174116937
    order: 2
    omega_lp_rad_s: 1.8849143258701453
    zeta_lp: 1.0
    rate_limit_deg_s: 3.0
    max_tilt_deg: 20.0
rotation:
  roll:
    gain: 0.38286791402779186
    order: 2
    omega_hp_rad_s: 0.2812418786668025
    zeta_hp: 1.0
  pitch:
    gain: 0.38286791402779186
    order: 2
    omega_hp_rad_s: 0.2812418786668025
    zeta_hp: 1.0
  yaw:
    gain: 0.537122623610341
    order: 2
    omega_hp_rad_s: 0.7894235824651229
    zeta_hp: 1.0
