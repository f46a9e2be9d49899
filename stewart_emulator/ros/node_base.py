"""What every node shares: its parameter table, diagnostics, and the ``main()`` of a process.

Each node module lists its parameters once, as a tuple of :class:`Param`; that table declares
them (with descriptors and ranges), answers ``--help`` without starting ROS, and is what the
shipped parameter files ``config/params/<node>.yaml`` reproduce (a test compares them).

Topic names are relative (``stewart/setpoint``), so they resolve inside the node's namespace:
``/stewart/setpoint`` with no namespace, ``/sim2/stewart/setpoint`` under ``-r __ns:=/sim2``.
``/diagnostics`` stays absolute, as ROS convention has it (one aggregator for the whole graph;
each status names its node).
"""

from __future__ import annotations

import signal
import sys
import textwrap
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from stewart_emulator.errors import StewartError
from stewart_emulator.ros.executors import (
    configure_middleware, make_executor, realtime_scheduling)

#: Reliable and deep: a writer's KEEP_LAST history drops unacknowledged samples when full, so
#: it must hold everything published while the reader's executor is busy (1 s at 1 kHz).
STREAM_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                        history=HistoryPolicy.KEEP_LAST)

#: The one absolute topic every node publishes (ROS convention: one graph-wide aggregator).
DIAGNOSTICS_TOPIC = "/diagnostics"


@dataclass(frozen=True)
class Param:
    """One node parameter: name, default (its type is the parameter's type), description,
    whether it may change at run time, and a range for numbers (``lo``..``hi``)."""

    name: str
    default: Any
    description: str
    read_only: bool = False
    lo: float | None = None
    hi: float | None = None

    def descriptor(self) -> ParameterDescriptor:
        desc = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.lo is None or self.hi is None or isinstance(self.default, bool):
            return desc
        if isinstance(self.default, int):
            desc.integer_range = [IntegerRange(from_value=int(self.lo), to_value=int(self.hi),
                                               step=0)]
        elif isinstance(self.default, float):
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(self.lo), to_value=float(self.hi), step=0.0)]
        return desc

    def usage_line(self) -> str:
        rng = "" if self.lo is None else f" [{self.lo:g} .. {self.hi:g}]"
        ro = ", read-only" if self.read_only else ""
        return f"  {self.name} (default {self.default!r}{ro}){rng}: {self.description}"


def declare(node: Node, name: str, default: Any, description: str, *, read_only: bool = False,
            lo: float | None = None, hi: float | None = None) -> Any:
    """Declare a parameter with a descriptor (and a range for numbers); returns its value."""
    return declare_all(node, [Param(name, default, description, read_only, lo, hi)])[name]


def declare_all(node: Node, params: Sequence[Param]) -> dict[str, Any]:
    """Declare every parameter of a table; returns ``{name: value}`` (overrides applied)."""
    return {p.name: node.declare_parameter(p.name, p.default, p.descriptor()).value
            for p in params}


def parameter_values(node: Node) -> dict[str, Any]:
    """Every declared parameter of ``node`` and its current value (lists as lists)."""
    names = node.list_parameters([], 0).names
    return {n: (list(v) if isinstance(v := node.get_parameter(n).value, (list, tuple))
                else v) for n in sorted(names)}


def refuse(reason: str) -> SetParametersResult:
    return SetParametersResult(successful=False, reason=reason)


def accept() -> SetParametersResult:
    return SetParametersResult(successful=True)


class Diagnostics:
    """Publishes one DiagnosticStatus per node on ``/diagnostics`` at ``period_s``.

    The status is named ``stewart_emulator: <node>``, with the node's namespace when it has
    one (``stewart_emulator: sim2/emulator_node``), so namespaced pipelines stay apart.
    """

    def __init__(self, node: Node, values: Callable[[], dict[str, Any]],
                 level: Callable[[], tuple[int, str]] | None = None,
                 period_s: float = 1.0) -> None:
        self._node = node
        self._name = f"stewart_emulator: {node.get_fully_qualified_name().lstrip('/')}"
        self._values = values
        self._level = level or (lambda: (DiagnosticStatus.OK, "ok"))
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._timer = node.create_timer(period_s, self.publish)

    def publish_final(self, timeout_s: float = 1.0) -> None:
        """Publish the status once more (the final counts at a stop) and wait up to
        ``timeout_s`` until every subscriber has it."""
        from rclpy.duration import Duration

        self.publish()
        self._pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))

    def publish(self) -> None:
        lvl, msg = self._level()
        st = DiagnosticStatus(level=bytes([lvl]) if isinstance(lvl, int) else lvl,
                              name=self._name, message=msg,
                              hardware_id="stewart_emulator")
        values = self._values()
        scheduling = getattr(self._node, "scheduling", None)  # set by run_node
        if scheduling:
            values["scheduling"] = scheduling
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(arr)


def clock_ns(node: Node) -> Callable[[], int]:
    """A reader of ``node``'s clock (ns) for the per-tick and per-message paths.

    The node's ROS clock is the system clock (``CLOCK_REALTIME``, what ``time.time_ns``
    reads) unless ``use_sim_time`` is set, and ``get_clock().now()`` builds a ``Time`` through
    the clock's handle: 14 us a call on the 2-core VM, a tenth of the IMU's tick.  With
    ``use_sim_time`` false when the node is built, the reader is ``time.time_ns`` (the same
    time); with it true, the clock itself (simulated time from ``/clock``).
    """
    if not node.get_parameter("use_sim_time").value:
        return time.time_ns
    clock = node.get_clock()
    return lambda: clock.now().nanoseconds


def timer_call_s(node: Node, timer) -> float:
    """The time (s, on ``node``'s clock) that ``timer``'s call in progress was due: a point of
    the timer's own grid (rcl keeps its calls on ``start + k * period``, skipping missed ones),
    a few microseconds early at most; when the callback runs more than a period after its
    call, the newest point of that grid; the clock's now when the timer cannot say.

    A node that starts its model clock at its first tick puts the model's grid here, not at
    the moment the callback happened to run: otherwise the two grids are offset by that
    first callback's delay, and every later tick that runs less late than the first one
    computes no sample while the next computes two, one of them a period late (the IMU
    alone counted 0-3.4 % of its samples late, by the luck of its first callback's delay).
    """
    now_ns = node.get_clock().now().nanoseconds  # read first: the estimate errs early
    until_ns = timer.time_until_next_call()
    period_ns = timer.timer_period_ns
    if until_ns is None or period_ns <= 0:
        return now_ns * 1e-9
    due_ns = now_ns + until_ns - period_ns  # the grid point before the timer's next call
    if due_ns > now_ns:
        return now_ns * 1e-9  # not a call of this timer's (its first call is still to come)
    # a callback that ran more than a period after rcl took the call (a loaded machine), or a
    # timer not called for a while: the newest grid point, still on the grid
    return (due_ns + (now_ns - due_ns) // period_ns * period_ns) * 1e-9


# -- the process ----------------------------------------------------------------------------
def wants_help(argv: Sequence[str]) -> bool:
    """``-h`` / ``--help`` among the arguments before ``--ros-args``."""
    argv = list(argv)
    mine = argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv
    return any(a in ("-h", "--help") for a in mine)


def usage(executable: str, doc: str | None, params: Sequence[Param]) -> str:
    """The ``--help`` text: what the node does, how to set parameters, the parameter table."""
    head = textwrap.dedent(doc or "").strip()
    lines = [f"usage: {executable} [--ros-args [-p NAME:=VALUE ...] [--params-file FILE] "
             "[-r FROM:=TO ...] [-r __ns:=/NAMESPACE]]", "", head, "",
             f"parameters (a file that sets them all to their defaults: "
             f"config/params/{executable}.yaml):"]
    lines += [p.usage_line() for p in params]
    return "\n".join(lines) + "\n"


class _StopOnSignal:
    """SIGINT / SIGTERM request a stop: the node is then taken down in order (no callback
    runs after the request, publishers are destroyed before the context is shut down).

    rclpy's own handler would shut the context down from another thread while a timer
    callback may be publishing, which is where ``RCLError: publisher's context is invalid``
    came from.  A second signal gets Python's default behaviour (force quit).
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: str | None = None
        for s in self.SIGNALS:
            signal.signal(s, self._on_signal)

    def _on_signal(self, signum, _frame) -> None:
        self.received = signal.Signals(signum).name
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def run_node(factory: Callable[[], Node], args: Iterable[str] | None = None) -> int:
    """``main()`` body: ``--help``, init, build the node, spin until a stop, clean shutdown.

    The node stops on SIGINT or SIGTERM, or by itself when it has a ``done`` attribute that
    turns true (the player at the end of its bag).  At the stop it takes what a polled
    subscription still holds (``finish_input()``, when it has one), logs its summary
    (``summary()``, what it did), then ``close()`` (when it has one) finishes its work, and the node
    and the context are shut down: exit code 0.  A :class:`StewartError` or an invalid
    parameter while building (bad value, unreadable model) is one line on stderr, exit 2.
    """
    argv = list(sys.argv if args is None else args)
    if wants_help(argv):
        name = getattr(factory, "EXECUTABLE", getattr(factory, "__name__", "node"))
        module = sys.modules.get(getattr(factory, "__module__", ""), None)
        print(usage(name, getattr(module, "__doc__", None), getattr(factory, "PARAMS", ())))
        return 0
    from stewart_emulator.ros.domain import environment_domain_id

    try:  # Fast DDS refuses a domain above 232 with no clear error: refused here in one line
        environment_domain_id()
    except StewartError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    stop = _StopOnSignal()
    configure_middleware()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    reason = "shutdown"
    try:
        node = factory()
        # the lean executor (ros/executors.py): one wait set, every ready callback per wake
        executor = make_executor(node.context)
        executor.add_node(node)
        with realtime_scheduling() as how:  # the spinning thread only (executors.py)
            node.scheduling = how  # reported in its diagnostics
            node.get_logger().info(f"executor thread: {how}")
            while stop.received is None and not getattr(node, "done", False):
                executor.spin_once(timeout_sec=0.1)
        reason = stop.received or "done"
    except (StewartError, ParameterException) as exc:
        print(f"error: {exc}".splitlines()[0], file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        reason = "interrupted"
    finally:
        _teardown(node, executor, reason)
    return 0


def _teardown(node: Node | None, executor, reason: str) -> None:
    """Stop timers, log the summary, close, destroy the node, shut the context down."""
    if node is not None:
        for timer in list(node.timers):
            timer.cancel()
        finish = getattr(node, "finish_input", None)
        if callable(finish):
            finish()  # what a polled node has not taken yet counts in its stop line
        summary = getattr(node, "summary", None)
        if callable(summary):
            node.get_logger().info(f"stopping ({reason}): {summary()}")
        diag = getattr(node, "_diag", None)
        if isinstance(diag, Diagnostics):
            diag.publish_final()  # the final counts, for whoever aggregates /diagnostics
        close = getattr(node, "close", None)
        if callable(close):
            close()
        if executor is not None:
            executor.remove_node(node)
        node.destroy_node()
    if executor is not None:
        executor.shutdown()
    if rclpy.ok():
        rclpy.shutdown()
