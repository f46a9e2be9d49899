# The paper's complete Section III model (Fig. 2): inverse kinematics, PD leg control
# (Kp = 2 Kc, Kd = 7 Kc, Kc = 10500 N/m), static-force feedback Ks = 0.9973, Table 3 rigid
# cabin, Table 1 leg limits; no platform filter, and the MPI platform's 35 ms delay -- the
# model whose describing functions the paper analyses in Fig. 5 / Table 4.  Parameters are
# REP-103 (the paper's cog (0.025, -0.015, 0.05) m in aerospace axes is (0.025, 0.015, -0.05)
# here); the neutral height is identified in docs/full_model.md.
name: mpi-full
blocks:
  - effect: full_dynamics
    kc: 10500.0
    ks: 0.9973
    mass_kg: 250.0
    cog_x_m: 0.025
    cog_y_m: 0.015
    cog_z_m: -0.05
    ixx_kg_m2: 825.0
    iyy_kg_m2: 825.0
    izz_kg_m2: 425.0
    neutral_height_m: 1.10
    stroke_m: 0.45
    max_leg_vel_m_s: 0.3
    max_leg_acc_m_s2: 2.0
    max_substep_s: 0.001
  - effect: delay
    tau_s: 0.035
