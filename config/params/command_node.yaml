# command_node: every parameter at its default; `command_node --help` says what
# each means.  Use: command_node --ros-args --params-file FILE [-p NAME:=VALUE ...]
# Installed as share/stewart_emulator/config/params/command_node.yaml.  '/**' matches
# the node under any name and namespace.
/**:
  ros__parameters:
    signal: '{type: multisine, dof: heave}'
    scenario: ''
    rate_hz: 500.0
    start_delay_s: 1.0
    loop: false
    frame_id: platform_neutral
    wait_for_subscribers: 0
    wait_for_engaged: false
