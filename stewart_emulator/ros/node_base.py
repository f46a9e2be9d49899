"""What every node shares: parameter declaration with descriptors, diagnostics, ``main()``."""

from __future__ import annotations

import sys
from typing import Any, Callable, Iterable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from stewart_emulator.errors import StewartError

#: Reliable and deep: a writer's KEEP_LAST history drops unacknowledged samples when full, so
#: it must hold everything published while the reader's executor is busy (1 s at 1 kHz).
STREAM_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        history=HistoryPolicy.KEEP_LAST)


def declare(node: Node, name: str, default: Any, description: str, *, read_only: bool = False,
            lo: float | None = None, hi: float | None = None) -> Any:
    """Declare a parameter with a descriptor (and a range for numbers); returns its value."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if lo is not None and hi is not None:
        if isinstance(default, bool):
            pass
        elif isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        elif isinstance(default, float):
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
    return node.declare_parameter(name, default, desc).value


def refuse(reason: str) -> SetParametersResult:
    return SetParametersResult(successful=False, reason=reason)


def accept() -> SetParametersResult:
    return SetParametersResult(successful=True)


class Diagnostics:
    """Publishes one DiagnosticStatus per node on ``/diagnostics`` at ``period_s``."""

    def __init__(self, node: Node, name: str, values: Callable[[], dict[str, Any]],
                 level: Callable[[], tuple[int, str]] | None = None,
                 period_s: float = 1.0) -> None:
        self._node = node
        self._name = name
        self._values = values
        self._level = level or (lambda: (DiagnosticStatus.OK, "ok"))
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._timer = node.create_timer(period_s, self.publish)

    def publish(self) -> None:
        lvl, msg = self._level()
        st = DiagnosticStatus(level=bytes([lvl]) if isinstance(lvl, int) else lvl,
                              name=self._name, message=msg,
                              hardware_id="stewart_emulator")
        st.values = [KeyValue(key=k, value=str(v)) for k, v in self._values().items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(arr)


def run_node(factory: Callable[[], Node], args: Iterable[str] | None = None) -> int:
    """``main()`` body: init, build the node, spin until Ctrl-C, clean shutdown.

    A :class:`StewartError` while building (bad parameters, unreadable model) is one line on
    stderr and exit code 2.
    """
    rclpy.init(args=list(args) if args is not None else sys.argv)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except StewartError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
