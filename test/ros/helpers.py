"""Real rclpy nodes on an in-process executor, each test in its own context."""

from __future__ import annotations

import contextlib
import os
import time

import rclpy

from stewart_emulator.ros.executors import make_executor


@contextlib.contextmanager
def ros_context():
    """An initialised rclpy context and an executor on it; everything torn down after."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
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


def spin_until(ex, cond, timeout_s: float, step_s: float = 0.005) -> bool:
    """Spin ``ex`` until ``cond()`` is true; False on timeout."""
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout_s:
            return False
        ex.spin_once(timeout_sec=step_s)
    return True


def spin_for(ex, seconds: float) -> None:
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.005)
