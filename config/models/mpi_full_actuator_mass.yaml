# Table 4 investigation (docs/full_model.md): the paper's Section III model plus one physical
# element the paper leaves out (Section III.C: "the mass and inertia properties of the
# actuators are not taken into account"): an axial moving mass of 8 kg per actuator (rod, nut
# and the electric motor's reflected rotor inertia), with the neutral height -- which the paper
# does not give -- re-identified with it (1.17 m).  Everything else is mpi_full.yaml.
name: mpi-full-actuator-mass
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
    neutral_height_m: 1.17
    actuator_mass_kg: 8.0
    stroke_m: 0.45
    max_leg_vel_m_s: 0.3
    max_leg_acc_m_s2: 2.0
    max_substep_s: 0.001
  - effect: delay
    tau_s: 0.035
