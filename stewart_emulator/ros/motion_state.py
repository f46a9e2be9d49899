"""The motion base's state on the wire, and a gate for nodes that must wait for it.

``emulator_node`` publishes its operator state (docs/operation.md) on :data:`STATE_TOPIC` as
``std_msgs/String``, latched (transient local): ``unconfigured``, ``parked``, ``engaging``,
``engaged``, ``parking``, ``estop: braking``, ``estop: settling``, ``estop: latched``.  A
commander that should start its signal only once the platform follows it (the command and
vehicle nodes with ``wait_for_engaged``) holds its start on an :class:`EngagedGate`.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

#: The motion base's state (std_msgs/String, latched).
STATE_TOPIC = "stewart/motion_base/state"
#: The emergency stop input (std_msgs/Bool, latched): ``true`` stops from any state.
ESTOP_TOPIC = "stewart/estop"
#: Latched: a late subscriber gets the newest state, a late emulator the pressed button.
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


class EngagedGate:
    """Open while the motion base in ``node``'s namespace reports ``engaged``."""

    def __init__(self, node) -> None:
        self.state = ""
        self._sub = node.create_subscription(String, STATE_TOPIC, self._on_state, LATCHED_QOS)

    def _on_state(self, msg) -> None:
        self.state = msg.data

    @property
    def open(self) -> bool:
        return self.state == "engaged"
