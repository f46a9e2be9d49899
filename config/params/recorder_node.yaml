# recorder_node: every parameter at its default (set 'output'); `recorder_node --help` describes them.
#   recorder_node --ros-args --params-file config/params/recorder_node.yaml [-p NAME:=VALUE ...]
# ros2 run / launch: share/stewart_emulator/config/params/recorder_node.yaml.  '/**' matches
# the node under any name and namespace.
/**:
  ros__parameters:
    output: ''
    topics: [stewart/setpoint, stewart/platform/pose, stewart/platform/twist, stewart/platform/accel,
      stewart/imu/data, stewart/imu/raw, /diagnostics]
    all: false
