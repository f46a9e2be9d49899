# imu_node: every parameter at its default; `imu_node --help` says what
# each means.  Use: imu_node --ros-args --params-file FILE [-p NAME:=VALUE ...]
# Installed as share/stewart_emulator/config/params/imu_node.yaml.  '/**' matches
# the node under any name and namespace.
/**:
  ros__parameters:
    host: srs
    profile: mpi_imu
    rate_hz: 500.0
    seed: 1
    input_lag_s: 0.005
    frame_id: imu_link
    source: ''
