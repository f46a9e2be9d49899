# player_node: every parameter at its default (set 'bag'); `player_node --help` describes them.
#   player_node --ros-args --params-file config/params/player_node.yaml [-p NAME:=VALUE ...]
# ros2 run / launch: share/stewart_emulator/config/params/player_node.yaml.  '/**' matches
# the node under any name and namespace.
/**:
  ros__parameters:
    bag: ''
    rate: 1.0
    clock: false
    loop: false
    topics: ['']
    wait_for_subscribers: 0
