"""The executor the in-process pipeline spins on.

rclpy's ``EventsExecutor`` (experimental in Jazzy) costs less than half the CPU per callback
of the ``SingleThreadedExecutor`` (measured: 1.1 s against 2.4 s of CPU for 5 s of a 1 kHz
timer publishing two topics that are also subscribed), which decides whether a whole 500 Hz
pipeline keeps up on one core.  ``STEWART_EXECUTOR=single`` selects the classic one.
"""

from __future__ import annotations

import contextlib
import os
from typing import Iterator

from rclpy.executors import Executor, SingleThreadedExecutor


def make_executor(context) -> Executor:
    """An executor on ``context``: events-based unless STEWART_EXECUTOR=single."""
    if os.environ.get("STEWART_EXECUTOR", "events") != "single":
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor(context=context)
        except ImportError:  # an rclpy without it
            pass
    return SingleThreadedExecutor(context=context)


@contextlib.contextmanager
def ros_context(domain_id: int | None = None) -> Iterator[tuple]:
    """An initialised rclpy context of its own and an executor on it: yields
    ``(context, executor, add)``, where ``add(node)`` adds a node and returns it.  On exit
    every added node is closed (if it has ``close()``), removed and destroyed, and the
    context shut down, so several pipelines can run one after another in one process.
    ``domain_id`` defaults to ``ROS_DOMAIN_ID``.
    """
    import rclpy

    if domain_id is None and "ROS_DOMAIN_ID" in os.environ:
        domain_id = int(os.environ["ROS_DOMAIN_ID"])
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    ex = make_executor(ctx)
    nodes = []

    def add(node):
        nodes.append(node)
        ex.add_node(node)
        return node

    try:
        yield ctx, ex, add
    finally:
        for n in nodes:
            close = getattr(n, "close", None)
            if callable(close):
                close()
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)
