# Advani-Hosman motion-fidelity criterion on the Nichols plane (gain in dB against phase in deg,
# frequency not shown).
#
# APPROXIMATION.  The boundaries of the original papers could not be consulted when this file
# was written:
#   - Advani, S. K. and Hosman, R. J. A. W., "Revising Civil Simulator Standards - An
#     Opportunity for Technological Pull", AIAA-2006-6248, 2006.
#   - Advani, S. K., Hosman, R. J. A. W., and Potter, M., "Objective Motion Fidelity
#     Qualification in Flight Training Simulators", AIAA-2007-6802, 2007.
# The polygons below are shaped so that the statements of Nieuwenhuizen et al. ("Implementation
# and validation of a model of the MPI Stewart platform", AIAA,
# Section IV.D, Fig. 8) hold: the SRS (gain about 1, about 24 ms delay, a slight resonance: the
# one host definition, core/imu.py HOST_PRESETS["srs"], whose 14 Hz / damping 0.1 mode is
# ASSUMED) lies inside the high-fidelity region up to about 21 rad/s (21-30 rad/s), and the
# MPI platform with its default 1 Hz platform filter leaves it above about 3 rad/s.  Replace the vertices with the
# published boundaries when they are at hand; the loader accepts any number of regions
# (best first) with any polygon.
name: advani_hosman_approx
approximation: true
source: >-
  Approximation of the Advani-Hosman criterion (AIAA-2006-6248; AIAA-2007-6802), fitted to the
  statements about Fig. 8 of Nieuwenhuizen et al. (SRS inside up to ~21 rad/s, 1 Hz platform
  filter outside above ~3 rad/s); not the published boundary.
references:
  - "Advani & Hosman, AIAA-2006-6248 (2006)"
  - "Advani, Hosman & Potter, AIAA-2007-6802 (2007)"
axes: {x: phase_deg, y: gain_db}
regions:
  - name: high fidelity
    # vertices [phase_deg, gain_db], counter-clockwise
    polygon:
      - [-45.0, -6.0]
      - [30.0, -6.0]
      - [30.0, 3.0]
      - [-40.0, 3.0]
      - [-45.0, 2.0]
  - name: medium fidelity
    polygon:
      - [-70.0, -10.0]
      - [50.0, -10.0]
      - [50.0, 6.0]
      - [-60.0, 6.0]
      - [-70.0, 4.0]
