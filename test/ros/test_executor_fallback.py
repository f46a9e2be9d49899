"""make_executor checks the rclpy internals LeanExecutor uses (once per process): with the
rclpy installed nothing is missing; where something is (a name added to the list the check
walks, so the real check runs), it warns once and hands out rclpy's SingleThreadedExecutor,
on which a real node still runs."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Int32

from stewart_emulator.ros import executors
from stewart_emulator.ros.executors import (
    LeanExecutor, lean_executor_problems, make_executor, ros_context)
from test.ros.helpers import spin_until

pytestmark = pytest.mark.realtime

#: A name no rclpy has: the check must report it as missing.
GONE = ("rclpy.executors.Executor", ("_gone_in_a_later_rclpy",))
LOGGER = "stewart_emulator.ros.executors"


@pytest.fixture
def later_rclpy(monkeypatch):
    """As if rclpy had lost an internal: one more required name, and no check made yet in
    this process."""
    monkeypatch.setattr(executors, "LEAN_REQUIREMENTS", [*executors.LEAN_REQUIREMENTS, GONE])
    monkeypatch.setattr(executors, "_lean_checked", None)


def test_this_rclpy_has_everything_the_lean_executor_uses(monkeypatch):
    """Attributes (instance ones found in rclpy's own code), then the wait-set probe on a
    context; so make_executor gives the lean executor."""
    assert lean_executor_problems() == []
    monkeypatch.setattr(executors, "_lean_checked", None)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        assert lean_executor_problems(ctx) == []
        ex = make_executor(ctx, "lean")
        assert type(ex) is LeanExecutor and executors._lean_checked == []
        ex.shutdown()
    finally:
        rclpy.shutdown(context=ctx)


def test_a_missing_internal_is_named(later_rclpy, monkeypatch):
    assert lean_executor_problems() == ["rclpy.executors.Executor._gone_in_a_later_rclpy "
                                        "is missing"]
    monkeypatch.setattr(executors, "LEAN_REQUIREMENTS", [
        ("rclpy.no_such_module.WaitSet", ("wait",)),
        ("rclpy.subscription.Subscription", ("_callback_type", "_no_callback_kind"))])
    assert lean_executor_problems() == [
        "rclpy.no_such_module.WaitSet is missing",
        "rclpy.subscription.Subscription._no_callback_kind is missing"]


def test_the_fallback_warns_once_and_a_node_runs_on_it(later_rclpy, caplog):
    """kind lean asked for: rclpy's SingleThreadedExecutor comes back, one warning names the
    missing name and the fallback; a node's timer fires and its subscription receives on it;
    a second executor in the same process falls back without a second warning."""
    caplog.set_level(logging.WARNING, logger=LOGGER)
    with ros_context(kind="lean") as (ctx, ex, add):
        assert type(ex) is SingleThreadedExecutor
        node = add(Node("fallback_node", context=ctx))
        got, ticks = [], []
        pub = node.create_publisher(Int32, "fallback_topic", 10)
        node.create_subscription(Int32, "fallback_topic", lambda m: got.append(m.data), 10)

        def tick():
            ticks.append(1)
            pub.publish(Int32(data=len(ticks)))

        node.create_timer(0.01, tick)
        assert spin_until(ex, lambda: len(ticks) >= 10 and len(got) >= 3, 10.0), (ticks, got)
        again = make_executor(ctx, "lean")
        assert type(again) is SingleThreadedExecutor
        again.shutdown()
    warnings = [r.getMessage() for r in caplog.records if r.name == LOGGER]
    assert len(warnings) == 1, warnings
    assert "_gone_in_a_later_rclpy is missing" in warnings[0]
    assert "falling back to rclpy's SingleThreadedExecutor" in warnings[0]


FALLBACK_IN_A_PROCESS = """
import rclpy
from stewart_emulator.ros import executors
executors.LEAN_REQUIREMENTS.append(("rclpy.executors.Executor", ("_gone_in_a_later_rclpy",)))
ctx = rclpy.Context(); rclpy.init(context=ctx)
kinds = [type(executors.make_executor(ctx, "lean")).__name__ for _ in range(3)]
rclpy.shutdown(context=ctx)
print(" ".join(kinds))
"""


def test_a_process_prints_the_warning_once():
    """In a plain process (no logging set up, as a node's): one line on stderr."""
    proc = subprocess.run([sys.executable, "-c", FALLBACK_IN_A_PROCESS], capture_output=True,
                          text=True, timeout=60, cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["SingleThreadedExecutor"] * 3
    lines = [ln for ln in proc.stderr.splitlines() if "falling back" in ln]
    assert len(lines) == 1, proc.stderr[-2000:]
    assert "rclpy.executors.Executor._gone_in_a_later_rclpy is missing" in lines[0]
