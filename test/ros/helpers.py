"""Real rclpy nodes on an in-process executor, each test in its own context."""

from __future__ import annotations

import time

from stewart_emulator.ros.executors import ros_context  # noqa: F401  (the tests' context)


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
