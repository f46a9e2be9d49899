# flight_node: every parameter at its default; `flight_node --help` says what
# each means.  Use: flight_node --ros-args --params-file FILE [-p NAME:=VALUE ...]
# Installed as share/stewart_emulator/config/params/flight_node.yaml.  '/**' matches
# the node under any name and namespace.  Needs the extra 'flight' (JSBSim).
/**:
  ros__parameters:
    script: c1723
    aircraft: ''
    initialize: ''
    root_dir: ''
    rate_hz: 0.0
    start_s: 0.0
    duration_s: 0.0
    properties: ''
    start_delay_s: 1.0
    wait_for_subscribers: 0
    wait_for_engaged: false
    frame_id: vehicle_prp
    data_rate_hz: 20.0
    joy_topic: ''
    joy_axes: [fcs/aileron-cmd-norm, fcs/elevator-cmd-norm, fcs/rudder-cmd-norm, fcs/throttle-cmd-norm]
    joy_gains: [1.0, 1.0, 1.0, 0.5]
    joy_offsets: [0.0, 0.0, 0.0, 0.5]
