# cueing_node: every parameter at its default; `cueing_node --help` says what
# each means.  Use: cueing_node --ros-args --params-file FILE [-p NAME:=VALUE ...]
# Installed as share/stewart_emulator/config/params/cueing_node.yaml.  '/**' matches
# the node under any name and namespace.
/**:
  ros__parameters:
    preset: mpi_table1
    input_topic: vehicle/imu
    input_frame: ''
    use_orientation: true
    rate_hz: 500.0
    input_lag_s: 0.0
    input_timeout_s: 0.5
    restamp_after_s: 1.0
    frame_id: platform_neutral
    source: ''
