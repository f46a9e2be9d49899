"""The executor the in-process pipeline spins on.

rclpy's ``EventsExecutor`` (experimental in Jazzy) costs less than half the CPU per callback
of the ``SingleThreadedExecutor`` (measured: 1.1 s against 2.4 s of CPU for 5 s of a 1 kHz
timer publishing two topics that are also subscribed), which decides whether a whole 500 Hz
pipeline keeps up on one core.  ``STEWART_EXECUTOR=single`` selects the classic one.
"""

from __future__ import annotations

import os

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
