# analyser_node: every parameter at its default; `analyser_node --help` says what
# each means.  Use: analyser_node --ros-args --params-file FILE [-p NAME:=VALUE ...]
# Installed as share/stewart_emulator/config/params/analyser_node.yaml.  '/**' matches
# the node under any name and namespace.
/**:
  ros__parameters: {input_topic: stewart/setpoint, output_topic: stewart/imu/data, output_type: imu,
    dof: '', period_s: 0.0, fb_hz: 0.0, window_periods: 3, update_s: 5.0, buffer_s: 900.0, report_dir: ''}
