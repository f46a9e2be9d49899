# emulator_node: every parameter at its default; `emulator_node --help` says what
# each means.  Use: emulator_node --ros-args --params-file FILE [-p NAME:=VALUE ...]
# Installed as share/stewart_emulator/config/params/emulator_node.yaml.  '/**' matches
# the node under any name and namespace.
/**:
  ros__parameters:
    model: ''
    fb_hz: 5.0
    tau_s: 0.035
    rate_hz: 500.0
    frame_id: platform_neutral
    host_pos_min: [-1.12, -1.031, -0.657, -0.4520402762665313, -0.4241150082346221, -0.7260569688296411]
    host_pos_max: [1.12, 1.031, 0.657, 0.4520402762665313, 0.41364303272265607, 0.7260569688296411]
    host_vel_max: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    host_acc_max: [13.0, 13.0, 13.0, 13.0, 13.0, 13.0]
    watchdog_timeout_s: 0.2
    model_ramp_s: 0.5
    stamp_future_tol_s: 0.5
    stamp_stale_s: 5.0
    max_setpoint_rate_hz: 5000.0
    source: ''
    autostart: true
    settled_pose: [0.0, 0.0, -0.22, 0.0, 0.0, 0.0]
    engage_speed_frac: 0.5
    estop_decel_frac: 0.9
    max_input_wait_s: 0.25
