# player_node: every parameter at its default (but set 'bag'); `player_node --help` says what
# each means.  Use: player_node --ros-args --params-file FILE [-p NAME:=VALUE ...]
# Installed as share/stewart_emulator/config/params/player_node.yaml.  '/**' matches
# the node under any name and namespace.
/**:
  ros__parameters:
    bag: ''
    rate: 1.0
    clock: false
    loop: false
    topics: ['']
    wait_for_subscribers: 0
