# The shipped demo: the reduced MPI model (fb 5 Hz, tau 35 ms) emulated on an SRS-like host,
# measured with the MPI IMU; a heave multisine, then a pitch multisine (paper Section IV).
name: default
model: models/mpi_reduced_fb5.yaml
rate_hz: 500
command_rate_hz: 500
host: srs
imu: {profile: mpi_imu, rate_hz: 500, seed: 1}
signals:
  - {type: multisine, dof: heave, period_s: 10.0, n_periods: 4, fade_s: 2.0}
  - {type: multisine, dof: pitch, period_s: 10.0, n_periods: 4, fade_s: 2.0}
gap_s: 1.0
